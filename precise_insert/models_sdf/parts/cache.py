"""Cache directory, parameter hashing and atomic directory writes for generated models."""

import dataclasses
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

#: Bump when the generated files change for equal parameters.
GENERATOR_VERSION = 3
CACHE_ENV = "PRECISE_INSERT_CACHE"


def cache_root(cache_dir: str | os.PathLike | None) -> Path:
    """The cache directory: ``cache_dir``, else ``$PRECISE_INSERT_CACHE``, else
    ``~/.cache/precise_insert/models``."""
    if cache_dir is None:
        env = os.environ.get(CACHE_ENV)
        cache_dir = env if env else Path.home() / ".cache" / "precise_insert" / "models"
    if not isinstance(cache_dir, (str, os.PathLike)):
        raise TypeError(f"cache_dir must be a path or None, got {cache_dir!r}")
    return Path(cache_dir)


def parameter_key(kind: str, **parts: object) -> str:
    """SHA-256 hex digest of ``kind``, the generator version and every dataclass field."""
    payload = {"kind": kind, "version": GENERATOR_VERSION}
    for name, value in sorted(parts.items()):
        payload[name] = dataclasses.asdict(value) if dataclasses.is_dataclass(value) else value
    text = json.dumps(payload, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def write_model_dir(root: Path, name: str, files: dict[str, str]) -> Path:
    """Write ``files`` (file name → text) into ``root/name`` atomically.

    The files go into a temporary sibling directory that is then renamed, so a
    reader never sees a half-written model. If another process finished first,
    its directory is kept and ours discarded.

    Returns:
        The final directory.
    """
    final = root / name
    if final.is_dir():
        return final
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=root))
    try:
        for file_name, text in files.items():
            (tmp / file_name).write_text(text)
        try:
            os.rename(tmp, final)
        except OSError:
            if not final.is_dir():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return final
