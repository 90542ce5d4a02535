"""Argument checks shared by every config and builder.

Each check raises TypeError (wrong kind) or ValueError (impossible value)
with the dotted field name and the bad value quoted, and returns nothing
else. This module imports nothing from the package, so every layer may use it.
"""

import math


def number(name: str, value: object) -> float:
    """``value`` as a float; it must be a finite real number (not a bool)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)


def positive(name: str, value: object) -> None:
    """A finite number > 0."""
    if number(name, value) <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


def non_negative(name: str, value: object) -> None:
    """A finite number >= 0."""
    if number(name, value) < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")


def int_at_least(name: str, value: object, low: int) -> None:
    """An integer (not a bool) >= ``low``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value!r}")


def seed(name: str, value: object) -> None:
    """A non-negative integer seed."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")


def one_of(name: str, value: object, choices: tuple) -> None:
    """``value`` is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {choices}, got {value!r}")


def vector(name: str, value: object, size: int, *, positive_entries: bool = False) -> None:
    """A list/tuple of ``size`` finite numbers, each >= 0 (or > 0)."""
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise ValueError(f"{name} must have {size} entries, got {value!r}")
    check = positive if positive_entries else non_negative
    for i, v in enumerate(value):
        check(f"{name}[{i}]", v)


def instance(name: str, value: object, kind: type) -> None:
    """``value`` is an instance of ``kind``."""
    if not isinstance(value, kind):
        raise TypeError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")


def output_file(name: str, path: object) -> None:
    """``path`` can be written as a file: its folder exists and is writable, it is no folder."""
    import os
    from pathlib import Path

    target = Path(os.fspath(path))
    if target.is_dir():
        raise ValueError(f"{name}: {str(target)!r} is a directory, not a file")
    if not target.parent.is_dir():
        raise ValueError(f"{name}: directory {str(target.parent)!r} does not exist")
    _probe_writable(name, target.parent)


def output_dir(name: str, path: object) -> None:
    """``path`` is an existing, writable directory."""
    import os
    from pathlib import Path

    target = Path(os.fspath(path))
    if not target.is_dir():
        raise ValueError(f"{name}: directory {str(target)!r} does not exist")
    _probe_writable(name, target)


def _probe_writable(name: str, directory) -> None:
    """Create and remove a temporary file in ``directory`` (os.access lies for root)."""
    import tempfile

    try:
        with tempfile.TemporaryFile(dir=directory):
            pass
    except OSError as err:
        raise ValueError(
            f"{name}: directory {str(directory)!r} is not writable ({err.strerror})"
        ) from None
