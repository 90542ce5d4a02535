"""Observation layout, in one place: wrench axis selection, scaling, history, names, decoding.

An InsertionEnv frame is the selected wrench entries (about Eo, in the hole
frame H's axes — :class:`PolicyFrame`; H = W on every preset — in the order of
:data:`WRENCH_INDEX`), the pose error ``e_x, e_y, e_z`` (P_gc − P_t, in H) and
``depth``, each divided by its scale; a history of h frames is stacked
oldest first. A DiscreteInsertionEnv state is :data:`DISCRETE_STATE_NAMES`,
a SkillEnv observation :data:`SKILL_OBSERVATION_NAMES`. Each env exposes its
names as ``env.unwrapped.observation_names``.
"""

from collections import deque

import numpy as np

from precise_insert.configs.envs import ObservationConfig

# Entries of the Drake-order wrench [τx, τy, τz, fx, fy, fz] per
# ObservationConfig.wrench_axes ("xy" is seed 004's [fx, fy, τx, τy]).
WRENCH_INDEX = {"all": (0, 1, 2, 3, 4, 5), "force": (3, 4, 5), "xy": (3, 4, 0, 1)}
DRAKE_WRENCH_NAMES = ("tau_x", "tau_y", "tau_z", "f_x", "f_y", "f_z")
DISCRETE_STATE_NAMES = ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z", "P_z")
# SkillEnv (seed 003 eq 5): p_ideal, then ô = [F_xy, F_z, p_e] at these sample lags.
SKILL_LAGS = (0, 4, 8, 12, 16)
SKILL_OBSERVATION_NAMES = ("p_ideal_x", "p_ideal_y", "p_ideal_z") + tuple(
    f"{n}[t-{lag}]" for lag in SKILL_LAGS for n in ("F_xy", "F_z", "p_e_x", "p_e_y", "p_e_z")
)


class PolicyFrame:
    """The hole frame H, in which an InsertionEnv's policy observes and acts.

    Seed 002 (§4.2.3) expresses the wrench, the pose error and the action in
    the hanger frame, so a policy learnt on one frame pose runs on another
    (its hanging setup). The env and the policy system map W vectors to H
    before scaling, and ResidualCommand maps a blend residual back to W. On a
    hole whose R_WH is exactly the identity (every preset) the maps are
    skipped, so those envs' numbers are the W values, bit for bit.

    Args:
        R_WH: orientation of H in W (a RotationMatrix or a (3, 3) array).
    """

    def __init__(self, R_WH) -> None:
        R = np.array(R_WH.matrix() if hasattr(R_WH, "matrix") else R_WH, dtype=float)
        if (R.shape != (3, 3) or not np.all(np.isfinite(R))
                or not np.allclose(R.T @ R, np.eye(3), atol=1e-9)):
            raise ValueError(f"R_WH must be a finite 3 x 3 rotation, got {R_WH!r}")
        self._R_WH = None if np.array_equal(R, np.eye(3)) else R

    @property
    def rotated(self) -> bool:
        """True when H is rotated in W (the maps are not the identity)."""
        return self._R_WH is not None

    def to_H(self, v_W) -> np.ndarray:
        """(3,) a W vector in H's axes (R_HW v)."""
        v = np.asarray(v_W, dtype=float)
        return v if self._R_WH is None else self._R_WH.T @ v

    def to_W(self, v_H) -> np.ndarray:
        """(3,) an H vector in W's axes (R_WH v)."""
        v = np.asarray(v_H, dtype=float)
        return v if self._R_WH is None else self._R_WH @ v

    def wrench_to_H(self, F_W) -> np.ndarray:
        """(6,) a Drake-order wrench [τ; f] (same point) with both halves in H's axes."""
        F = np.asarray(F_W, dtype=float)
        return F if self._R_WH is None else np.concatenate([self.to_H(F[:3]), self.to_H(F[3:])])


def frame_size(cfg: ObservationConfig) -> int:
    """Entries of one (un-stacked) observation frame."""
    n = len(WRENCH_INDEX[cfg.wrench_axes]) if cfg.wrench else 0
    return n + (3 if cfg.pose_error else 0) + (1 if cfg.depth else 0)


def observation_frame(
    cfg: ObservationConfig, F_E_H: np.ndarray, pose_error: np.ndarray, depth: float
) -> np.ndarray:
    """One scaled observation frame, float32, clipped to ±cfg.clip.

    Args:
        cfg: the layout.
        F_E_H: (6,) contact wrench on the part, about Eo, in H's axes
            (:meth:`PolicyFrame.wrench_to_H`), Drake order, N·m / N.
        pose_error: (3,) P_gc − P_t in H's axes, m.
        depth: tip depth below the hole's top face, m.

    Returns:
        (frame_size(cfg),) float32: selected wrench entries / their scale,
        then pose error / position_scale, then depth / position_scale.
    """
    parts = []
    if cfg.wrench:
        idx = list(WRENCH_INDEX[cfg.wrench_axes])
        scale = np.array([cfg.torque_scale] * 3 + [cfg.force_scale] * 3)
        parts.append(np.asarray(F_E_H, dtype=float)[idx] / scale[idx])
    if cfg.pose_error:
        parts.append(np.asarray(pose_error, dtype=float) / cfg.position_scale)
    if cfg.depth:
        parts.append([depth / cfg.position_scale])
    frame = np.concatenate(parts)
    if not np.all(np.isfinite(frame)):
        raise FloatingPointError(f"non-finite observation {frame!r}")
    return np.clip(frame, -cfg.clip, cfg.clip).astype(np.float32)


DISCRETE_OBS_CLIP = 10.0
"""Bound of DiscreteInsertionEnv's scaled state."""


def discrete_state(F_E_W: np.ndarray, depth: float) -> np.ndarray:
    """Seed 000's s = [F_x, F_y, F_z, M_x, M_y, M_z, P_z] (N, N·m, m), (7,) float.

    Args:
        F_E_W: (6,) contact wrench on the part, about Eo, in W, Drake order [τ; f].
        depth: tip depth below the hole's top face, m.
    """
    F = np.asarray(F_E_W, dtype=float)
    return np.concatenate([F[3:], F[:3], [depth]])


def scaled_discrete_state(state: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """DiscreteInsertionEnv's observation: ``state / scale`` clipped to ±10, float32 (7,).

    Raises:
        FloatingPointError: a non-finite entry.
    """
    s = state / scale
    if not np.all(np.isfinite(s)):
        raise FloatingPointError(f"non-finite state {state!r}")
    return np.clip(s, -DISCRETE_OBS_CLIP, DISCRETE_OBS_CLIP).astype(np.float32)


def wrench_names(wrench_axes: str) -> tuple[str, ...]:
    """Names of the wrench entries of a frame for ``wrench_axes`` ("all", "force", "xy")."""
    return tuple(DRAKE_WRENCH_NAMES[i] for i in WRENCH_INDEX[wrench_axes])


def frame_names(cfg: ObservationConfig) -> list[str]:
    """Names of the entries of one (un-stacked) frame, in order."""
    names = list(wrench_names(cfg.wrench_axes)) if cfg.wrench else []
    names += ["e_x", "e_y", "e_z"] if cfg.pose_error else []
    names += ["depth"] if cfg.depth else []
    return names


def observation_names(cfg: ObservationConfig) -> list[str]:
    """Names of the entries of the stacked observation: ``name[t-k]``, oldest first.

    With a history of 1 the names are the frame's names unchanged.
    """
    frame = frame_names(cfg)
    if cfg.history == 1:
        return frame
    return [f"{n}[t-{cfg.history - 1 - i}]" for i in range(cfg.history) for n in frame]


def forces_from_observation(observation: np.ndarray, cfg: ObservationConfig) -> np.ndarray:
    """The contact force on the part in W, N, (3,), from an InsertionEnv observation.

    Undoes the scaling of the newest frame (the last one of the history).
    Precision is that of the float32 observation; values beyond the
    observation clip saturate.

    Raises:
        ValueError: the layout holds no [f_x, f_y, f_z] (wrench off or "xy").
    """
    if not cfg.wrench or cfg.wrench_axes == "xy":
        raise ValueError(
            "env.observation must include the force [f_x, f_y, f_z] (wrench true, wrench_axes "
            f"'all' or 'force'), got wrench={cfg.wrench!r}, wrench_axes={cfg.wrench_axes!r}"
        )
    frame = np.asarray(observation, dtype=float).reshape(-1)[-frame_size(cfg) :]
    start = wrench_names(cfg.wrench_axes).index("f_x")
    return frame[start : start + 3] * cfg.force_scale


def depth_from_observation(observation: np.ndarray, cfg: ObservationConfig) -> float | None:
    """Depth of the tip below the hole's top face, m, from an InsertionEnv observation.

    None when the layout has no depth entry (the last entry of each frame).
    """
    if not cfg.depth:
        return None
    return float(np.asarray(observation, dtype=float).reshape(-1)[-1]) * cfg.position_scale


class History:
    """The last ``length`` frames, oldest first, flattened; padded with the first frame.

    Args:
        length: number of frames, >= 1.
    """

    def __init__(self, length: int) -> None:
        self._frames: deque[np.ndarray] = deque(maxlen=length)
        self._length = length

    def reset(self, frame: np.ndarray) -> np.ndarray:
        """Fill the window with ``frame``; returns the stacked observation."""
        self._frames.clear()
        for _ in range(self._length):
            self._frames.append(frame)
        return self.stacked()

    def push(self, frame: np.ndarray) -> np.ndarray:
        """Append the newest frame; returns the stacked observation."""
        self._frames.append(frame)
        return self.stacked()

    def stacked(self) -> np.ndarray:
        """(length · frame size,) float32, oldest frame first."""
        return np.concatenate(list(self._frames)).astype(np.float32)
