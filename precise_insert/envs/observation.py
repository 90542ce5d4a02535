"""Observation helpers: wrench axis selection, scaling, history stacking."""

from collections import deque

import numpy as np

from precise_insert.configs.envs import ObservationConfig

_WRENCH_INDEX = {"all": [0, 1, 2, 3, 4, 5], "force": [3, 4, 5], "xy": [3, 4, 0, 1]}


def frame_size(cfg: ObservationConfig) -> int:
    """Entries of one (un-stacked) observation frame."""
    n = len(_WRENCH_INDEX[cfg.wrench_axes]) if cfg.wrench else 0
    return n + (3 if cfg.pose_error else 0) + (1 if cfg.depth else 0)


def observation_frame(
    cfg: ObservationConfig, F_E_W: np.ndarray, pose_error: np.ndarray, depth: float
) -> np.ndarray:
    """One scaled observation frame, float32, clipped to ±cfg.clip.

    Args:
        cfg: the layout.
        F_E_W: (6,) contact wrench on the part, about Eo, in W, Drake order, N·m / N.
        pose_error: (3,) P_gc − P_t in W, m.
        depth: tip depth below the hole's top face, m.

    Returns:
        (frame_size(cfg),) float32: selected wrench entries / their scale,
        then pose error / position_scale, then depth / position_scale.
    """
    parts = []
    if cfg.wrench:
        idx = _WRENCH_INDEX[cfg.wrench_axes]
        scale = np.array([cfg.torque_scale] * 3 + [cfg.force_scale] * 3)
        parts.append(np.asarray(F_E_W, dtype=float)[idx] / scale[idx])
    if cfg.pose_error:
        parts.append(np.asarray(pose_error, dtype=float) / cfg.position_scale)
    if cfg.depth:
        parts.append([depth / cfg.position_scale])
    frame = np.concatenate(parts)
    if not np.all(np.isfinite(frame)):
        raise FloatingPointError(f"non-finite observation {frame!r}")
    return np.clip(frame, -cfg.clip, cfg.clip).astype(np.float32)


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
