"""Episode bookkeeping shared by the environments: reasons, jam detection, checks.

Terminations (``info["termination_reason"]``): "inserted", "force_limit",
"radial_force" (seed 001's stop, off by default), "left_workspace", "jammed",
"step_limit" (seed 001's k > k_max failure, off by default).
Truncations (``info["truncation_reason"]``): "time_limit", "simulator_failure";
InsertionEnv with ``safety_stops="truncate"`` reports its failures as
truncations under their termination reason.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # keeps this module free of pydrake for the learners that import it
    from pydrake.math import RigidTransform

TERMINATION_REASONS = ("inserted", "force_limit", "radial_force", "left_workspace", "jammed",
                       "step_limit")
TRUNCATION_REASONS = ("time_limit", "simulator_failure")


def end_reason(info: dict, default: str = "") -> str:
    """Why an episode ended, from its last step's ``info``.

    The termination reason if there is one, else the truncation reason, else
    ``default`` (an episode still running, or an env that reports neither).
    """
    return str(info.get("termination_reason") or info.get("truncation_reason") or default)


class JamDetector:
    """Counts consecutive steps without depth progress while pressing.

    Args:
        steps: count that means "jammed"; 0 disables the detector.
        progress: depth gain that resets the count, m.
        force: contact force magnitude that counts as pressing, N.
    """

    def __init__(self, steps: int, progress: float, force: float) -> None:
        self._steps, self._progress, self._force = steps, progress, force
        self._best = -math.inf
        self._count = 0

    def reset(self, depth: float) -> None:
        """Start a new episode at ``depth`` (m)."""
        self._best, self._count = depth, 0

    def update(self, depth: float, force: float) -> bool:
        """Record one step; True once jammed."""
        if self._steps == 0:
            return False
        if depth > self._best + self._progress:
            self._best, self._count = depth, 0
        elif force > self._force:
            self._count += 1
        else:
            self._count = 0
        return self._count >= self._steps


def check_termination(
    *,
    X_HE: RigidTransform,
    F_true: np.ndarray,
    insertion_depth: float,
    force_limit: float,
    workspace_radius: float,
    workspace_height: float,
    jammed: bool,
    radial_force: float = 0.0,
    radial_force_limit: float = 0.0,
    bore_half_width: float = math.inf,
) -> str | None:
    """The termination reason after a step, or None.

    Order: force_limit, radial_force, inserted, left_workspace, jammed (a
    violation wins over success in the same step).

    Args:
        X_HE: pose of E in the hole frame.
        F_true: (6,) true contact wrench on the part, Drake order (N·m, N).
        insertion_depth: depth counted as inserted, m.
        force_limit: N.
        workspace_radius: m, lateral distance from the hole axis.
        workspace_height: m, height above the hole's top face.
        jammed: the jam detector's verdict.
        radial_force: ‖(f_x, f_y)‖ of the observed contact force, N.
        radial_force_limit: N; above it the step ends with "radial_force"
            (seed 001 §IV-A: f_r outside [0, 30] mN fails); 0 disables it.
        bore_half_width: m; "inserted" also needs the tip within this lateral
            distance of the hole axis (the bore's half width, peg radius +
            clearance): a part pushed down beside the hole part reaches the depth
            too, and is not in the hole.
    """
    p = X_HE.translation()
    if float(np.linalg.norm(F_true[3:])) > force_limit:
        return "force_limit"
    if radial_force_limit > 0 and radial_force > radial_force_limit:
        return "radial_force"
    if -p[2] >= insertion_depth and math.hypot(p[0], p[1]) <= bore_half_width:
        return "inserted"
    if math.hypot(p[0], p[1]) > workspace_radius or p[2] > workspace_height:
        return "left_workspace"
    if jammed:
        return "jammed"
    return None


#: Slack on the [−1, 1] action box: float32 rounding of an in-range action, no more.
ACTION_TOLERANCE = 1e-6


def check_action(action, size: int) -> np.ndarray:
    """A finite (size,) float action inside the [−1, 1] box.

    One rule for every continuous env: an action outside the box is an error,
    not something to clip silently (learners clip or squash into the box
    themselves; stable-baselines3 clips before ``step``). Entries within
    :data:`ACTION_TOLERANCE` of the box are float rounding and are set onto it.

    Raises:
        ValueError: wrong shape, a non-finite entry or an entry outside
            [−1, 1] (quoting the action).
    """
    a = np.asarray(action, dtype=float).reshape(-1)
    if a.shape != (size,):
        raise ValueError(f"action must have {size} entries, got {action!r}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {action!r}")
    if np.any(np.abs(a) > 1.0 + ACTION_TOLERANCE):
        raise ValueError(f"action must lie in the action space [-1, 1], got {action!r}")
    return np.clip(a, -1.0, 1.0)
