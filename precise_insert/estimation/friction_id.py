"""Joint friction model and its identification from free-motion measurements.

Model, per joint j (the same form the validation plant applies):

    τ_f,j(v) = −(b_j·v_j + f_c,j·tanh(v_j / v_s)),

viscous b (N·m·s/rad), Coulomb f_c (N·m) smoothed by the Stribeck-like
velocity v_s (rad/s). A real robot identifies it once, in free motion, from
what the observers themselves measure: q, v, the commanded (or measured)
joint torque τ and the rigid-body model (M, C, τ_g, modelled damping).

Identification (:func:`identify_joint_friction`). In free motion τ_ext = 0,
so the discrete momentum balance of the observers,
p_{k+1} = p_k + h·(τ_k + β_k + τ_f,k), summed over a window of N steps gives

    p_{k+N} − p_k − h·Σ(τ_i + β_i) = −b·h·Σ v_i − f_c·h·Σ tanh(v_i / v_s),

a linear least-squares problem in (b_j, f_c,j) per joint, with no
differentiation of the noisy velocity (the measured torque's noise averages
over the window; the velocity noise enters p only at the window's two ends).
The windows slide by one sample (``stride`` 1), so every sample is a window
end: with disjoint windows the endpoint noise M·δv of a few dozen windows set
the fit, and at a 2 ms step (half the samples of 1 ms) f_c came out up to
11 % and b up to 90 % off on the heavy joints; sliding windows of the same
0.1 s length put both within 2 % (f_c) and 0.015 N·m·s/rad (b) on seeds 0-4
(issue 24). v_s enters non-linearly; it is chosen from a grid by the smallest total
residual, each joint's (b, f_c) solved by non-negative least squares
(``scipy.optimize.nnls``) at each grid value.
"""

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from precise_insert.estimation.dynamics import RigidBodyTerms

#: Default grid of Stribeck velocities tried by the identification, rad/s.
STRIBECK_GRID = tuple(float(v) for v in np.geomspace(1e-3, 0.1, 21))
#: Default length of a summation window, s (converted to samples at the log's period).
WINDOW_DURATION = 0.1


def friction_torque(
    v: np.ndarray, viscous: np.ndarray, coulomb: np.ndarray, stribeck_velocity: float
) -> np.ndarray:
    """Friction torque τ_f = −(b·v + f_c·tanh(v/v_s)).

    Args:
        v: (nv,) or (nv, N) joint velocities, rad/s.
        viscous: (nv,) b, N·m·s/rad.
        coulomb: (nv,) f_c, N·m.
        stribeck_velocity: v_s, rad/s.

    Returns:
        Array shaped like v, N·m.
    """
    v = np.asarray(v, dtype=float)
    b = np.asarray(viscous, dtype=float)
    fc = np.asarray(coulomb, dtype=float)
    if v.ndim == 2:
        b, fc = b[:, None], fc[:, None]
    return -(b * v + fc * np.tanh(v / stribeck_velocity))


@dataclass
class FrictionFit:
    """Identified friction (SI units, per joint).

    Attributes:
        viscous: (nv,) b, N·m·s/rad.
        coulomb: (nv,) f_c, N·m.
        stribeck_velocity: v_s, rad/s.
        residual_rms: (nv,) RMS of the window residual divided by the window
            length h·N, N·m (an equivalent mean-torque misfit).
        windows: number of windows used.
    """

    viscous: np.ndarray
    coulomb: np.ndarray
    stribeck_velocity: float
    residual_rms: np.ndarray
    windows: int

    def as_dict(self) -> dict:
        """JSON-ready copy."""
        return {
            "viscous_N_m_s_per_rad": [float(x) for x in self.viscous],
            "coulomb_N_m": [float(x) for x in self.coulomb],
            "stribeck_velocity_rad_per_s": float(self.stribeck_velocity),
            "residual_rms_N_m": [float(x) for x in self.residual_rms],
            "windows": int(self.windows),
        }


def window_sums(
    *,
    terms: RigidBodyTerms,
    q: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    period: float,
    window: int,
    stride: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Unexplained momentum change per window and the windows' sample ranges.

    Args:
        terms: the observers' rigid-body model.
        q: (nq, N) measured positions; v: (nv, N) measured velocities;
        tau: (nv, N) commanded/measured torques (sample k acts over [t_k, t_k+1]).
        period: h, s (the log's sample period = the plant step).
        window: N, samples per window.
        stride: samples between window starts (default ``window``: disjoint).

    Returns:
        (d, starts): (nv, W) d = p_{k+N} − p_k − h·Σ(τ + β), N·m·s; (W,) k.
    """
    n_samples = q.shape[1]
    p = np.zeros_like(v)
    u = np.zeros_like(v)
    for k in range(n_samples):
        p[:, k], beta = terms.momentum_terms(q[:, k], v[:, k])
        u[:, k] = tau[:, k] + beta
    starts = np.arange(0, n_samples - window, window if stride is None else stride)
    d = p[:, starts + window] - p[:, starts] - period * _window_sum(u, starts, window)
    return d, starts


def _window_sum(a: np.ndarray, starts: np.ndarray, window: int) -> np.ndarray:
    """(rows, W) sums of a[:, k:k + window] for each start k (cumulative sums)."""
    csum = np.concatenate([np.zeros((a.shape[0], 1)), np.cumsum(a, axis=1)], axis=1)
    return csum[:, starts + window] - csum[:, starts]


def identify_joint_friction(
    *,
    terms: RigidBodyTerms,
    q: np.ndarray,
    v: np.ndarray,
    tau: np.ndarray,
    period: float,
    window: int | None = None,
    stride: int = 1,
    stribeck_grid: tuple[float, ...] = STRIBECK_GRID,
) -> FrictionFit:
    """Least-squares fit of per-joint viscous + Coulomb friction (see module doc).

    Args:
        terms: the observers' rigid-body model (same plant, same instance).
        q: (nq, N) measured joint positions over a free-motion run, rad.
        v: (nv, N) measured joint velocities, rad/s.
        tau: (nv, N) the torques the observers see (commanded or measured), N·m.
        period: sample period h, s; must equal the plant step.
        window: samples per summation window (≥ 2); default
            ``WINDOW_DURATION / period`` rounded.
        stride: samples between window starts (≥ 1; 1 = sliding windows,
            ``window`` = disjoint ones).
        stribeck_grid: candidate v_s values, rad/s (> 0).

    Returns:
        The fit with the smallest total residual over the grid.
    """
    q, v, tau = (np.asarray(a, dtype=float) for a in (q, v, tau))
    if q.ndim != 2 or q.shape[0] != terms.nq:
        raise ValueError(f"q must be ({terms.nq}, N), got shape {q.shape}")
    for name, a in (("v", v), ("tau", tau)):
        if a.shape != (terms.nv, q.shape[1]):
            raise ValueError(f"{name} must be ({terms.nv}, {q.shape[1]}), got shape {a.shape}")
    if not all(np.all(np.isfinite(a)) for a in (q, v, tau)):
        raise ValueError("q, v and tau must be finite for the friction identification")
    if not (isinstance(period, (int, float)) and 0 < period < np.inf):
        raise ValueError(f"period must be a finite step > 0 s, got {period!r}")
    if window is None:
        window = max(2, int(round(WINDOW_DURATION / period)))
    if isinstance(window, bool) or not isinstance(window, int) or window < 2:
        raise ValueError(f"window must be an integer >= 2, got {window!r}")
    if isinstance(stride, bool) or not isinstance(stride, int) or not 1 <= stride <= window:
        raise ValueError(f"stride must be an integer in [1, window = {window}], got {stride!r}")
    if q.shape[1] < 10 * window:
        raise ValueError(f"need at least {10 * window} samples, got {q.shape[1]}")
    grid = np.asarray(stribeck_grid, dtype=float)
    if grid.ndim != 1 or grid.size == 0 or np.any(~np.isfinite(grid)) or np.any(grid <= 0):
        raise ValueError(f"stribeck_grid must be positive numbers, got {stribeck_grid!r}")
    d, starts = window_sums(
        terms=terms, q=q, v=v, tau=tau, period=period, window=window, stride=stride
    )
    sum_v = -period * _window_sum(v, starts, window)  # (nv, W)
    best = None
    for vs in grid:
        sum_t = -period * _window_sum(np.tanh(v / vs), starts, window)
        params = np.zeros((terms.nv, 2))
        residual = np.zeros(terms.nv)
        for j in range(terms.nv):
            A = np.column_stack([sum_v[j], sum_t[j]])
            params[j], residual[j] = scipy.optimize.nnls(A, d[j])
        total = float(np.sum(residual**2))
        if best is None or total < best[0]:
            best = (total, vs, params.copy(), residual.copy())
    _, vs, params, residual = best
    rms = residual / np.sqrt(len(starts)) / (period * window)
    return FrictionFit(
        viscous=params[:, 0],
        coulomb=params[:, 1],
        stribeck_velocity=float(vs),
        residual_rms=rms,
        windows=len(starts),
    )
