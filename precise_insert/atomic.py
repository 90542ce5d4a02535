"""Atomic file writes: a temporary file in the target's folder, fsync, rename.

A reader never sees a half-written file, and a failed write leaves no
temporary file behind. Imports nothing from the package.
"""

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO


def write_atomically(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> Path:
    """Call ``write(f)`` on a temporary binary file, then rename it to ``path``.

    Raises:
        ValueError: the target folder does not exist or cannot be written, or
            the target is a folder.
    """
    target = Path(path)
    if not target.parent.is_dir():
        raise ValueError(f"directory {str(target.parent)!r} does not exist (writing {target.name})")
    if target.is_dir():
        raise ValueError(f"cannot write {str(target)!r}: it is a directory")
    try:
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as err:
        raise ValueError(f"cannot write {str(target)!r}: {err.strerror}") from None
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomically(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return write_atomically(path, lambda f: f.write(text.encode("utf-8")))


def write_npz_atomically(path: str | os.PathLike, arrays: dict) -> Path:
    """Write ``arrays`` (name → array) as an uncompressed ``.npz`` atomically."""
    import numpy as np

    return write_atomically(path, lambda f: np.savez(f, **arrays))
