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

:class:`DiscreteActionSystem` is the LeafSystem form for the stage station:
action in, ``stage_position_commanded`` out, targets in the Context.
"""

import math

import numpy as np
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from precise_insert.configs.controllers import DiscreteActionConfig

NUM_ACTIONS = 5
# Sign of each entry of [x, y, z, θx, θy] per action (the table above): the one
# copy of seed 000's action table; the demonstrators read it too.
ACTION_SIGNS = np.array(
    [
        [0, 0, -1, 0, 0],
        [1, 0, -1, -1, 0],
        [-1, 0, -1, 1, 0],
        [0, 1, -1, 0, -1],
        [0, -1, -1, 0, 1],
    ],
    dtype=float,
)
ACTION_SIGNS.setflags(write=False)


class DiscreteActionSet:
    """Maps an action index (and the last reward) to a stage target increment.

    Args:
        config: DiscreteActionConfig (validated here).
    """

    def __init__(self, config: DiscreteActionConfig) -> None:
        if not isinstance(config, DiscreteActionConfig):
            raise TypeError(f"config must be a DiscreteActionConfig, got {type(config).__name__}")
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
        a = ACTION_SIGNS[index] * self._scale
        a[2] *= self.modulation(reward)
        return a

    def stage_delta(self, index: int, reward: float | None = None) -> np.ndarray:
        """(6,) increment of the stage targets [x, y, z, rx, ry, rz], m and rad."""
        a = self.action_vector(index, reward)
        return np.array([a[0], a[1], a[2], a[3], a[4], 0.0])


class DiscreteActionSystem(LeafSystem):
    """The five seed-000 actions as a stage command: one action per period.

    .. pydrake_system::

        name: DiscreteActionSystem
        input_ports:
        - action_commanded
        - reward_measured (optional)
        output_ports:
        - stage_position_commanded

    ``action_commanded``: the action index as 1 value (an integer in [0, 5))
    or, with ``one_hot=True``, 5 values of which exactly one is 1 and the
    others 0. ``reward_measured`` (1): the last instant reward r for the
    K = clip(e^r, k_min, k_max) modulation of d_z (used only when
    ``config.modulate``; unconnected = K = 1). ``stage_position_commanded``
    (6): stage joint targets [x, y, z (m), rx, ry, rz (rad)], held between
    updates. State (Context): the targets. At every update (every
    ``period`` s from ``offset``) the targets move by
    :meth:`DiscreteActionSet.stage_delta` of the action present at that
    instant, so an environment holding one action for one period executes
    it exactly once.

    Args:
        config: DiscreteActionConfig.
        period: s between actions, > 0.
        q0: (6,) initial stage targets, m / rad.
        one_hot: the input is one-hot (5) instead of an index (1).
        offset: time of the first update, s (default: one period, so the
            initial targets are output over the first period).

    Raises:
        ValueError: bad period or q0 at construction; an action that is not a
            valid index / one-hot vector, or a non-finite reward, at update.
    """

    def __init__(
        self,
        *,
        config: DiscreteActionConfig,
        period: float,
        q0,
        one_hot: bool = False,
        offset: float | None = None,
    ) -> None:
        super().__init__()
        self._actions = DiscreteActionSet(config)
        self._modulate = bool(config.modulate)
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
            raise ValueError(f"period must be > 0 s, got {period!r}")
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (6,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"q0 must be 6 finite values, got {q0!r}")
        offset = float(period) if offset is None else offset
        if not (isinstance(offset, (int, float)) and math.isfinite(offset) and offset >= 0):
            raise ValueError(f"offset must be >= 0 s, got {offset!r}")
        self._one_hot = bool(one_hot)
        self._action_port = self.DeclareVectorInputPort(
            "action_commanded", NUM_ACTIONS if one_hot else 1
        )
        self._reward_port = self.DeclareVectorInputPort("reward_measured", 1)
        self._q_index = self.DeclareDiscreteState(BasicVector(q0))
        self.DeclarePeriodicDiscreteUpdateEvent(float(period), float(offset), self._update)
        self.DeclareStateOutputPort("stage_position_commanded", self._q_index)

    @property
    def action_set(self) -> DiscreteActionSet:
        """The pure action table used by this system."""
        return self._actions

    def decode_action(self, value: np.ndarray) -> int:
        """Action index from the ``action_commanded`` value (index or one-hot)."""
        a = np.asarray(value, dtype=float)
        if self._one_hot:
            if not (np.all(np.isin(a, (0.0, 1.0))) and a.sum() == 1.0):
                raise ValueError(f"action_commanded must be one-hot over 5 actions, got {a!r}")
            return int(np.argmax(a))
        i = float(a[0])
        if not (math.isfinite(i) and i == round(i) and 0 <= i < NUM_ACTIONS):
            raise ValueError(f"action_commanded must be an integer in [0, 5), got {i!r}")
        return int(i)

    def _update(self, context, discrete_state) -> None:
        index = self.decode_action(self._action_port.Eval(context))
        reward = None
        if self._modulate and self._reward_port.HasValue(context):
            reward = float(self._reward_port.Eval(context)[0])
        q = context.get_discrete_state(self._q_index).get_value()
        delta = self._actions.stage_delta(index, reward)
        discrete_state.get_mutable_vector(self._q_index).SetFromVector(q + delta)


def add_discrete_action_system(
    *,
    builder: DiagramBuilder,
    config: DiscreteActionConfig,
    period: float,
    q0,
    one_hot: bool = False,
) -> DiscreteActionSystem:
    """Add a :class:`DiscreteActionSystem` to ``builder`` (ports unconnected)."""
    return builder.AddSystem(
        DiscreteActionSystem(config=config, period=period, q0=q0, one_hot=one_hot)
    )
