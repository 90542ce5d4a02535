"""The reward of an env chosen per config (``config.reward``) from the seeds' rewards.

Each env computes its own seed's reward as before; another choice is built
with :func:`precise_insert.rewards.make_reward` (default parameters) over the
signals of :func:`step_signals`, which every env can compute after a step.
"""

import math

import numpy as np

from precise_insert.rewards import RewardFn, make_reward, pose_error_norms


def chosen_reward(name: str, default: str) -> RewardFn | None:
    """The reward named ``name``; None when it is empty or the env's own ``default``."""
    if name in ("", default):
        return None
    return make_reward(name)


def step_signals(sim, *, success: bool, steps: int, d_z: float) -> dict:
    """Signals of the seeds' rewards after a step (names of :mod:`precise_insert.rewards`).

    Args:
        sim: the env's StationSim.
        success: the step inserted.
        steps: steps in the episode so far (1, 2, …).
        d_z: axial feed of the step, m (depth gained; < 0 when backing out).

    Returns:
        ``f_radial`` (N, from the observed wrench in W), ``d_z``, ``k``,
        ``success``, ``d_xy`` (tip distance from the hole axis, m),
        ``position_error`` (m) and ``rotation_error`` (rad) of E against the
        inserted pose T (on the hole axis at ``insertion_depth``, axes of H).
    """
    F = sim.F_observed()
    X_HE = sim.X_HE()
    p_HE = X_HE.translation()
    p_TE = p_HE - np.array([0.0, 0.0, -sim.scenario.insertion_depth])
    position_error, rotation_error = pose_error_norms(p_TE, X_HE.rotation().matrix())
    return {
        "f_radial": math.hypot(F[3], F[4]),
        "d_z": float(d_z),
        "k": int(steps),
        "success": bool(success),
        "d_xy": math.hypot(p_HE[0], p_HE[1]),
        "position_error": float(position_error),
        "rotation_error": float(rotation_error),
    }
