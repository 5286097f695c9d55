"""Argument types of the `baltazar` command: each checks one option's value when the command
line is parsed, before any work starts, and refuses it with a line that names the value.

Files are checked for what the command will do with them: an input must be a readable
file; an output file must not be a directory and its folder must be creatable (not under a
regular file) and writable; an output folder must not be a regular file.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from baltazar_drake.errors import repeated


def _fail(message: str):
    raise argparse.ArgumentTypeError(message)


def integer(low: int):
    """An int >= low."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            _fail(f"{text!r} is not a whole number")
        if value < low:
            _fail(f"{value} is below {low}" if low != 1 else f"{value}: give 1 or more")
        return value
    parse.__name__ = f"integer >= {low}"
    return parse


positive_int = integer(1)
nonnegative_int = integer(0)


def positive_float(text: str) -> float:
    """A finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        _fail(f"{text!r} is not a number")
    if not (math.isfinite(value) and value > 0):
        _fail(f"{text}: give a finite number > 0")
    return value


def share(text: str) -> float:
    """A number in (0, 1]."""
    value = positive_float(text)
    if value > 1:
        _fail(f"{text}: give a number in (0, 1]")
    return value


def names(text: str) -> str:
    """A comma-separated list of names with none empty (`A,,B` and `,` are refused); the empty
    string is kept (it means "none")."""
    items = [t.strip() for t in text.split(",")]
    if text.strip() and any(not t for t in items):
        _fail(f"{text!r} has an empty name: separate names by single commas")
    duplicated = [t for t in repeated(items) if t]
    if duplicated:
        _fail(f"{text!r} names {', '.join(duplicated)} twice")
    return text


def names_among(valid, what: str):
    """A comma-separated list of names (`names`, at least one), each one of `valid()`: read
    when the option is parsed, so that building the parser loads nothing. Returns the
    names."""
    def parse(text: str) -> list[str]:
        names(text)
        items = [t.strip() for t in text.split(",") if t.strip()]
        if not items:
            _fail(f"give at least one {what}")
        allowed = list(valid())
        unknown = [t for t in items if t not in allowed]
        if unknown:
            _fail(f"{', '.join(unknown)}: not a {what}; the {what}s are {', '.join(allowed)}")
        return items
    parse.__name__ = what
    return parse


def integers(text: str) -> str:
    """A comma-separated list of whole numbers >= 1 (e.g. `10,20,50`)."""
    names(text)
    for item in text.split(","):
        if item.strip():
            positive_int(item.strip())
    if not text.strip():
        _fail("give at least one number")
    return text


def _first_existing(path: Path) -> Path:
    path = path.absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _writable_folder(folder: Path, text: str) -> None:
    existing = _first_existing(folder)
    if not existing.is_dir():
        _fail(f"{text}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        _fail(f"{text}: {existing} is not writable")


def output_file(text: str) -> str:
    path = Path(text)
    if not text.strip():
        _fail("empty file name")
    if path.is_dir():
        _fail(f"{text} is a folder: give a file name")
    if path.exists() and not os.access(path, os.W_OK):
        _fail(f"{text} is not writable")
    _writable_folder(path.parent, text)
    return text


def output_folder(text: str) -> str:
    path = Path(text)
    if not text.strip():
        _fail("empty folder name")
    if path.exists() and not path.is_dir():
        _fail(f"{text} is a file: give a folder")
    _writable_folder(path, text)
    return text


def input_file(text: str) -> str:
    path = Path(text)
    if path.is_dir():
        _fail(f"{text} is a folder, not a file")
    if not path.is_file():
        _fail(f"{text}: no such file")
    if not os.access(path, os.R_OK):
        _fail(f"{text} is not readable")
    return text


def scheduler_address(text: str) -> str:
    """A Dask scheduler address, `[tcp|tls|ws|wss|ucx]://host:port` or `host:port`."""
    scheme, _, rest = text.rpartition("://")
    if scheme and scheme not in ("tcp", "tls", "ws", "wss", "ucx", "inproc"):
        _fail(f"{text!r}: unknown protocol {scheme!r} (tcp, tls, ws, wss, ucx)")
    host, colon, port = rest.rpartition(":")
    if scheme != "inproc" and (not colon or not host or not port.isdigit()
                               or not 0 < int(port) < 65536):
        _fail(f"{text!r} is not an address of the form [tcp://]HOST:PORT")
    return text
