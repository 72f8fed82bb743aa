"""Files written whole or not at all, never through a link planted in their place.

An output folder may be shared, received, or on a full disk. A file written here goes to a
fresh temporary in the same folder (created exclusively: an existing name, a symlink
included, is never opened) and is renamed over its name, which replaces a link there
instead of following it. A reader sees the old file or the new one, never half of one,
and a write that fails (a full disk) leaves the old file as it was.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path


def write_atomically(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` through a temporary and a rename."""
    payload = data.encode() if isinstance(data, str) else data
    return write_with(path, lambda tmp: tmp.write_bytes(payload))


def write_with(path: str | Path, writer: Callable[[Path], object]) -> Path:
    """``writer(temporary)`` fills a temporary that then replaces ``path``.

    For writers that take a path (matplotlib's ``savefig``, a CSV writer): the temporary is
    a new file of this process's, and the rename is the only operation on ``path``.
    """
    path = Path(path)
    try:
        fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
    os.close(fd)
    tmp = Path(name)
    try:
        writer(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if exc.filename is None or str(exc.filename) == str(tmp):  # name the file meant
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise
    return path


def open_no_follow(path: str | Path, flags: int = os.O_RDWR | os.O_CREAT, mode: int = 0o644):
    """A file object on ``path`` opened without following a symlink there.

    Raises:
        OSError: (ELOOP) when ``path`` is a symlink.

    """
    fd = os.open(path, flags | getattr(os, "O_NOFOLLOW", 0), mode)
    return os.fdopen(fd, "r+")
