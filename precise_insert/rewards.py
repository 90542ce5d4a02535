"""Reward functions of the five seed papers, as pure vectorised numpy functions.

Every reward is a plain function of named, SI-unit signals plus a frozen
parameter dataclass whose ``validate()`` raises ``ValueError`` naming the field.
Inputs broadcast like numpy ufuncs: scalars give 0-d arrays, arrays give
elementwise results of the broadcast shape. Non-finite inputs raise
``ValueError`` (no NaN travels on).

For composition, each reward also has a small callable class (``*Reward``)
that reads its signals from a mapping (``signals["f_radial"]`` …) so that an
environment can sum any of them with :class:`WeightedSum` or build one by name
with :func:`make_reward`.

Signal names used by the callable classes (all SI):

=================  =====================================================
``f_radial``       radial contact force ‖(f_x, f_y)‖₂, N
``d_z``            axial feed of the last step, m
``k``              insertion step count in the episode (1, 2, …)
``success``        bool, the goal was reached at this step
``d_xy``           planar distance of the peg tip to the hole centre, m
``position_error`` ‖p_TE‖₂, position error to the target pose, m
``rotation_error`` ‖(θx, θy)‖₂ of the angle-axis error to the target, rad
=================  =====================================================
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from precise_insert import checks

__all__ = [
    "DistanceRewardParams",
    "DistanceReward",
    "FuzzyRewardParams",
    "HierarchicalRewardParams",
    "HierarchicalReward",
    "LogRatioRewardParams",
    "LogRatioForceReward",
    "PoseRewardParams",
    "PoseReward",
    "SparseRewardParams",
    "SparseReward",
    "WeightedSum",
    "SEED002_SPARSE",
    "SEED004_SPARSE",
    "distance_out_of_zone",
    "distance_reward",
    "fuzzy_firing_strengths",
    "fuzzy_memberships",
    "fuzzy_reward",
    "hierarchical_reward",
    "hierarchical_violation",
    "log_ratio_force_reward",
    "make_reward",
    "pose_error_norms",
    "pose_reward",
    "radial_force",
    "sparse_reward",
    "step_modulation",
]


# ----------------------------------------------------------------------------
# input and parameter checks
# ----------------------------------------------------------------------------


# ----------------------------------------------------------------------------
# seed 000, eq 8: log-ratio radial-force reward and step modulation K = e^r
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class LogRatioRewardParams:
    """Parameters of seed 000's radial-force reward (eq 8).

    Attributes:
        F_T: radial-force threshold, N (paper: 100 mN).
        delta: proximity threshold δ, N (paper: 20 mN). The positive branch is
            taken while F_R − F_T ≤ δ.
        beta: scale β inside the logarithm, dimensionless. The paper does not
            report its value; 1.0 is our default.
    """

    F_T: float = 0.100
    delta: float = 0.020
    beta: float = 1.0

    def validate(self) -> LogRatioRewardParams:
        """Raise ValueError naming the field on an impossible value."""
        checks.positive("LogRatioRewardParams.F_T", self.F_T)
        checks.number("LogRatioRewardParams.delta", self.delta)
        if self.delta < 0.0:
            raise ValueError(f"LogRatioRewardParams.delta must be >= 0, got {self.delta!r}")
        checks.positive("LogRatioRewardParams.beta", self.beta)
        return self


def radial_force(f_x: ArrayLike, f_y: ArrayLike) -> np.ndarray:
    """Radial force F_R = sqrt(f_x² + f_y²), N; inputs in N, broadcast."""
    return np.hypot(checks.finite_array("f_x", f_x), checks.finite_array("f_y", f_y))


def log_ratio_force_reward(
    f_radial: ArrayLike, params: LogRatioRewardParams | None = None
) -> np.ndarray:
    """Seed 000 eq 8, elementwise over ``f_radial``.

    r = min(1, ln(1 + β F_T/F_R))    if F_R − F_T ≤ δ,
    r = max(−1, −ln(1 + β F_R/F_T))  otherwise.

    The logarithm is the natural one (the paper writes "log"). At F_R = 0 the
    ratio F_T/F_R is infinite and the first branch saturates at 1. Note that
    the paper's condition makes the reward positive up to F_T + δ, i.e. δ is a
    tolerance above the threshold; we keep the equation as written.

    Args:
        f_radial: radial force F_R ≥ 0, N, any shape.
        params: reward parameters; defaults to the paper's values.

    Returns:
        Reward in [−1, 1], same shape as ``f_radial``.
    """
    p = LogRatioRewardParams() if params is None else params
    p.validate()
    f_r = checks.non_negative_array("f_radial", f_radial)
    with np.errstate(divide="ignore"):
        ratio_low = np.where(f_r > 0.0, p.F_T / np.where(f_r > 0.0, f_r, 1.0), np.inf)
    positive = np.minimum(1.0, np.log1p(p.beta * ratio_low))
    negative = np.maximum(-1.0, -np.log1p(p.beta * f_r / p.F_T))
    return np.where(f_r - p.F_T <= p.delta, positive, negative)


def step_modulation(reward: ArrayLike) -> np.ndarray:
    """Seed 000's insertion step-length factor K = e^r, elementwise (dimensionless)."""
    return np.exp(checks.finite_array("reward", reward))


# ----------------------------------------------------------------------------
# seed 001, eqs 21-23: hierarchical reward with a Mamdani fuzzy reward
# ----------------------------------------------------------------------------

# Rows: f_r small, medium, large; columns: d_z small, medium, large.
_DEFAULT_RULES = (
    (-0.50, -0.25, 0.00),
    (-0.50, -0.50, -0.75),
    (-0.75, -1.00, -1.00),
)


def _check_peaks(name: str, peaks: Sequence[float]) -> None:
    arr = np.asarray(peaks, dtype=float)
    if arr.ndim != 1 or arr.size < 2 or not np.all(np.isfinite(arr)):
        raise ValueError(f"FuzzyRewardParams.{name} must be >= 2 finite numbers, got {peaks!r}")
    if arr[0] != 0.0 or np.any(np.diff(arr) <= 0.0):
        raise ValueError(
            f"FuzzyRewardParams.{name} must start at 0 and increase strictly, got {peaks!r}"
        )


@dataclass(frozen=True)
class FuzzyRewardParams:
    """Mamdani fuzzy reward Φ(f_r, d_z) of seed 001 (eq 23, Fig. 6).

    Each input is fuzzified by triangular membership functions that form a
    partition of unity: term j peaks (value 1) at ``peaks[j]`` and falls
    linearly to 0 at its neighbours' peaks; the first and last terms are
    shoulders. The last peak is the end of the input's range.

    The paper shows the membership functions and rules only as a figure (Fig.
    6), not in the text. Our reading, kept as the default: three terms (small,
    medium, large) per input, evenly spaced over f_r ∈ [0, 30] mN and d_z ∈
    [0, 400] µm, and a rule table that rewards a larger feed while the radial
    force is small and penalises it once the force is large:

    ==========  ========  ========  ========
    f_r \\ d_z   small     medium    large
    ==========  ========  ========  ========
    small       −0.50     −0.25      0.00
    medium      −0.50     −0.50     −0.75
    large       −0.75     −1.00     −1.00
    ==========  ========  ========  ========

    Attributes:
        f_r_peaks: peaks of the f_r terms, N, strictly increasing from 0.
        d_z_peaks: peaks of the d_z terms, m, strictly increasing from 0.
        rule_table: consequent value R_ij in [−1, 0] of the rule
            "f_r is term i AND d_z is term j", shape (len(f_r_peaks),
            len(d_z_peaks)). R_ij is the peak of that rule's (symmetric,
            triangular) output membership function.
    """

    f_r_peaks: tuple[float, ...] = (0.0, 0.015, 0.030)
    d_z_peaks: tuple[float, ...] = (0.0, 200e-6, 400e-6)
    rule_table: tuple[tuple[float, ...], ...] = _DEFAULT_RULES

    @property
    def f_r_max(self) -> float:
        """Upper end of the radial-force range, N."""
        return float(self.f_r_peaks[-1])

    @property
    def d_z_max(self) -> float:
        """Upper end of the axial-feed range, m."""
        return float(self.d_z_peaks[-1])

    def validate(self) -> FuzzyRewardParams:
        """Raise ValueError naming the field on an impossible value."""
        _check_peaks("f_r_peaks", self.f_r_peaks)
        _check_peaks("d_z_peaks", self.d_z_peaks)
        try:
            table = np.asarray(self.rule_table, dtype=float)
        except (TypeError, ValueError) as err:
            raise ValueError(
                f"FuzzyRewardParams.rule_table must be a rectangular table of numbers, "
                f"got {self.rule_table!r}"
            ) from err
        shape = (len(self.f_r_peaks), len(self.d_z_peaks))
        if table.shape != shape:
            raise ValueError(
                f"FuzzyRewardParams.rule_table must have shape {shape} "
                f"(f_r terms x d_z terms), got {self.rule_table!r}"
            )
        if not np.all(np.isfinite(table)) or np.any(table < -1.0) or np.any(table > 0.0):
            raise ValueError(
                f"FuzzyRewardParams.rule_table entries must lie in [-1, 0], got {self.rule_table!r}"
            )
        return self


def fuzzy_memberships(x: ArrayLike, peaks: Sequence[float]) -> np.ndarray:
    """Triangular partition-of-unity memberships of ``x``.

    Args:
        x: crisp input, any shape (same unit as ``peaks``); values outside
            [peaks[0], peaks[-1]] take the membership of the nearest end.
        peaks: strictly increasing peaks of the n terms.

    Returns:
        Memberships in [0, 1], shape ``x.shape + (n,)``; they sum to 1.
    """
    xs = np.asarray(x, dtype=float)
    c = np.asarray(peaks, dtype=float)
    # np.interp of the j-th unit vector over the peaks is exactly the j-th
    # triangle (with shoulders at both ends).
    eye = np.eye(c.size)
    return np.stack([np.interp(xs, c, eye[j]) for j in range(c.size)], axis=-1)


def fuzzy_firing_strengths(
    f_radial: ArrayLike, d_z: ArrayLike, params: FuzzyRewardParams | None = None
) -> np.ndarray:
    """Rule firing strengths ζ_ij = min(μ_i(f_r), μ_j(d_z)) (Mamdani AND).

    Args:
        f_radial: radial force, N, in [0, f_r_max] (values above are clipped).
        d_z: axial feed, m; clipped to [0, d_z_max].
        params: fuzzy system; defaults to :class:`FuzzyRewardParams`.

    Returns:
        Strengths in [0, 1], shape ``broadcast(f_radial, d_z).shape + (n_f, n_d)``.
    """
    p = FuzzyRewardParams() if params is None else params
    p.validate()
    f_r, dz = np.broadcast_arrays(
        checks.finite_array("f_radial", f_radial), checks.finite_array("d_z", d_z)
    )
    mu_f = fuzzy_memberships(np.clip(f_r, 0.0, p.f_r_max), p.f_r_peaks)
    mu_d = fuzzy_memberships(np.clip(dz, 0.0, p.d_z_max), p.d_z_peaks)
    return np.minimum(mu_f[..., :, None], mu_d[..., None, :])


def fuzzy_reward(
    f_radial: ArrayLike, d_z: ArrayLike, params: FuzzyRewardParams | None = None
) -> np.ndarray:
    """Seed 001 eq 23: r₂ = Φ(f_r, d_z) = Σ R_i ζ_i / Σ ζ_i over the fired rules.

    Mamdani inference with min as AND; "weighted average" defuzzification,
    read as the firing-strength-weighted mean of each fired rule's consequent
    peak R_i (each rule counted once, as the sum in eq 23 runs over rules).
    This equals the centroid of the sum of the rules' output triangles scaled
    by ζ_i when those triangles have equal widths (the tests check that).

    The feed ``d_z`` is clipped to [0, d_z_max] (a retraction counts as zero
    feed). ``f_radial`` above f_r_max is outside the fuzzy system; use
    :func:`hierarchical_reward`, which returns −1 there. Here it is clipped.

    Args:
        f_radial: radial force ‖(f_x, f_y)‖, N, ≥ 0, any shape.
        d_z: axial feed of the step, m, broadcastable with ``f_radial``.
        params: fuzzy system; defaults to the paper's ranges and our rule table.

    Returns:
        Reward in [−1, 0] of the broadcast shape.
    """
    p = FuzzyRewardParams() if params is None else params
    checks.non_negative_array("f_radial", f_radial)
    zeta = fuzzy_firing_strengths(f_radial, d_z, p)
    table = np.asarray(p.rule_table, dtype=float)
    total = zeta.sum(axis=(-2, -1))
    # Partition-of-unity inputs: the strongest rule fires with at least 0.5.
    assert np.all(total >= 0.5 - 1e-12), "fuzzy partition lost unity"
    return (zeta * table).sum(axis=(-2, -1)) / total


@dataclass(frozen=True)
class HierarchicalRewardParams:
    """Seed 001's hierarchical reward (eqs 21-22).

    Attributes:
        k_max: maximum number of insertion steps (paper: 50).
        fuzzy: the fuzzy step reward Φ; its f_r range is the allowed force range.
    """

    k_max: int = 50
    fuzzy: FuzzyRewardParams = field(default_factory=FuzzyRewardParams)

    def validate(self) -> HierarchicalRewardParams:
        """Raise ValueError naming the field on an impossible value."""
        if isinstance(self.k_max, bool) or not isinstance(self.k_max, (int, np.integer)):
            raise ValueError(f"HierarchicalRewardParams.k_max must be an int, got {self.k_max!r}")
        if self.k_max < 1:
            raise ValueError(f"HierarchicalRewardParams.k_max must be >= 1, got {self.k_max!r}")
        if not isinstance(self.fuzzy, FuzzyRewardParams):
            raise ValueError(
                f"HierarchicalRewardParams.fuzzy must be a FuzzyRewardParams, got {self.fuzzy!r}"
            )
        self.fuzzy.validate()
        return self


def hierarchical_violation(
    f_radial: ArrayLike, k: ArrayLike, params: HierarchicalRewardParams | None = None
) -> np.ndarray:
    """True where seed 001 terminates with −1: f_r > f_r_max or k > k_max.

    Args:
        f_radial: radial force, N, ≥ 0.
        k: insertion step count, ≥ 0.
        params: reward parameters.

    Returns:
        Bool array of the broadcast shape.
    """
    p = HierarchicalRewardParams() if params is None else params
    p.validate()
    f_r = checks.non_negative_array("f_radial", f_radial)
    ks = checks.non_negative_array("k", k)
    return (f_r > p.fuzzy.f_r_max) | (ks > p.k_max)


def hierarchical_reward(
    f_radial: ArrayLike,
    d_z: ArrayLike,
    k: ArrayLike,
    success: ArrayLike,
    params: HierarchicalRewardParams | None = None,
) -> np.ndarray:
    """Seed 001 eq 21: r₁ at the successful end of an episode, else r₂; −1 on violation.

    Per element, in this order:
      * −1 if f_r is out of range (f_r > f_r_max) or k > k_max (the paper
        terminates the episode with r₂ = −1),
      * r₁ = 1 − k/k_max (eq 22) if the insertion succeeded at this step,
      * r₂ = Φ(f_r, d_z) (eq 23) otherwise.

    Args:
        f_radial: radial force ‖(f_x, f_y)‖, N, ≥ 0.
        d_z: axial feed of the step, m.
        k: insertion steps taken so far in the episode (this one included).
        success: bool, the insertion finished at this step.
        params: reward parameters; defaults to the paper's.

    Returns:
        Reward of the broadcast shape, in [−1, 1).
    """
    p = HierarchicalRewardParams() if params is None else params
    violation = hierarchical_violation(f_radial, k, p)
    done = checks.bool_array("success", success)
    r1 = 1.0 - checks.finite_array("k", k) / p.k_max
    r2 = fuzzy_reward(f_radial, d_z, p.fuzzy)
    return np.where(violation, -1.0, np.where(done, r1, r2))


# ----------------------------------------------------------------------------
# seeds 002 and 004: sparse rewards
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class SparseRewardParams:
    """Sparse reward: ``step`` on every transition, ``success`` when the goal is reached.

    Attributes:
        step: reward of a step that does not reach the goal (seed 002: −1).
        success: reward of the step reaching the goal (seed 002: +100; seed 004: 0).
    """

    step: float = -1.0
    success: float = 100.0

    def validate(self) -> SparseRewardParams:
        """Raise ValueError naming the field on an impossible value."""
        checks.number("SparseRewardParams.step", self.step)
        checks.number("SparseRewardParams.success", self.success)
        if self.success <= self.step:
            raise ValueError(
                f"SparseRewardParams.success must exceed step ({self.step!r}), got {self.success!r}"
            )
        return self


SEED002_SPARSE = SparseRewardParams(step=-1.0, success=100.0)
SEED004_SPARSE = SparseRewardParams(step=-1.0, success=0.0)


def sparse_reward(success: ArrayLike, params: SparseRewardParams | None = None) -> np.ndarray:
    """Sparse reward: ``params.success`` where ``success`` else ``params.step``.

    Args:
        success: bool (or 0/1) array, the goal was reached at this step.
        params: defaults to seed 002's (−1 per step, +100 on success).

    Returns:
        Float array of ``success``'s shape.
    """
    p = SEED002_SPARSE if params is None else params
    p.validate()
    return np.where(checks.bool_array("success", success), float(p.success), float(p.step))


# ----------------------------------------------------------------------------
# seed 003, eq 8: planar distance reward
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class DistanceRewardParams:
    """Seed 003's distance reward.

    Attributes:
        K: radius of the early-termination zone around the hole centre, m
            (paper: 70 mm); also the length scale of the reward.
    """

    K: float = 0.070

    def validate(self) -> DistanceRewardParams:
        """Raise ValueError naming the field on an impossible value."""
        checks.positive("DistanceRewardParams.K", self.K)
        return self


def distance_reward(d_xy: ArrayLike, params: DistanceRewardParams | None = None) -> np.ndarray:
    """Seed 003 eq 8: r = exp(−2 d_xy / K) − 1, in (−1, 0].

    Args:
        d_xy: planar distance of the peg tip to the hole centre, m, ≥ 0.
        params: defaults to K = 70 mm.

    Returns:
        Reward of ``d_xy``'s shape.
    """
    p = DistanceRewardParams() if params is None else params
    p.validate()
    return np.expm1(-2.0 * checks.non_negative_array("d_xy", d_xy) / p.K)


def distance_out_of_zone(d_xy: ArrayLike, params: DistanceRewardParams | None = None) -> np.ndarray:
    """True where the tip left seed 003's termination zone (d_xy > K)."""
    p = DistanceRewardParams() if params is None else params
    p.validate()
    return checks.non_negative_array("d_xy", d_xy) > p.K


# ----------------------------------------------------------------------------
# seed 004: dense pose reward
# ----------------------------------------------------------------------------


@dataclass(frozen=True)
class PoseRewardParams:
    """Seed 004's dense pose reward scales.

    Attributes:
        sigma_P: position scale σ_P, m (paper: 0.015).
        sigma_R: orientation scale σ_R, rad (paper: 0.7).
    """

    sigma_P: float = 0.015
    sigma_R: float = 0.7

    def validate(self) -> PoseRewardParams:
        """Raise ValueError naming the field on an impossible value."""
        checks.positive("PoseRewardParams.sigma_P", self.sigma_P)
        checks.positive("PoseRewardParams.sigma_R", self.sigma_R)
        return self


def pose_error_norms(p_TE: ArrayLike, R_TE: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Seed 004's error norms Δ^P and Δ^R of the pose of E relative to the target T.

    Δ^P = ‖p_TE‖₂. Δ^R = ‖(θx, θy)‖₂ where θ is the angle-axis vector of
    R_TE, expressed in T; rotation about the target's z axis is ignored, as
    the insertion is invariant to it.

    Args:
        p_TE: position of Eo in T, m, shape (..., 3).
        R_TE: rotation matrices of E in T, shape (..., 3, 3).

    Returns:
        (Δ^P in m, Δ^R in rad), each of shape (...).
    """
    from scipy.spatial.transform import Rotation

    p = checks.finite_array("p_TE", p_TE)
    R = checks.finite_array("R_TE", R_TE)
    if p.shape[-1:] != (3,):
        raise ValueError(f"p_TE must have shape (..., 3), got shape {p.shape}")
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"R_TE must have shape (..., 3, 3), got shape {R.shape}")
    rotvec = Rotation.from_matrix(R.reshape(-1, 3, 3)).as_rotvec().reshape(R.shape[:-1])
    return np.linalg.norm(p, axis=-1), np.linalg.norm(rotvec[..., :2], axis=-1)


def pose_reward(
    position_error: ArrayLike,
    rotation_error: ArrayLike,
    params: PoseRewardParams | None = None,
) -> np.ndarray:
    """Seed 004 dense reward r = ½(exp(−Δ^R/σ_R) + exp(−Δ^P/σ_P)) − 1, in [−1, 0].

    Args:
        position_error: Δ^P ≥ 0, m.
        rotation_error: Δ^R ≥ 0, rad (broadcastable with ``position_error``).
        params: defaults to σ_P = 0.015, σ_R = 0.7.

    Returns:
        Reward of the broadcast shape.
    """
    p = PoseRewardParams() if params is None else params
    p.validate()
    dp = checks.non_negative_array("position_error", position_error)
    dr = checks.non_negative_array("rotation_error", rotation_error)
    return 0.5 * (np.exp(-dr / p.sigma_R) + np.exp(-dp / p.sigma_P)) - 1.0


# ----------------------------------------------------------------------------
# composition: rewards as callables of named signals
# ----------------------------------------------------------------------------

Signals = Mapping[str, ArrayLike]


def _signal(signals: Signals, name: str, owner: str) -> ArrayLike:
    try:
        return signals[name]
    except KeyError:
        raise ValueError(
            f"{owner} needs signal {name!r}, got signals {sorted(signals)!r}"
        ) from None


@dataclass(frozen=True)
class _RewardTerm:
    """Base of the callable rewards: validates params once, reads named signals."""

    signals: tuple[str, ...] = dataclasses.field(init=False, default=())

    def __post_init__(self) -> None:
        params = getattr(self, "params", None)
        if params is not None:
            params.validate()

    def _get(self, signals: Signals) -> list[ArrayLike]:
        return [_signal(signals, n, type(self).__name__) for n in self.signals]


@dataclass(frozen=True)
class LogRatioForceReward(_RewardTerm):
    """Seed 000 eq 8 over signal ``f_radial``."""

    params: LogRatioRewardParams = field(default_factory=LogRatioRewardParams)
    signals: tuple[str, ...] = dataclasses.field(init=False, default=("f_radial",))

    def __call__(self, signals: Signals) -> np.ndarray:
        return log_ratio_force_reward(*self._get(signals), self.params)


@dataclass(frozen=True)
class HierarchicalReward(_RewardTerm):
    """Seed 001 eq 21 over signals ``f_radial``, ``d_z``, ``k``, ``success``."""

    params: HierarchicalRewardParams = field(default_factory=HierarchicalRewardParams)
    signals: tuple[str, ...] = dataclasses.field(
        init=False, default=("f_radial", "d_z", "k", "success")
    )

    def __call__(self, signals: Signals) -> np.ndarray:
        return hierarchical_reward(*self._get(signals), self.params)


@dataclass(frozen=True)
class SparseReward(_RewardTerm):
    """Seeds 002/004 sparse reward over signal ``success``."""

    params: SparseRewardParams = SEED002_SPARSE
    signals: tuple[str, ...] = dataclasses.field(init=False, default=("success",))

    def __call__(self, signals: Signals) -> np.ndarray:
        return sparse_reward(*self._get(signals), self.params)


@dataclass(frozen=True)
class DistanceReward(_RewardTerm):
    """Seed 003 eq 8 over signal ``d_xy``."""

    params: DistanceRewardParams = field(default_factory=DistanceRewardParams)
    signals: tuple[str, ...] = dataclasses.field(init=False, default=("d_xy",))

    def __call__(self, signals: Signals) -> np.ndarray:
        return distance_reward(*self._get(signals), self.params)


@dataclass(frozen=True)
class PoseReward(_RewardTerm):
    """Seed 004 dense reward over signals ``position_error``, ``rotation_error``."""

    params: PoseRewardParams = field(default_factory=PoseRewardParams)
    signals: tuple[str, ...] = dataclasses.field(
        init=False, default=("position_error", "rotation_error")
    )

    def __call__(self, signals: Signals) -> np.ndarray:
        return pose_reward(*self._get(signals), self.params)


RewardFn = Callable[[Signals], np.ndarray]


@dataclass(frozen=True)
class WeightedSum:
    """Σ w_i · term_i(signals) over (weight, term) pairs; broadcasts like numpy.

    Attributes:
        terms: (weight, reward callable) pairs; weights finite.
    """

    terms: tuple[tuple[float, RewardFn], ...]

    def __post_init__(self) -> None:
        if len(self.terms) == 0:
            raise ValueError("WeightedSum.terms must not be empty, got ()")
        for i, pair in enumerate(self.terms):
            if not (isinstance(pair, tuple) and len(pair) == 2 and callable(pair[1])):
                raise TypeError(f"WeightedSum.terms[{i}] must be (weight, callable), got {pair!r}")
            checks.number(f"WeightedSum.terms[{i}].weight", pair[0])

    @property
    def signals(self) -> tuple[str, ...]:
        """Union of the terms' signal names, in first-seen order."""
        names: dict[str, None] = {}
        for _, term in self.terms:
            names.update(dict.fromkeys(getattr(term, "signals", ())))
        return tuple(names)

    def __call__(self, signals: Signals) -> np.ndarray:
        return sum(w * np.asarray(term(signals), dtype=float) for w, term in self.terms)


_REGISTRY: dict[str, tuple[type, type]] = {
    "log_ratio": (LogRatioForceReward, LogRatioRewardParams),
    "hierarchical": (HierarchicalReward, HierarchicalRewardParams),
    "sparse": (SparseReward, SparseRewardParams),
    "distance": (DistanceReward, DistanceRewardParams),
    "pose": (PoseReward, PoseRewardParams),
}


def make_reward(name: str, params: Any = None) -> RewardFn:
    """Build a callable reward by name.

    Args:
        name: one of ``log_ratio`` (seed 000), ``hierarchical`` (001),
            ``sparse`` (002; pass ``SEED004_SPARSE`` for 004), ``distance``
            (003), ``pose`` (004 dense).
        params: that reward's parameter dataclass; None for the defaults.

    Returns:
        A callable ``reward(signals) -> ndarray`` with a ``signals`` attribute.
    """
    if name not in _REGISTRY:
        raise ValueError(f"reward name must be one of {sorted(_REGISTRY)!r}, got {name!r}")
    cls, params_cls = _REGISTRY[name]
    if params is None:
        return cls()
    if not isinstance(params, params_cls):
        raise TypeError(
            f"params for reward {name!r} must be a {params_cls.__name__}, got {params!r}"
        )
    return cls(params=params)
