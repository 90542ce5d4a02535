"""Argument checks shared by every config and builder.

Each check raises TypeError (wrong kind) or ValueError (impossible value)
with the dotted field name and the bad value quoted; the array checks return
the checked array. This module imports nothing from the package (numpy only),
so every layer may use it.
"""

import math

import numpy as np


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


def at_most(name: str, value: object, limit: float, unit: str = "") -> None:
    """A finite number <= ``limit`` (``unit`` names the limit's unit in the message)."""
    if number(name, value) > limit:
        raise ValueError(f"{name} must be <= {limit!r}{' ' + unit if unit else ''}, got {value!r}")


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


def vector(name: str, value: object, size: int, *, positive_entries: bool = False) -> None:
    """A list/tuple of ``size`` finite numbers, each >= 0 (or > 0)."""
    if not isinstance(value, (list, tuple)) or len(value) != size:
        raise ValueError(f"{name} must have {size} entries, got {value!r}")
    check = positive if positive_entries else non_negative
    for i, v in enumerate(value):
        check(f"{name}[{i}]", v)


def boolean(name: str, value: object) -> None:
    """``value`` is True or False (not 0/1)."""
    if not isinstance(value, bool):
        raise TypeError(f"{name} must be true or false, got {value!r}")


def non_negative_entries(name: str, values: object, size: int) -> None:
    """``size`` finite numbers, each >= 0 (a list or an array)."""
    v = np.asarray(values, dtype=float)
    if v.shape != (size,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"{name} must be {size} finite values >= 0, got {values!r}")


def positive_entries(name: str, values: object) -> None:
    """A flat list of finite numbers, each > 0 (empty allowed)."""
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ValueError(f"{name} must be a list of finite values > 0 (or empty), got {values!r}")


def spd_matrix(name: str, matrix: object, size: int) -> np.ndarray:
    """``matrix`` as a float array; it must be a finite size×size SPD matrix.

    Args:
        name: dotted field name used in the error message.
        matrix: nested list or array, shape (size, size).
        size: expected side length.
    """
    m = np.asarray(matrix, dtype=float)
    if m.shape != (size, size) or not np.all(np.isfinite(m)):
        raise ValueError(f"{name} must be a finite {size}x{size} matrix, got {matrix!r}")
    if not np.allclose(m, m.T, rtol=1e-9, atol=1e-12):
        raise ValueError(f"{name} must be symmetric positive definite, got {matrix!r}")
    if np.min(np.linalg.eigvalsh(m)) <= 0.0:
        raise ValueError(f"{name} must be symmetric positive definite, got {matrix!r}")
    return m


def finite_array(name: str, value: object) -> np.ndarray:
    """``value`` as a float array (any shape); every entry finite."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be numeric, got {value!r}") from err
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def non_negative_array(name: str, value: object) -> np.ndarray:
    """``value`` as a float array (any shape); every entry finite and >= 0."""
    arr = finite_array(name, value)
    if np.any(arr < 0.0):
        raise ValueError(f"{name} must be >= 0, got {value!r}")
    return arr


def bool_array(name: str, value: object) -> np.ndarray:
    """``value`` as a bool array (any shape); numbers must be 0 or 1."""
    arr = np.asarray(value)
    if arr.dtype != bool:
        if not np.issubdtype(arr.dtype, np.number) or not np.all(np.isin(arr, (0, 1))):
            raise TypeError(f"{name} must be boolean (or 0/1), got {value!r}")
        arr = arr.astype(bool)
    return arr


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


def output_dir(name: str, path: object, *, create: bool = False) -> None:
    """``path`` is a writable directory (made with its parents first when ``create``)."""
    import os
    from pathlib import Path

    target = Path(os.fspath(path))
    if create and not target.exists():
        try:
            target.mkdir(parents=True)
        except OSError as e:
            raise ValueError(f"{name}: cannot create directory {str(target)!r}: {e}") from e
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
