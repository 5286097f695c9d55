"""Versioned JSON files (models, discretizers): one reader, so every file fails alike."""

from __future__ import annotations

import json
from pathlib import Path

from baltazar_drake.errors import BaltazarError
from baltazar_drake.files import write_text_atomically


def write_json(path: str | Path, content: dict) -> None:
    """Writes the file whole or not at all (a kill never leaves half a model)."""
    write_text_atomically(path, json.dumps(content, indent=1))


def read_json(path: str | Path, what: str):
    """The parsed content of a JSON file, or a one-line error naming the file."""
    path = Path(path)
    if not path.is_file():
        raise BaltazarError(f"{path}: no such {what} file")
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as e:
        raise BaltazarError(f"{path}: cannot read the {what} ({e})") from None
    except json.JSONDecodeError as e:
        raise BaltazarError(f"{path}: not JSON ({e})") from None


def check_format(content, source: str, fmt: str, version: int, what: str) -> dict:
    """`content` must be a dict with this `format` and `version`."""
    if not isinstance(content, dict) or content.get("format") != fmt:
        raise BaltazarError(f"{source}: not a {what} file (expected format {fmt!r})")
    if content.get("version") != version:
        raise BaltazarError(f"{source}: {what} file version {content.get('version')!r} is not "
                            f"supported (this is version {version})")
    return content


def read_versioned(path: str | Path, fmt: str, version: int, what: str) -> dict:
    return check_format(read_json(path, what), str(path), fmt, version, what)
