"""Scripted force-guided demonstrations (seeds 000 and 001) and their ``.npz`` format.

The demonstrators stand in for the human demonstrators of seed 000 (micro
peg, five discrete stage actions) and seed 001 (pin header, continuous stage
steps). Both read nothing but the environment's observation and info, and
both are pure state feedback on the contact force on the part, in W:

- :class:`StageStepDemonstrator` (seed 001, :class:`~precise_insert.envs.InsertionEnv`
  with base policy "gmr"): steps down while the radial force is small,
  slows and stops descending as it grows, moves laterally *along* the measured
  lateral force (the force the hole exerts on the part points away from the
  wall it presses on, so moving along it relieves it), and backs off on a
  large axial force.
- :class:`DiscreteDemonstrator` (seed 000, :class:`~precise_insert.envs.DiscreteInsertionEnv`):
  a discrete admittance over the coupled actions: each action's sign vector
  [d_x, d_y, θ_x, θ_y] is scored against the normalised wrench [F_x/F_T,
  F_y/F_T, M_x/M_T, M_y/M_T] (translate along the lateral force, rotate along
  the moment), and the best action is taken when it scores above 1, else
  action 0 (straight down). The moments dominate under the 1° start tilt, so
  it mostly removes tilt. All five actions of seed 000 descend, so it cannot
  back off.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from precise_insert import checks
from precise_insert.controllers.discrete_actions import ACTION_SIGNS

__all__ = [
    "DiscreteDemoParams",
    "DiscreteDemonstrator",
    "StageStepDemoParams",
    "StageStepDemonstrator",
]


def _force3(force: object) -> np.ndarray:
    f = np.asarray(force, dtype=float)
    if f.shape != (3,) or not np.all(np.isfinite(f)):
        raise ValueError(f"force must be 3 finite values [f_x, f_y, f_z] in N, got {force!r}")
    return f


@dataclass
class StageStepDemoParams:
    """Gains of :class:`StageStepDemonstrator` (SI units).

    Attributes:
        step_down: descent per policy step while the radial force is below
            ``radial_force_low``, m (seed 001's d_z range is [0, 400] µm).
        radial_force_low: radial force up to which it descends at full step, N.
        radial_force_high: radial force from which it stops descending, N;
            in between the descent falls linearly.
        lateral_gain: lateral step per newton of lateral force, along it, m/N.
        lateral_step_max: bound on the length of the lateral step, m.
        axial_force_backoff: axial contact force f_z on the part above which
            it backs off instead of descending, N.
        backoff_step: rise per step when backing off, m.
        approach_step: descent per step (instead of ``step_down``) while the
            tip is within the approach zone around the hole's top face, where
            first contact with the chamfers happens, m.
        approach_above: the zone starts this far above the top face, m.
        approach_below: and ends this deep below it, m.
    """

    step_down: float = 40e-6
    radial_force_low: float = 4e-3
    radial_force_high: float = 16e-3
    lateral_gain: float = 5e-4
    lateral_step_max: float = 15e-6
    axial_force_backoff: float = 0.3
    backoff_step: float = 10e-6
    approach_step: float = 15e-6
    approach_above: float = 60e-6
    approach_below: float = 150e-6

    def validate(self, prefix: str = "demonstrator") -> StageStepDemoParams:
        """Raise ValueError/TypeError naming the field; returns self."""
        for f in fields(self):
            checks.positive(f"{prefix}.{f.name}", getattr(self, f.name))
        if self.radial_force_high <= self.radial_force_low:
            raise ValueError(
                f"{prefix}.radial_force_high must exceed radial_force_low "
                f"{self.radial_force_low!r}, got {self.radial_force_high!r}"
            )
        return self


class StageStepDemonstrator:
    """Seed 001's scripted demonstrator: force state → stage step (see module docstring).

    Args:
        params: gains (validated, copied).
    """

    name = "stage_step_force_guided"

    def __init__(self, params: StageStepDemoParams | None = None) -> None:
        p = StageStepDemoParams() if params is None else params
        if not isinstance(p, StageStepDemoParams):
            raise TypeError(f"params must be StageStepDemoParams, got {type(p).__name__}")
        self.params = StageStepDemoParams(**asdict(p)).validate()

    def act(self, force: np.ndarray, depth: float | None = None) -> np.ndarray:
        """The stage step for one policy period.

        Args:
            force: (3,) contact force on the part [f_x, f_y, f_z] in W, N.
            depth: depth of the tip below the hole's top face, m; None (not
                observed) = no approach zone.

        Returns:
            (3,) stage target step [d_x, d_y, d_z] in W, m (d_z < 0 descends).
        """
        p = self.params
        f = _force3(force)
        f_r = math.hypot(f[0], f[1])
        span = p.radial_force_high - p.radial_force_low
        descent = min(1.0, max(0.0, (p.radial_force_high - f_r) / span))
        step = p.step_down
        if depth is not None and -p.approach_above <= depth <= p.approach_below:
            step = min(step, p.approach_step)
        d_z = p.backoff_step if f[2] > p.axial_force_backoff else -step * descent
        lateral = p.lateral_gain * f[:2]
        length = math.hypot(lateral[0], lateral[1])
        if length > p.lateral_step_max:
            lateral *= p.lateral_step_max / length
        return np.array([lateral[0], lateral[1], d_z])


# Signs of [d_x, d_y, θ_x, θ_y] of the five actions of seed 000, from the one
# table of the env's action set (its d_z column, always −1, is left out).
_DISCRETE_SIGNS = ACTION_SIGNS[:, [0, 1, 3, 4]]


@dataclass
class DiscreteDemoParams:
    """Scales of :class:`DiscreteDemonstrator` (SI units).

    Attributes:
        radial_force_threshold: lateral force that counts as one unit of
            "correct me" along x or y, N.
        moment_threshold: moment M_x or M_y that counts as one unit of
            "correct me" about x or y, N·m.
    """

    radial_force_threshold: float = 0.03
    moment_threshold: float = 5e-4

    def validate(self, prefix: str = "demonstrator") -> DiscreteDemoParams:
        """Raise ValueError/TypeError naming the field; returns self."""
        checks.positive(f"{prefix}.radial_force_threshold", self.radial_force_threshold)
        checks.positive(f"{prefix}.moment_threshold", self.moment_threshold)
        return self


class DiscreteDemonstrator:
    """Seed 000's scripted demonstrator over the five actions (see module docstring).

    Action table (seed 000, [x, y, θ_x, θ_y], each with the insertion step
    −K d_z): 0 straight down, 1 [+d_x, −θ_x], 2 [−d_x, +θ_x], 3 [+d_y, −θ_y],
    4 [−d_y, +θ_y].

    The rule is a discrete admittance: the wrench on the part, normalised as
    g = [F_x/F_T, F_y/F_T, M_x/M_T, M_y/M_T], says which way to move to relieve
    it (translate along the lateral force, rotate along the moment — a tilted
    peg is pushed back towards the hole axis by the wall it presses on). Each
    action's score is the dot product of its sign vector with g; the best
    action is taken when its score exceeds 1, otherwise action 0. Under a 1°
    start tilt the moments dominate, so it mostly corrects the tilt, which is
    what lets a 5 µm-clearance peg enter.

    Args:
        params: scales (validated, copied).
    """

    name = "discrete_force_guided"

    def __init__(self, params: DiscreteDemoParams | None = None) -> None:
        p = DiscreteDemoParams() if params is None else params
        if not isinstance(p, DiscreteDemoParams):
            raise TypeError(f"params must be DiscreteDemoParams, got {type(p).__name__}")
        self.params = DiscreteDemoParams(**asdict(p)).validate()

    def scores(self, force: np.ndarray, moment: np.ndarray | None = None) -> np.ndarray:
        """(5,) scores of the actions, dimensionless (action 0 scores 0).

        Args:
            force: (3,) contact force on the part [F_x, F_y, F_z] in W, N.
            moment: (2,) contact moment on the part [M_x, M_y] in W, N·m;
                None = not observed (zero).
        """
        f = _force3(force)
        m = np.zeros(2) if moment is None else np.asarray(moment, dtype=float)
        if m.shape != (2,) or not np.all(np.isfinite(m)):
            raise ValueError(f"moment must be 2 finite values [M_x, M_y] in N·m, got {moment!r}")
        p = self.params
        g = np.concatenate([f[:2] / p.radial_force_threshold, m / p.moment_threshold])
        return _DISCRETE_SIGNS @ g

    def act(
        self, force: np.ndarray, depth: float | None = None, moment: np.ndarray | None = None
    ) -> int:
        """The action index for the wrench on the part.

        Args:
            force: (3,) contact force on the part [F_x, F_y, F_z] in W, N.
            depth: accepted for symmetry with :class:`StageStepDemonstrator`,
                m; not used (every action descends by the same step).
            moment: (2,) contact moment [M_x, M_y] in W, N·m; None = zero.
        """
        score = self.scores(force, moment)
        best = int(np.argmax(score))
        return best if score[best] > 1.0 else 0
