"""One exception type for bad input, so the CLI can print it as a one-line message."""


class BaltazarError(ValueError):
    """Bad input (a file, a column, a row, a value) or a request that cannot be met.

    The message names what is wrong; the CLI prints it without a traceback.
    """


def repeated(items) -> list:
    """The items that appear more than once, each once, sorted (for "named twice" errors)."""
    items = list(items)
    return sorted({x for x in items if items.count(x) > 1})


def shown(value, limit: int = 60) -> str:
    """A bad value as a message shows it: its repr, cut to `limit` characters (a 400-digit
    integer or a whole matrix edited into a file stays one readable line)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."
