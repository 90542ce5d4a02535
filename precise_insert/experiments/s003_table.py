"""Seed 003 Table I on a stratified evaluation set: hole offsets, radius strata, weighted rates.

Table I reports success "by maximum randomization radius r_rnd" ≤ 2.5 / ≤ 5 /
≤ 10 mm / total, under a uniform draw of the hole in ±10 mm per axis. We read
r_rnd as the Euclidean radius |(dx, dy)| (not max(|dx|, |dy|)): with the
Chebyshev radius every draw has r ≤ 10 mm and "≤ 10 mm" would equal "total",
yet the paper's total is below its ≤ 10 mm figure in every row (the corners of
the square, r up to 10√2 mm, are the hardest holes). Bins are cumulative
(≤ 5 mm holds the ≤ 2.5 mm episodes), as in
:func:`precise_insert.learning.sb3_evaluate.success_by_radius`.

A few dozen uniform draws would leave the ≤ 2.5 mm bin (4.9 % of the square)
empty, so the evaluation is stratified instead: the same number of hole
offsets is drawn uniformly inside each stratum (r ≤ 2.5, 2.5 < r ≤ 5,
5 < r ≤ 10, r > 10 mm, within the square), and each bin's rate is the
area-weighted mean of its strata's rates, an unbiased estimate of the rate
under the paper's uniform draw.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from precise_insert.configs.seed_defaults import S003_RADIUS_BINS

#: Upper radius of each stratum, m (the last one is the square's corner, 10√2 mm):
#: the bounds of Table I's bins (:data:`~precise_insert.configs.seed_defaults.S003_RADIUS_BINS`).
STRATA_BOUNDS = tuple(bound for _, bound in S003_RADIUS_BINS)
#: Table I's cumulative bins: (name, number of strata it holds).
BINS = tuple((name, k + 1) for k, (name, _) in enumerate(S003_RADIUS_BINS))


def _check_half_width(half_width: float) -> float:
    if isinstance(half_width, bool) or not isinstance(half_width, (int, float)) or not (
        math.isfinite(half_width) and half_width > 0
    ):
        raise ValueError(f"half_width must be a finite number > 0 m, got {half_width!r}")
    return float(half_width)


def disc_in_square_area(radius: float, half_width: float) -> float:
    """Area of the disc of ``radius`` about the centre of the square [−a, a]², m².

    πb² for b ≤ a; πb² − 4 (b² acos(a/b) − a √(b² − a²)) (four circular
    segments cut off by the sides) for a < b < a√2; 4a² beyond.
    """
    a = _check_half_width(half_width)
    b = float(radius)
    if not b >= 0:
        raise ValueError(f"radius must be >= 0 m, got {radius!r}")
    if b <= a:
        return math.pi * b * b
    if b >= a * math.sqrt(2.0):
        return 4.0 * a * a
    return math.pi * b * b - 4.0 * (b * b * math.acos(a / b) - a * math.sqrt(b * b - a * a))


def stratum_weights(half_width: float = 10e-3) -> np.ndarray:
    """(4,) probability of each radius stratum under the uniform draw in ±half_width, sums to 1."""
    a = _check_half_width(half_width)
    cum = [disc_in_square_area(min(b, 2.0 * a), a) for b in STRATA_BOUNDS]
    areas = np.diff([0.0, *cum])
    return areas / (4.0 * a * a)


def stratum_of(radius: Sequence[float]) -> np.ndarray:
    """Stratum index 0…3 of each radius (m): ≤ 2.5, ≤ 5, ≤ 10 mm, beyond."""
    r = np.asarray(radius, dtype=float).reshape(-1)
    if np.any(~np.isfinite(r)) or np.any(r < 0):
        raise ValueError(f"radius must be finite and >= 0 m, got {r!r}")
    return np.searchsorted(np.array(STRATA_BOUNDS[:-1]), r, side="left")


def stratified_offsets(
    per_stratum: int, rng: np.random.Generator, half_width: float = 10e-3
) -> np.ndarray:
    """Hole offsets drawn uniformly inside each radius stratum of the square, m.

    Rejection sampling from the uniform square, so each stratum's offsets
    follow the paper's draw conditioned on the stratum. A stratum that does
    not meet the square (half widths below 10 mm) raises.

    Args:
        per_stratum: offsets per stratum (>= 1).
        rng: seeded generator.
        half_width: half width a of the square draw per axis, m.

    Returns:
        (4·per_stratum, 2) offsets (dx, dy), stratum by stratum.
    """
    if isinstance(per_stratum, bool) or not isinstance(per_stratum, int) or per_stratum < 1:
        raise ValueError(f"per_stratum must be an integer >= 1, got {per_stratum!r}")
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    a = _check_half_width(half_width)
    if np.any(stratum_weights(a) <= 0):
        raise ValueError(f"half_width {half_width!r} m leaves a radius stratum empty")
    out = []
    for k in range(len(STRATA_BOUNDS)):
        got = np.empty((0, 2))
        while len(got) < per_stratum:
            p = rng.uniform(-a, a, size=(256, 2))
            got = np.concatenate([got, p[stratum_of(np.hypot(p[:, 0], p[:, 1])) == k]])
        out.append(got[:per_stratum])
    return np.concatenate(out)


def table_i(
    radius: Sequence[float], success: Sequence[bool], half_width: float = 10e-3
) -> dict[str, dict]:
    """Table I's bins from stratified episodes: area-weighted cumulative success rates.

    Args:
        radius: (n,) hole offset radius |(dx, dy)| of each episode, m.
        success: (n,) whether each episode succeeded.
        half_width: half width of the paper's square draw, m (10 mm).

    Returns:
        ``{bin: {"episodes", "successes", "success_rate"}}`` for the bins of
        :data:`BINS`; the rate is Σ w_s·rate_s / Σ w_s over the bin's strata
        that hold episodes (w from :func:`stratum_weights`), NaN if none does;
        ``episodes``/``successes`` are raw counts.

    Raises:
        ValueError: lengths differ, or a radius is negative / not finite.
    """
    s = np.asarray(success, dtype=bool).reshape(-1)
    k = stratum_of(radius)
    if k.shape != s.shape:
        raise ValueError(
            f"radius and success must have one entry per episode, got {k.shape} and {s.shape}"
        )
    w = stratum_weights(half_width)
    out = {}
    for name, n_strata in BINS:
        num = den = 0.0
        for j in range(n_strata):
            inside = k == j
            if inside.any():
                num += w[j] * s[inside].mean()
                den += w[j]
        inside = k < n_strata
        out[name] = {
            "episodes": int(inside.sum()),
            "successes": int((inside & s).sum()),
            "success_rate": num / den if den > 0 else math.nan,
        }
    return out


def pool_rows(rows: Sequence[dict]) -> dict:
    """Table I and skills used of rows with ``hole_radius_m``, ``success``, ``episode_length``.

    Returns:
        ``{"bins": table_i(...), "mean_skills_used": mean episode length of the
        successful episodes (unweighted; NaN if none), "episodes": n}``.
    """
    if not rows:
        raise ValueError("pool_rows needs at least one evaluation row, got none")
    radius = [r["hole_radius_m"] for r in rows]
    success = np.array([bool(r["success"]) for r in rows])
    length = np.array([r["episode_length"] for r in rows], dtype=float)
    return {
        "bins": table_i(radius, success),
        "mean_skills_used": float(length[success].mean()) if success.any() else math.nan,
        "episodes": len(rows),
    }
