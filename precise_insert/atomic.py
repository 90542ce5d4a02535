"""Atomic writes: a temporary file (or folder) beside the target, fsync, rename.

A reader never sees a half-written file or folder, and a failed write leaves
no temporary behind. :func:`write_folder_atomically` is the one checkpoint
protocol (temporary folder, fsync, rename, prune) that both checkpoint
modules of ``learning/`` use. Imports nothing from the package.
"""

import os
import shutil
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


def _fsync_path(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_folder_atomically(
    root: str | os.PathLike,
    name: str,
    write: Callable[[Path], None],
    *,
    keep: int | None = None,
    prefix: str = "",
) -> Path:
    """Fill a temporary folder with ``write(tmp)``, fsync it, rename it to ``root/name``.

    ``root`` is created if missing. Temporary folders left by a killed writer
    (``.tmp-*``, ``.old-*``) are removed first. An existing ``root/name`` is
    replaced (moved aside, the new folder renamed in, the old one removed), so
    a reader sees the old complete folder or the new one, never a mix. A
    failed ``write`` leaves nothing behind. One process writes ``root`` at a
    time.

    Args:
        root: the folder that holds the complete folders.
        name: the new folder's name.
        write: fills the temporary folder (files only, or subfolders it fsyncs).
        keep: keep the newest ``keep`` folders of ``prefix`` (see
            :func:`complete_folders`) and remove older ones; None keeps all.
        prefix: name prefix of the folders that ``keep`` counts.

    Returns:
        The folder ``root/name``.
    """
    if keep is not None and keep < 1:
        raise ValueError(f"keep must be >= 1, got {keep!r}")
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    for stale in root.iterdir():
        if stale.name.startswith((".tmp-", ".old-")):
            shutil.rmtree(stale, ignore_errors=True)
    tmp = root / f".tmp-{name}-{os.getpid()}"
    tmp.mkdir()
    try:
        write(tmp)
        for path in tmp.iterdir():
            _fsync_path(path)
        _fsync_path(tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    target = root / name
    if target.exists():  # the same name written again (e.g. a resume at a checkpoint)
        trash = root / f".old-{name}-{os.getpid()}"
        os.replace(target, trash)
        os.replace(tmp, target)
        shutil.rmtree(trash)
    else:
        os.replace(tmp, target)
    _fsync_path(root)
    if keep is not None:
        for old in complete_folders(root, prefix)[:-keep]:
            shutil.rmtree(old)
    return target


def complete_folders(root: str | os.PathLike, prefix: str) -> list[Path]:
    """Folders ``root/<prefix><number>`` oldest first (by the number), [] when none.

    Only folders renamed into place by :func:`write_folder_atomically` carry
    the plain name, so every folder listed is complete as written (it may
    still have been damaged later, e.g. truncated by hand).
    """
    root = Path(root)
    if not root.is_dir():
        return []
    found = []
    for path in root.iterdir():
        number = path.name.removeprefix(prefix)
        if path.name.startswith(prefix) and number.isdigit() and path.is_dir():
            found.append((int(number), path))
    return [path for _, path in sorted(found)]
