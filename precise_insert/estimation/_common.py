"""Small helpers shared by the estimation systems (no Drake systems here)."""

import math

import numpy as np

# Independent random streams per system; a draw is a function of
# (seed, stream, step index) only, so the output does not depend on how often
# a Context was cloned or on the order in which systems were evaluated.
STREAM_SENSOR_NOISE = 1
STREAM_SENSOR_DRIFT = 2
STREAM_ADDITIVE_NOISE = 3


def check_seed(seed: object, name: str = "seed") -> int:
    """Return ``seed`` as an int; TypeError/ValueError quoting a bad one."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{name} must be a non-negative integer, got {seed!r}")
    if seed < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {seed!r}")
    return int(seed)


def check_period(period: object, name: str = "period") -> float:
    """Return a positive finite period, s; raise naming ``name`` otherwise."""
    if isinstance(period, bool) or not isinstance(period, (int, float)):
        raise TypeError(f"{name} must be a number, got {period!r}")
    if not math.isfinite(period) or period <= 0:
        raise ValueError(f"{name} must be a positive finite number of seconds, got {period!r}")
    return float(period)


def standard_normal(seed: int, stream: int, step: int, size: int) -> np.ndarray:
    """Standard-normal draws determined by (seed, stream, step) alone.

    Args:
        seed: the caller's seed (scenario seed).
        stream: which independent stream (one of the ``STREAM_*`` constants).
        step: the sample index of the periodic update.
        size: number of values.

    Returns:
        (size,) array of N(0, 1) values; identical bitwise for identical arguments.
    """
    rng = np.random.default_rng([int(seed), int(stream), int(step)])
    return rng.standard_normal(size)


def as_vector(value: object, size: int, name: str) -> np.ndarray:
    """Return ``value`` as a finite float vector of length ``size``.

    A scalar is broadcast. Raises ValueError naming ``name`` and quoting the
    value when the size is wrong or an entry is not finite.
    """
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise ValueError(f"{name} must have {size} entries, got {value!r}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return array


def check_covariance(matrix: object, size: int, name: str, *, definite: bool) -> np.ndarray:
    """Return a symmetric positive (semi-)definite ``size``×``size`` matrix.

    Args:
        matrix: the candidate matrix.
        size: required dimension.
        name: field name used in error messages.
        definite: require positive definite (True) or semi-definite (False).

    Raises:
        ValueError: wrong shape, non-finite, asymmetric or not (semi-)definite,
            naming the field and quoting the value.
    """
    array = np.asarray(matrix, dtype=float)
    if array.shape != (size, size):
        raise ValueError(f"{name} must be {size}x{size}, got shape {array.shape} ({matrix!r})")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {matrix!r}")
    scale = max(1.0, float(np.max(np.abs(array))))
    if not np.allclose(array, array.T, rtol=0.0, atol=1e-12 * scale):
        raise ValueError(f"{name} must be symmetric, got {matrix!r}")
    eigenvalues = np.linalg.eigvalsh(array)
    smallest = float(eigenvalues.min())
    if definite and smallest <= 0:
        raise ValueError(
            f"{name} must be positive definite (min eigenvalue {smallest!r}), got {matrix!r}"
        )
    if not definite and smallest < -1e-12 * scale:
        raise ValueError(
            f"{name} must be positive semi-definite (min eigenvalue {smallest!r}), got {matrix!r}"
        )
    return array
