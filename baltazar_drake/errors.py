"""One exception type for bad input, so the CLI can print it as a one-line message."""


class BaltazarError(ValueError):
    """Bad input (a file, a column, a row, a value) or a request that cannot be met.

    The message names what is wrong; the CLI prints it without a traceback.
    """
