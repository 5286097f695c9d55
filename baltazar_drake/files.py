"""Files written whole or not at all: the content goes to a temporary file beside the target,
is flushed to disk, and is renamed over the target (atomic on POSIX). A crash or a kill at any
point leaves the old file or the new one, never a part of either."""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_open(path: str | Path, newline: str | None = None):
    """A text file to write `path` through; it replaces `path` only when the block ends
    without an error."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with tmp.open("w", newline=newline) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _sync_folder(path.parent)


def write_text_atomically(path: str | Path, text: str) -> None:
    with atomic_open(path) as f:
        f.write(text)


def _sync_folder(folder: Path) -> None:
    """Makes a rename in `folder` durable, where the file system can."""
    if not hasattr(os, "O_DIRECTORY"):
        return
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
