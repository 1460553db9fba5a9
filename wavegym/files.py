"""Files written whole: a temporary file beside the target, then a rename.

A reader (another process, a plot viewer, the next run) sees either the old file or
the new one, never half of one.  The temporary file gets the mode a plain ``open()``
would give under the user's umask (``mkstemp``'s own is 0600).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: what open() gives a new file under the user's umask
FILE_MODE = 0o666 & ~_umask()


def temp_beside(path, suffix: str = ".tmp") -> tuple[int, str]:
    """(fd, name) of a new temporary file of this writer's own in ``path``'s folder (made if missing)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    os.fchmod(fd, FILE_MODE)
    return fd, tmp


def unlink_quietly(path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def write_text_atomic(path, text: str) -> Path:
    """``text`` written to ``path`` whole (UTF-8); an interruption leaves no temporary file."""
    path = Path(path)
    fd, tmp = temp_beside(path)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        unlink_quietly(tmp)
        raise
    return path
