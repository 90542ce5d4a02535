"""The five discrete stage actions of seed 000 (§IV-C, with K = e^r modulation).

Action vectors [x, y, z, θx, θy] as printed in the paper:

    0: [0,    0,   −K d_z, 0,    0  ]
    1: [+d_x, 0,   −K d_z, −θ_x, 0  ]
    2: [−d_x, 0,   −K d_z, +θ_x, 0  ]
    3: [0,   +d_y, −K d_z, 0,   −θ_y]
    4: [0,   −d_y, −K d_z, 0,   +θ_y]

K = clip(e^r, k_min, k_max) with r the last instant reward when modulation is
on, else K = 1. A step returns a 6-vector increment of the stage joint targets
[x, y, z (m), rx, ry, rz (rad)] (rz is never moved).
"""

import math

import numpy as np

from precise_insert.configs.controllers import DiscreteActionConfig

NUM_ACTIONS = 5
_SIGNS = np.array(
    [
        [0, 0, -1, 0, 0],
        [1, 0, -1, -1, 0],
        [-1, 0, -1, 1, 0],
        [0, 1, -1, 0, -1],
        [0, -1, -1, 0, 1],
    ],
    dtype=float,
)


class DiscreteActionSet:
    """Maps an action index (and the last reward) to a stage target increment.

    Args:
        config: DiscreteActionConfig (validated here).
    """

    def __init__(self, config: DiscreteActionConfig) -> None:
        self._cfg = config.validate()
        c = config
        self._scale = np.array([c.d_x, c.d_y, c.d_z, c.theta_x, c.theta_y])

    @property
    def num_actions(self) -> int:
        """Always 5."""
        return NUM_ACTIONS

    def modulation(self, reward: float | None) -> float:
        """K = clip(e^r, k_min, k_max) when modulation is on and r is given, else 1."""
        if not self._cfg.modulate or reward is None:
            return 1.0
        if not math.isfinite(reward):
            raise ValueError(f"reward must be finite, got {reward!r}")
        return float(np.clip(math.exp(reward), self._cfg.k_min, self._cfg.k_max))

    def action_vector(self, index: int, reward: float | None = None) -> np.ndarray:
        """(5,) [d_x, d_y, d_z, θ_x, θ_y] of action ``index`` (m, rad), signed."""
        if not isinstance(index, (int, np.integer)) or not 0 <= index < NUM_ACTIONS:
            raise ValueError(f"action index must be an int in [0, {NUM_ACTIONS}), got {index!r}")
        a = _SIGNS[index] * self._scale
        a[2] *= self.modulation(reward)
        return a

    def stage_delta(self, index: int, reward: float | None = None) -> np.ndarray:
        """(6,) increment of the stage targets [x, y, z, rx, ry, rz], m and rad."""
        a = self.action_vector(index, reward)
        return np.array([a[0], a[1], a[2], a[3], a[4], 0.0])
