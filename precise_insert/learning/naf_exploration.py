"""Seed 001's r^in (eqs 23, 25, 26): the reward the base action alone would have earned.

NAF's adaptive exploration (:class:`~precise_insert.learning.naf.AdaptiveExploration`)
updates δ, σ from the incremental reward Δr = r − r^in (eq 25), where r is
the env's reward for the executed action a_t = a_in + a^μ (base + residual)
and r^in the reward of the base action a_in alone. The base action was never
executed, so its radial force is approximated by eq 26, a linear model of the
force in the feed between the previous state and the current one:

    f_r(t) = f_{t−1} + (a_in / a_t)·(f_t − f_{t−1}),    r^in = Φ(f_r(t), d_z^in)

with Φ the fuzzy reward of eq 23 (:func:`precise_insert.rewards.fuzzy_reward`,
the env's :class:`~precise_insert.rewards.FuzzyRewardParams`).

Our reading of eq 26 on ``Insertion-v0`` with the GMR base (stage steps
[d_x, d_y, d_z] in m):

- **The scalars a_in, a_t are the axial feeds.** The paper's a_in, a_t are
  scalars in eq 26 and a_in is Φ's second argument, the axial feed step d_z.
  We use the commanded feeds along the insertion direction −z_H of the base
  action (``info["feed_base"]``) and of the executed step
  (``info["feed_commanded"]``), m; the ratio a_in / a_t is dimensionless.
- **d_z^in.** Our env's reward reads the feed the step *realised* (depth
  gained, ``info["d_z"]``), which the compliant stage makes smaller than the
  commanded feed once the part touches. Comparing Φ at the commanded base
  feed with the env's Φ at the realised feed would make Δr < 0 at every
  contact step whatever the exploration did, and drive δ to its bound. So by
  default (``d_z="realised"``) the base's feed is scaled by the same linear
  model as the force, d_z^in = (a_in / a_t)·d_z: with a zero residual
  (a_in = a_t) r^in equals the env's fuzzy reward exactly and Δr = 0. On the
  paper's position-controlled stage the realised feed is the commanded one
  and both readings coincide; ``d_z="commanded"`` uses d_z^in = a_in as printed.
- **a_t ≈ 0.** When |a_t| ≤ ``feed_eps`` the executed step had no axial feed
  to scale, so eq 26 has no slope: we take the ratio as 1 (f_r = f_t and, with
  ``d_z="realised"``, d_z^in = d_z), which gives Δr = 0 on an ordinary step —
  no exploration signal rather than a division by ~0. Elsewhere the linear
  model may extrapolate (|a_in / a_t| > 1, or < 0 when the residual reverses
  the feed); f_r is then clipped to ≥ 0 and Φ saturates both inputs at its
  ranges, so r^in stays in [−1, 0] and finite.
- **r vs r^in.** As in eq 25, r is the env's hierarchical reward (eq 21):
  r₁ = 1 − k/k_max on the inserting step, −1 on a violation, Φ otherwise;
  r^in is always Φ (the paper's r^in = Φ(f_r(t), a_in)). The inserting step
  thus counts as a large Δr > 0 (σ shrinks), a violation as Δr ≤ 0.
- **Episode start.** f_{t−1} of the first step is the radial force at the
  reset state (``reset(info)`` with the reset info's ``f_radial``); a step
  after a simulator failure (no readings) gives r^in = r, i.e. Δr = 0.

With any other env reward no r^in is built (:func:`fuzzy_baseline_for`
returns None) and NAF keeps Δr = 0: its noise stays N(0, σ0²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from precise_insert import checks
from precise_insert.rewards import FuzzyRewardParams, HierarchicalReward, fuzzy_reward

__all__ = ["FuzzyBaselineConfig", "FuzzyBaselineReward", "fuzzy_baseline_for",
           "interpolated_force"]

D_Z_READINGS = ("realised", "commanded")
_STEP_KEYS = ("f_radial", "d_z", "feed_commanded", "feed_base")


@dataclass(frozen=True)
class FuzzyBaselineConfig:
    """Settings of :class:`FuzzyBaselineReward` (see the module docstring).

    Attributes:
        feed_eps: |a_t| at or below which the executed axial feed counts as
            zero (ratio taken as 1), m; default 10 nm, 1/4000 of the GMR
            base's 40 µm step limit.
        d_z: "realised" (d_z^in = (a_in/a_t)·d_z, the default) or
            "commanded" (d_z^in = a_in, eq 26 as printed).
    """

    feed_eps: float = 1e-8
    d_z: str = "realised"

    def validate(self) -> FuzzyBaselineConfig:
        """Raise ValueError/TypeError naming the field; returns self."""
        checks.positive("FuzzyBaselineConfig.feed_eps", self.feed_eps)
        if self.d_z not in D_Z_READINGS:
            raise ValueError(f"FuzzyBaselineConfig.d_z must be one of {D_Z_READINGS}, "
                             f"got {self.d_z!r}")
        return self


def interpolated_force(
    f_prev: float, f_now: float, feed_base: float, feed_executed: float, *, feed_eps: float
) -> tuple[float, float]:
    """Eq 26: f_r = f_{t−1} + (a_in / a_t)·(f_t − f_{t−1}), clipped to ≥ 0.

    Args:
        f_prev: radial force before the step f_{t−1}, N.
        f_now: radial force after the step f_t, N.
        feed_base: a_in, the base action's axial feed, m.
        feed_executed: a_t, the executed step's axial feed, m.
        feed_eps: |a_t| ≤ feed_eps counts as zero feed: the ratio is taken as 1.

    Returns:
        (f_r (N, ≥ 0), the ratio a_in / a_t used).
    """
    values = [checks.number(n, v) for n, v in (("f_prev", f_prev), ("f_now", f_now),
                                               ("feed_base", feed_base),
                                               ("feed_executed", feed_executed))]
    f_prev, f_now, feed_base, feed_executed = values
    ratio = 1.0 if abs(feed_executed) <= feed_eps else feed_base / feed_executed
    return max(0.0, f_prev + ratio * (f_now - f_prev)), ratio


class FuzzyBaselineReward:
    """r^in of seed 001 for NAF's ``baseline_reward`` (see the module docstring).

    Holds the previous step's radial force; :meth:`reset` starts an episode.

    Args:
        fuzzy: the env's fuzzy reward parameters Φ.
        config: settings (validated).

    Attributes:
        last: the last step's terms ``f_r`` (N), ``ratio``, ``d_z_in`` (m) and
            ``r_in`` (empty before the first step).
    """

    def __init__(self, fuzzy: FuzzyRewardParams, config: FuzzyBaselineConfig | None = None):
        checks.instance("fuzzy", fuzzy, FuzzyRewardParams)
        self.fuzzy = fuzzy.validate()
        self.config = (config or FuzzyBaselineConfig()).validate()
        self._f_prev: float | None = None
        self.last: dict[str, float] = {}

    def reset(self, info: dict) -> None:
        """Start an episode at the reset state (``info["f_radial"]``, N)."""
        if "f_radial" not in info:
            raise ValueError(f"reset info needs 'f_radial' (N) for eq 26, got keys {sorted(info)}")
        self._f_prev = checks.number("info['f_radial']", info["f_radial"])
        self.last = {}

    def __call__(self, action: np.ndarray, reward: float, info: dict) -> float:
        """r^in of the step just taken (``action`` is not needed: the info has the feeds)."""
        if info.get("truncation_reason") == "simulator_failure":
            self._f_prev = None
            return float(reward)  # no readings: Δr = 0
        if self._f_prev is None:
            raise RuntimeError("FuzzyBaselineReward.reset(info) must start each episode")
        missing = [k for k in _STEP_KEYS if k not in info]
        if missing:
            raise ValueError(f"step info lacks {missing} for eq 26 (an Insertion-v0 with the "
                             f"GMR base provides them), got keys {sorted(info)}")
        c = self.config
        f_now = checks.number("info['f_radial']", info["f_radial"])
        f_r, ratio = interpolated_force(self._f_prev, f_now, info["feed_base"],
                                        info["feed_commanded"], feed_eps=c.feed_eps)
        if c.d_z == "realised":
            d_z_in = ratio * checks.number("info['d_z']", info["d_z"])
        else:
            d_z_in = checks.number("info['feed_base']", info["feed_base"])
        r_in = float(fuzzy_reward(f_r, d_z_in, self.fuzzy))
        assert math.isfinite(r_in), "fuzzy reward of finite inputs is finite"
        self._f_prev = f_now
        self.last = {"f_r": f_r, "ratio": ratio, "d_z_in": d_z_in, "r_in": r_in}
        return r_in


def fuzzy_baseline_for(env, config: FuzzyBaselineConfig | None = None):
    """The r^in builder for ``env`` when its reward is seed 001's hierarchical one, else None.

    Args:
        env: a (possibly wrapped) gymnasium env; an ``InsertionEnv`` with
            ``config.reward == "hierarchical"`` and the GMR base qualifies.
        config: settings of the builder.

    Returns:
        A :class:`FuzzyBaselineReward` over the env's fuzzy parameters, or
        None (NAF then keeps Δr = 0, fixed noise).
    """
    inner = getattr(env, "unwrapped", env)
    reward_fn = getattr(inner, "reward_function", None)
    base = getattr(getattr(inner, "config", None), "base_policy", None)
    if not isinstance(reward_fn, HierarchicalReward) or base != "gmr":
        return None
    return FuzzyBaselineReward(reward_fn.params.fuzzy, config)
