"""The envs' wiring, and a learned policy wired to a station by it, as Drake systems.

:func:`add_env_wiring` is the one wiring of Insertion-v0 / DiscreteInsertion-v0:
it adds, to a builder that already holds an insertion station, the
controller of the env's base policy and the scenario's wrench source
(:func:`~precise_insert.envs._core.add_env_controller`) and three kinds of
systems that used to be the env's Python step:

- :class:`TaskSignals` (stateless): what the policy observes besides the
  wrench — ``depth_measured``, ``p_EG_W_estimated`` (P_gc − P_t) and the base
  policy's action ``base_action_desired`` — and, for the hybrid base, the held
  ``X_WE_desired``;
- the action's source, left to the caller: the policy (any system with the
  ports of :func:`precise_insert.learning.policy_system`), connected by
  :func:`add_learned_controller`, or the env's :class:`ActionSource`, whose
  input the env fixes before each advance (:func:`build_env_sim`);
- a command system (:class:`ResidualCommand` for Insertion-v0,
  :class:`DiscreteStageCommand` for DiscreteInsertion-v0): the residual sum
  base + residual (the blend's a_t = P_t + residual, the GMR's stage target,
  the hybrid's tool torque) or seed 000's modulated stage increment, fed to
  the controller's input.

:meth:`EnvWiring.start` is the one episode start (the env's draws in the env's
order); the env's ``reset`` and :meth:`LearnedController.start_episode` run it.

Timing (why there is a :class:`PolicyClock`): the env advances its Simulator
to t_k = t_{k−1} + T (T the policy period, the sum accumulated in floating
point) and fixes its next action there, so a controller tick at time t sees
action k when t ≥ t_k (before issue 28 item 2 the env fixed the controller's
commands themselves; its trajectories are unchanged,
``tests/envs/test_env_fingerprints.py``). A plain periodic event at k·T lands on the other side
of a controller tick in hundreds of steps of 5000 (measured: 776 on
frame_insert, 2474 on micro_peg), so the policy, action-source and command systems keep
t_k in their Context (``next_policy_time``) and act in an unrestricted update
at the start of the first simulator step at or after t_k. Drake handles
unrestricted updates before the discrete ones of the same instant, so the
controllers, the plant and the blend see the new command at that very tick,
exactly as in the env; the same seeded episode gives the env's trajectory
bitwise (``tests/envs/test_learned_controller.py``,
``tests/learning/test_policy_system.py``).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem

from precise_insert.controllers import wiring
from precise_insert.controllers.blend import hole_axes, nominal_action
from precise_insert.controllers.discrete_actions import DiscreteActionSet
from precise_insert.envs._core import add_env_controller, sample_robot_start, set_robot_start
from precise_insert.envs.observation import PolicyFrame
from precise_insert.estimation.wrench_source import WrenchSource, reset_wrench_source
from precise_insert.rewards import log_ratio_force_reward
from precise_insert.scenarios import Scenario
from precise_insert.station import StationHandles, initial_X_HE

__all__ = ["ActionSource", "DiscreteStageCommand", "EnvWiring", "LearnedController",
           "PolicyClock", "ResidualCommand", "TaskSignals", "add_env_wiring",
           "add_learned_controller", "build_env_sim", "episode_rng", "start_above_goal_q0"]

BASE_KINDS = ("blend", "gmr", "hybrid")
"""``InsertionEnvConfig.base_policy`` values this wiring supports."""


def episode_rng(seed: int) -> np.random.Generator:
    """The generator an env's ``reset(seed=seed)`` draws its episode from (gymnasium's)."""
    import gymnasium as gym

    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise TypeError(f"seed must be an int, got {seed!r}")
    return gym.utils.seeding.np_random(int(seed))[0]


class PolicyClock:
    """The env's policy instants t_k = t_{k−1} + T, kept in a system's Context.

    ``declare(system, period, act)`` gives ``system`` a discrete state group
    [t_next (s), k] (default [0, 0]) and a per-step unrestricted update that
    calls ``act(context, state, k)`` at the start of the first simulator step
    whose time is ≥ t_next, then sets t_next ← t_next + T (the same floating
    point sum as the env's ``AdvanceTo`` targets) and k ← k + 1. ``act`` reads
    the pre-step context (the state the env observes at t_k) and writes its
    own state groups; the clock group is written here.
    """

    def __init__(self, system: LeafSystem, period: float, act) -> None:
        if not (isinstance(period, float) and math.isfinite(period) and period > 0):
            raise ValueError(f"period must be a positive finite float, s, got {period!r}")
        self.period = period
        self._act = act
        self.index = system.DeclareDiscreteState(BasicVector([0.0, 0.0]))
        system.DeclarePerStepUnrestrictedUpdateEvent(self._update)

    def _update(self, context: Context, state) -> None:
        t_next, k = context.get_discrete_state(self.index).get_value()
        if context.get_time() < t_next:
            return
        self._act(context, state, int(k))
        state.get_mutable_discrete_state(self.index).SetFromVector(
            [t_next + self.period, k + 1.0])

    def steps(self, context: Context) -> int:
        """Policy steps taken in ``context`` (this system's context)."""
        return int(context.get_discrete_state(self.index).get_value()[1])


class TaskSignals(LeafSystem):
    """What an InsertionEnv / DiscreteInsertionEnv reads from its station, as outputs.

    .. pydrake_system::

        name: TaskSignals
        input_ports:
        - X_WE_measured
        - F_E_W_measured
        output_ports:
        - depth_measured
        - p_EG_W_estimated
        - base_action_desired
        - X_WE_desired

    ``X_WE_measured``: abstract RigidTransform of the part frame E.
    ``F_E_W_measured``: 6, the observed contact wrench on the part, about Eo,
    in W, Drake order [τ; f] (N·m, N) (read by the GMR base only).
    ``depth_measured``: 1, −p_HE.z, the depth of the tip below the hole's top
    face, m. ``p_EG_W_estimated``: 3, P_gc − P_t, the assumed goal relative to
    Eo, in W, m (zero for the discrete env). ``base_action_desired``: the base
    policy's action in SI units (blend: a_ct − P_t, 3, m; GMR: the clipped
    stage step Π(f), 3, m; hybrid: 2 zeros, N·m; discrete: none, size 0).
    ``X_WE_desired``: abstract RigidTransform (R_WH, P_gc), the hybrid base's
    held target. All outputs are direct functions of the inputs and of the
    assumed goal, a numeric Parameter (3, m, in W; :meth:`set_goal`).

    Args:
        X_WH: pose of the hole frame in W.
        base: "blend", "gmr", "hybrid", or "" for the discrete env.
        action_size: size of the base action (0 for "").
        clip: (3,) the blend's clip of P_gc − P_t, m (blend only).
        gmr_policy: the fitted GmrPolicy (gmr only).
        gmr_step_limit: (3,) the clip of the GMR's step, m (gmr only).
    """

    def __init__(self, *, X_WH: RigidTransform, base: str, action_size: int, clip=None,
                 gmr_policy=None, gmr_step_limit=None) -> None:
        super().__init__()
        if base not in BASE_KINDS + ("",):
            raise ValueError(f"base must be one of {BASE_KINDS} or '', got {base!r}")
        self._base, self._X_WH, self._X_HW = base, X_WH, X_WH.inverse()
        self._clip = None if clip is None else np.asarray(clip, dtype=float)
        self._clip_axes = hole_axes(X_WH.rotation())
        self._gmr = gmr_policy
        self._step_limit = None if gmr_step_limit is None else np.asarray(gmr_step_limit, float)
        self._X_port = self.DeclareAbstractInputPort("X_WE_measured",
                                                     AbstractValue.Make(RigidTransform()))
        self._F_port = self.DeclareVectorInputPort("F_E_W_measured", 6)
        self._goal_index = self.DeclareNumericParameter(BasicVector(np.zeros(3)))
        self.DeclareVectorOutputPort("depth_measured", 1, self._calc_depth_measured)
        self.DeclareVectorOutputPort("p_EG_W_estimated", 3, self._calc_p_EG_W_estimated)
        self.DeclareVectorOutputPort("base_action_desired", action_size,
                                     self._calc_base_action_desired)
        self.DeclareAbstractOutputPort("X_WE_desired", lambda: AbstractValue.Make(RigidTransform()),
                                       self._calc_X_WE_desired)

    def set_goal(self, context: Context, p_goal) -> None:
        """Set the assumed goal P_gc (3, m, in W) in this system's ``context``."""
        goal = np.asarray(p_goal, dtype=float)
        if goal.shape != (3,) or not np.all(np.isfinite(goal)):
            raise ValueError(f"p_goal must be 3 finite values, m, got {p_goal!r}")
        context.get_mutable_numeric_parameter(self._goal_index).SetFromVector(goal)

    def get_goal(self, context: Context) -> np.ndarray:
        """(3,) the assumed goal P_gc in W, m."""
        return context.get_numeric_parameter(self._goal_index).get_value().copy()

    def _p_t(self, context) -> np.ndarray:
        return np.array(self._X_port.Eval(context).translation())

    def _calc_depth_measured(self, context, output) -> None:
        X_HE = self._X_HW @ RigidTransform(self._X_port.Eval(context))
        output.SetFromVector([float(-X_HE.translation()[2])])

    def _calc_p_EG_W_estimated(self, context, output) -> None:
        if not self._base:
            output.SetFromVector(np.zeros(3))
            return
        output.SetFromVector(self.get_goal(context) - self._p_t(context))

    def _calc_base_action_desired(self, context, output) -> None:
        if self._base == "blend":
            p_t = self._p_t(context)
            a_ct = nominal_action(p_t, self.get_goal(context), self._clip, self._clip_axes)
            output.SetFromVector(a_ct - p_t)
        elif self._base == "gmr":
            a = self._gmr(np.array(self._F_port.Eval(context), dtype=float)[3:])
            output.SetFromVector(np.clip(a, -self._step_limit, self._step_limit))
        elif self._base == "hybrid":
            output.SetFromVector(np.zeros(2))

    def _calc_X_WE_desired(self, context, output) -> None:
        output.set_value(RigidTransform(self._X_WH.rotation(), self.get_goal(context)))


class ResidualCommand(LeafSystem):
    """Base + residual, held over each policy period, as InsertionEnv's ``apply`` forms it.

    .. pydrake_system::

        name: ResidualCommand
        input_ports:
        - residual_commanded
        - base_action_desired
        - X_WE_measured
        - robot_state_measured
        output_ports:
        - command

    ``residual_commanded``: the policy's residual in SI units (blend/GMR: 3, m;
    hybrid: 2, N·m). ``base_action_desired``: the base action, SI.
    ``X_WE_measured``: abstract RigidTransform. ``robot_state_measured``: robot
    q then v (the stage's targets start at q). The output (named
    ``residual_desired``, ``stage_position_desired`` or ``F_E_E_desired`` after
    the controller input it drives) is, over policy period k:

    - blend: P_t(t_k) + R_WH·residual (with the blend's decay off: P_t(t_k) +
      base(t_k) + R_WH·residual), 3, m, in W — the policy's residual is in
      the hole frame H (:class:`~precise_insert.envs.observation.PolicyFrame`);
    - gmr: the stage targets (6, m / rad) moved by base(t_k) + residual;
    - hybrid: [τx, τy, 0, 0, 0, 0] = base + residual, about Eo, in E, Drake order.

    State (Context): the :class:`PolicyClock`, and what was sampled at t_k
    (P_t, the base action, the stage targets before step k). ``R_WH``: the
    hole frame's orientation in W (None: unrotated).
    """

    def __init__(self, *, base: str, size: int, period: float, decay: bool = True,
                 R_WH=None) -> None:
        super().__init__()
        if base not in BASE_KINDS:
            raise ValueError(f"base must be one of {BASE_KINDS}, got {base!r}")
        self._base, self._size, self._decay = base, int(size), bool(decay)
        self._frame = PolicyFrame(np.eye(3) if R_WH is None else R_WH)
        self._res_port = self.DeclareVectorInputPort("residual_commanded", size)
        self._base_port = self.DeclareVectorInputPort("base_action_desired", size)
        self._X_port = self.DeclareAbstractInputPort("X_WE_measured",
                                                     AbstractValue.Make(RigidTransform()))
        self._q_port = self.DeclareVectorInputPort("robot_state_measured", 12)
        self._p_index = self.DeclareDiscreteState(BasicVector(np.zeros(3)))
        self._b_index = self.DeclareDiscreteState(BasicVector(np.zeros(size)))
        self._S_index = self.DeclareDiscreteState(BasicVector(np.zeros(6)))
        self.clock = PolicyClock(self, period, self._act)
        name = {"blend": "residual_desired", "gmr": "stage_position_desired",
                "hybrid": "F_E_E_desired"}[base]
        self.DeclareVectorOutputPort(name, 3 if base == "blend" else 6, self._calc_command)

    def hold(self, context: Context, *, p_t, targets) -> None:
        """Set what is held before the first policy step in this system's ``context``.

        Until step 0 samples them, the output is the command of a zero residual
        and base at the episode's start: the blend's P_t (3, m, in W), the
        stage ``targets`` (6, m / rad; the robot's q0), zero tool torques.
        """
        context.SetDiscreteState(self._p_index, np.asarray(p_t, dtype=float))
        context.SetDiscreteState(self._b_index, np.zeros(self._size))
        context.SetDiscreteState(self._S_index, np.asarray(targets, dtype=float))

    def _command(self, context) -> np.ndarray:
        res = np.asarray(self._res_port.Eval(context), dtype=float)
        base = context.get_discrete_state(self._b_index).get_value()
        if self._base == "blend":
            p = context.get_discrete_state(self._p_index).get_value()
            return (p if self._decay else p + base) + self._frame.to_W(res)
        if self._base == "gmr":
            S = context.get_discrete_state(self._S_index).get_value().copy()
            S[:3] += base + res
            return S
        tau = base + res
        return np.array([tau[0], tau[1], 0.0, 0.0, 0.0, 0.0])

    def _act(self, context, state, k: int) -> None:
        if self._base == "gmr":
            S = (np.asarray(self._q_port.Eval(context), dtype=float)[:6] if k == 0
                 else self._command(context))  # the targets held over period k − 1
            state.get_mutable_discrete_state(self._S_index).SetFromVector(S)
        state.get_mutable_discrete_state(self._p_index).SetFromVector(
            np.array(self._X_port.Eval(context).translation()))
        state.get_mutable_discrete_state(self._b_index).SetFromVector(
            np.asarray(self._base_port.Eval(context), dtype=float))

    def _calc_command(self, context, output) -> None:
        output.SetFromVector(self._command(context))


class DiscreteStageCommand(LeafSystem):
    """DiscreteInsertionEnv's stage targets: one seed-000 action per policy period.

    .. pydrake_system::

        name: DiscreteStageCommand
        input_ports:
        - action_commanded
        - F_E_W_measured
        - robot_state_measured
        output_ports:
        - stage_position_desired

    ``action_commanded``: 1, the action index in [0, 5). ``F_E_W_measured``: 6,
    the observed contact wrench (about Eo, in W, Drake order), whose radial
    force gives the last reward r = seed 000 eq 8 for K = clip(e^r) (with
    modulation on). ``stage_position_desired``: 6, the stage targets [x, y, z
    (m), rx, ry, rz (rad)]: over period k the targets of period k − 1 plus
    ``stage_delta(a_k, r_k)`` (r_0: none, K = 1), the env's ``target +=``;
    before step 0, the targets held (:meth:`hold`).
    State (Context): the clock, the targets before step k, r_k.

    With ``reward_input``, an input ``reward_measured`` (1) gives r_k instead
    of eq 8 of the wrench: DiscreteInsertionEnv with another seed's reward
    (``config.reward``) feeds the reward it computed for step k there.
    """

    def __init__(self, *, actions: DiscreteActionSet, period: float,
                 reward_input: bool = False) -> None:
        super().__init__()
        self._actions = actions
        self._a_port = self.DeclareVectorInputPort("action_commanded", 1)
        self._F_port = self.DeclareVectorInputPort("F_E_W_measured", 6)
        self._q_port = self.DeclareVectorInputPort("robot_state_measured", 12)
        self._reward_port = (self.DeclareVectorInputPort("reward_measured", 1) if reward_input
                             else None)
        self._S_index = self.DeclareDiscreteState(BasicVector(np.zeros(6)))
        self._r_index = self.DeclareDiscreteState(BasicVector([math.nan]))  # NaN = no reward yet
        self.clock = PolicyClock(self, period, self._act)
        self.DeclareVectorOutputPort("stage_position_desired", 6, self._calc_stage_position_desired)

    def _targets(self, context) -> np.ndarray:
        S = context.get_discrete_state(self._S_index).get_value().copy()
        r = float(context.get_discrete_state(self._r_index).get_value()[0])
        index = self._a_port.Eval(context)[0]
        if not (math.isfinite(index) and index == round(index) and 0 <= index < 5):
            raise ValueError(f"action_commanded must be an integer in [0, 5), got {index!r}")
        S += self._actions.stage_delta(int(index), None if math.isnan(r) else r)
        return S

    def _act(self, context, state, k: int) -> None:
        if k == 0:
            S, r = np.asarray(self._q_port.Eval(context), dtype=float)[:6], math.nan
        else:
            S = self._targets(context)
            if self._reward_port is not None:
                r = float(self._reward_port.Eval(context)[0])
            else:
                F = self._F_port.Eval(context)
                r = float(log_ratio_force_reward(np.hypot(F[3], F[4])))
        state.get_mutable_discrete_state(self._S_index).SetFromVector(S)
        state.get_mutable_discrete_state(self._r_index).SetFromVector([r])

    def hold(self, context: Context, *, targets) -> None:
        """Hold the stage ``targets`` (6, m / rad; the robot's q0) until step 0."""
        context.SetDiscreteState(self._S_index, np.asarray(targets, dtype=float))
        context.SetDiscreteState(self._r_index, np.array([math.nan]))

    def _calc_stage_position_desired(self, context, output) -> None:
        if self.clock.steps(context) == 0:
            output.SetFromVector(context.get_discrete_state(self._S_index).get_value())
            return
        output.SetFromVector(self._targets(context))


class ActionSource(LeafSystem):
    """An env's action as a policy system presents it: latched at the env's policy instants.

    .. pydrake_system::

        name: ActionSource
        input_ports:
        - action_requested
        output_ports:
        - action_commanded

    ``action_requested``: the action of the coming policy step (SI units, as
    the policy system's ``action_commanded``: Insertion-v0's residual, 3 m or
    2 N·m; DiscreteInsertion-v0's index), fixed by the env before it advances.
    ``action_commanded``: the action latched at the last policy instant t_k,
    held over the period (state, default zeros). The latch is the
    :class:`PolicyClock` a policy system has: a fixed input would change the
    commands' inputs at once, before the command systems sample the period's
    start (the GMR's and the discrete env's held targets read the old action).
    """

    def __init__(self, *, size: int, period: float) -> None:
        super().__init__()
        self._in = self.DeclareVectorInputPort("action_requested", int(size))
        self._a_index = self.DeclareDiscreteState(BasicVector(np.zeros(int(size))))
        self.clock = PolicyClock(self, period, self._act)
        self.DeclareStateOutputPort("action_commanded", self._a_index)

    def _act(self, context, state, k: int) -> None:
        state.get_mutable_discrete_state(self._a_index).SetFromVector(
            np.asarray(self._in.Eval(context), dtype=float))


def start_above_goal_q0(handles: StationHandles, scenario: Scenario, error, goal,
                        height: float) -> np.ndarray:
    """q0 with E at P_gc + ``height``·z_H, at the draw's orientation error (seed 002 §4.1).

    The object starts ≈ 10 cm in front of the assumed goal along the approach
    (the hole frame's +z), so the nominal controller approaches P_gc straight
    along −z_H. The draw's lateral position error is replaced by the assumed
    goal's; the height is never below the scenario's own start
    (``robot.standoff`` above the face, plus the tilt's lift), so an assumed
    goal drawn far below the frame cannot start the part in contact.

    Args:
        handles: the station.
        scenario: its scenario.
        error: the episode's InitialPoseError (its orientation is kept).
        goal: (3,) the assumed goal P_gc in W, m.
        height: ``start_above_goal``, m.
    """
    p_HGc = handles.X_WH.inverse() @ np.asarray(goal, dtype=float)  # P_gc in H, m
    X_HE_scenario = initial_X_HE(scenario, error)
    p_HE = p_HGc + np.array([0.0, 0.0, height])
    p_HE[2] = max(p_HE[2], X_HE_scenario.translation()[2])
    q0, _ = sample_robot_start(handles, scenario, None,
                               RigidTransform(X_HE_scenario.rotation(), p_HE))
    return q0


@dataclass
class EnvWiring:
    """What :func:`add_env_wiring` added around a station: the env's systems, and its start.

    The one wiring of Insertion-v0 / DiscreteInsertion-v0 and of
    :func:`add_learned_controller` (module docstring).

    Attributes:
        station: the StationHandles.
        scenario: the scenario (a private copy).
        env_config: the InsertionEnvConfig / DiscreteEnvConfig.
        controller: the controller LeafSystem of the base policy.
        wrench: the wrench source (its port feeds the controller, the task
            signals and the policy).
        task: the :class:`TaskSignals`.
        command: the :class:`ResidualCommand` / :class:`DiscreteStageCommand`.
        action_input: the command's input to drive with the action
            (``residual_commanded`` / ``action_commanded``, SI units).
        commands: the controller's command inputs' sources by input name
            (output ports: what ``stage_position_desired``,
            ``residual_desired``, ``F_E_E_desired``, ``X_WE_desired`` receive).
        blend: the DecayingBlend (blend base) or None.
        reset_hooks: the controller wiring's hooks ``(root_context, q0)``.
        goal_noise: (3,) σ of the assumed goal, m (Insertion-v0), else None.
        hole_depth: the true goal's depth below the hole's face, m.
        start_above_goal: ``env_config.start_above_goal``, m (0: off).
    """

    station: StationHandles
    scenario: Scenario
    env_config: object
    controller: LeafSystem
    wrench: WrenchSource
    task: TaskSignals
    command: LeafSystem
    action_input: object = None
    commands: dict = field(default_factory=dict)
    blend: LeafSystem | None = None
    reset_hooks: list = field(default_factory=list)
    goal_noise: np.ndarray | None = None
    hole_depth: float = 0.0
    start_above_goal: float = 0.0

    @property
    def p_goal(self) -> np.ndarray:
        """(3,) the true goal P_g: E fully in the hole (``hole.depth`` on its axis), m, in W."""
        return self.station.X_WH @ np.array([0.0, 0.0, -self.hole_depth])

    def start(self, root: Context, rng: np.random.Generator) -> dict:
        """Set an episode's start in ``root`` (at its default time, state and parameters).

        The env's reset order of draws from ``rng``: the start pose error (5
        draws); with ``start_above_goal`` the assumed goal next (3 normal
        draws) and the start moved above it; the F/T sensor's episode seed
        (sensed wrench: 1 draw); without it the assumed goal last (Insertion-v0:
        3 normal draws). Sets the robot at rest at q0, the controller's hooks,
        the goal in the task signals and the blend (with its reference P_t),
        and what the command holds before step 0. Call
        ``simulator.Initialize()`` next.

        Returns:
            {"q0": robot positions (rad / m), "goal_assumed": P_gc (3, m, W)
            or None, "pose_error": the InitialPoseError}.
        """
        h = self.station
        q0, error = sample_robot_start(h, self.scenario, rng)
        goal = None
        if self.goal_noise is not None and self.start_above_goal > 0:
            goal = self.p_goal + self.goal_noise * rng.standard_normal(3)
            q0 = start_above_goal_q0(h, self.scenario, error, goal, self.start_above_goal)
        set_robot_start(h, root, q0, self.reset_hooks)
        port = h.ports["X_WE"]
        X_WE = RigidTransform(port.Eval(port.get_system().GetMyContextFromRoot(root)))
        if self.wrench.kind == "sensed":
            reset_wrench_source(self.wrench, root, X_WE, rng=rng)
        p_t = np.array(X_WE.translation())
        if self.goal_noise is not None:
            if goal is None:
                goal = self.p_goal + self.goal_noise * rng.standard_normal(3)
            self.task.set_goal(self.task.GetMyMutableContextFromRoot(root), goal)
            if self.blend is not None:
                ctx = self.blend.GetMyMutableContextFromRoot(root)
                self.blend.set_goal(ctx, goal)
                self.blend.set_reference(ctx, p_t)
        targets = np.array(q0[:6] if len(q0) == 6 else np.zeros(6), dtype=float)
        ctx = self.command.GetMyMutableContextFromRoot(root)
        if isinstance(self.command, ResidualCommand):
            self.command.hold(ctx, p_t=p_t, targets=targets)
        else:
            self.command.hold(ctx, targets=targets)
        return {"q0": q0, "goal_assumed": goal, "pose_error": error}


@dataclass
class LearnedController(EnvWiring):
    """What :func:`add_learned_controller` added: the env's wiring and the policy.

    Attributes (besides :class:`EnvWiring`'s):
        policy: the policy system.
    """

    policy: LeafSystem | None = None

    def start_episode(self, simulator, *, seed: int) -> dict:
        """Start the episode an env's ``reset(seed=seed)`` starts, then ``Initialize``.

        Restores the diagram's default state and parameters at time 0 and runs
        :meth:`EnvWiring.start` (the env's draws, in the env's order, seed 002's
        ``start_above_goal`` included) on gymnasium's generator of ``seed``.

        Returns:
            {"q0": robot positions (rad / m), "goal_assumed": P_gc (3, m, W) or None}.
        """
        rng = episode_rng(seed)
        diagram = simulator.get_system()
        root = simulator.get_mutable_context()
        # a fresh default context, as the env restores its saved one (SetDefaultContext on a
        # used context left the next episode 1.3e-5 m off the env's after one step)
        root.SetTimeStateAndParametersFrom(diagram.CreateDefaultContext())
        start = self.start(root, rng)
        simulator.Initialize()
        return {"q0": start["q0"], "goal_assumed": start["goal_assumed"]}


def _insertion(env_config) -> bool:
    from precise_insert.configs.envs import DiscreteEnvConfig, InsertionEnvConfig

    if isinstance(env_config, InsertionEnvConfig):
        return True
    if isinstance(env_config, DiscreteEnvConfig):
        return False
    raise TypeError("env_config must be an InsertionEnvConfig or a DiscreteEnvConfig, got "
                    f"{type(env_config).__name__}")


def add_env_wiring(
    *,
    builder: DiagramBuilder,
    station: StationHandles,
    scenario: Scenario,
    env_config,
    period: float,
    gmr_policy=None,
    reward_input: bool = False,
    wiring_class: type = EnvWiring,
) -> EnvWiring:
    """The systems an env puts around its station, the one wiring of the envs and of
    :func:`add_learned_controller`: everything but the source of the action.

    Adds the base policy's controller and the scenario's wrench source
    (:func:`~precise_insert.envs._core.add_env_controller`), the
    :class:`TaskSignals` and the command system (:class:`ResidualCommand` /
    :class:`DiscreteStageCommand`), whose output drives the controller's input
    (blend: ``residual_desired``; GMR / discrete: ``stage_position_desired``;
    hybrid: ``F_E_E_desired``, with the task's ``X_WE_desired``). The caller
    connects the action (SI units) to ``EnvWiring.action_input``: a policy
    system, or the env's :class:`ActionSource`.

    Args:
        builder: the builder holding the station.
        station: the station's handles.
        scenario: the station's scenario (copied).
        env_config: an InsertionEnvConfig or DiscreteEnvConfig.
        period: the policy period, s.
        gmr_policy: the fitted GmrPolicy of a GMR base.
        reward_input: DiscreteInsertion-v0 only: the command reads the
            modulation's reward from an input ``reward_measured`` (the env's
            chosen reward) instead of forming seed 000's eq 8.
        wiring_class: EnvWiring or a subclass to return.

    Raises:
        TypeError / ValueError: a bad argument, named with its value.
    """
    from precise_insert.envs.base_policies import make_base

    scenario = copy.deepcopy(scenario).validate()
    insertion = _insertion(env_config)
    cfg = env_config
    blend, noise, depth, above = None, None, 0.0, 0.0
    if insertion:
        if cfg.base_policy not in BASE_KINDS:
            raise ValueError(f"env_config.base_policy must be one of {BASE_KINDS}, "
                             f"got {cfg.base_policy!r}")
        base = make_base(cfg, scenario, gmr_policy if cfg.base_policy == "gmr" else None)
        add = base.add_controller
        n = int(cfg.action_size)
        noise, depth = np.asarray(cfg.resolved_goal_noise(), dtype=float), scenario.hole.depth
        above = float(cfg.start_above_goal)
    else:
        add = wiring.add_admittance
    controller_wiring, wrench = add_env_controller(builder=builder, station=station,
                                                   scenario=scenario, add_controller=add)
    commands = {}
    if insertion:
        task = builder.AddSystem(TaskSignals(
            X_WH=station.X_WH, base=cfg.base_policy, action_size=n,
            clip=scenario.controller.blend.clip, gmr_policy=getattr(base, "policy", None),
            gmr_step_limit=cfg.gmr_step_limit))
        command = builder.AddSystem(ResidualCommand(
            base=cfg.base_policy, size=n, period=period, decay=scenario.controller.blend.decay,
            R_WH=station.X_WH.rotation()))
        builder.Connect(task.GetOutputPort("base_action_desired"),
                        command.GetInputPort("base_action_desired"))
        builder.Connect(station.ports["X_WE"], command.GetInputPort("X_WE_measured"))
        action_input = command.GetInputPort("residual_commanded")
        if cfg.base_policy == "blend":
            blend = builder.GetMutableSubsystemByName(wiring.BLEND_NAME)
        if cfg.base_policy == "hybrid":
            builder.Connect(task.GetOutputPort("X_WE_desired"),
                            controller_wiring.inputs["X_WE_desired"])
            commands["X_WE_desired"] = task.GetOutputPort("X_WE_desired")
    else:
        task = builder.AddSystem(TaskSignals(X_WH=station.X_WH, base="", action_size=0))
        discrete = copy.deepcopy(scenario.controller.discrete)
        discrete.modulate = cfg.modulate
        command = builder.AddSystem(DiscreteStageCommand(
            actions=DiscreteActionSet(discrete), period=period, reward_input=reward_input))
        builder.Connect(wrench.port, command.GetInputPort("F_E_W_measured"))
        action_input = command.GetInputPort("action_commanded")
    (name,) = [k for k in controller_wiring.inputs if k != "X_WE_desired"]
    nq = station.plant.num_positions(station.robot_instance)
    if nq == 6:
        builder.Connect(station.ports["robot_state_measured"],
                        command.GetInputPort("robot_state_measured"))
    builder.Connect(command.get_output_port(0), controller_wiring.inputs[name])
    commands[name] = command.get_output_port(0)
    builder.Connect(station.ports["X_WE"], task.GetInputPort("X_WE_measured"))
    builder.Connect(wrench.port, task.GetInputPort("F_E_W_measured"))
    return wiring_class(
        station=station, scenario=scenario, env_config=cfg, controller=controller_wiring.controller,
        wrench=wrench, task=task, command=command, action_input=action_input, commands=commands,
        blend=blend, reset_hooks=list(controller_wiring.reset_hooks), goal_noise=noise,
        hole_depth=depth, start_above_goal=above)


def add_learned_controller(
    *,
    builder: DiagramBuilder,
    station: StationHandles,
    policy_system: LeafSystem,
    scenario: Scenario,
    env_config=None,
    gmr_policy=None,
) -> LearnedController:
    """Wire a policy system, its env's base policy and the residual sum to a station.

    The env's own wiring (:func:`add_env_wiring`: the base policy's
    controller, the scenario's wrench source into it, :class:`TaskSignals`
    and the command system) with the policy as the action's source.
    Connects: wrench source → ``policy.F_E_W_measured``; task →
    ``policy.depth_measured``, ``policy.p_EG_W_estimated``,
    ``policy.base_action_desired``; ``policy.action_commanded`` → command →
    the controller's input. A policy port the policy does not declare is
    skipped.

    Args:
        builder: the builder holding the station.
        station: the station's handles (``add_insertion_station``).
        policy_system: the policy (:func:`precise_insert.learning.policy_system`);
            it must have ``action_commanded`` and a ``policy_period`` (s).
        scenario: the station's scenario (copied).
        env_config: the InsertionEnvConfig / DiscreteEnvConfig the policy was
            trained with (None = ``policy_system.env_config``).
        gmr_policy: the GmrPolicy of a GMR base (None = ``policy_system.gmr_policy``).

    Returns:
        The :class:`LearnedController`; start each episode with
        :meth:`LearnedController.start_episode`.

    Raises:
        TypeError / ValueError: a bad argument, named with its value.
    """
    if not isinstance(builder, DiagramBuilder):
        raise TypeError(f"builder must be a DiagramBuilder, got {type(builder).__name__}")
    if not isinstance(station, StationHandles):
        raise TypeError(f"station must be StationHandles, got {type(station).__name__}")
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if not isinstance(policy_system, LeafSystem) or not policy_system.HasOutputPort(
            "action_commanded"):
        raise TypeError("policy_system must be a LeafSystem with an 'action_commanded' output, "
                        f"got {policy_system!r}")
    cfg = env_config if env_config is not None else getattr(policy_system, "env_config", None)
    if not _insertion(cfg) and cfg.modulate and cfg.reward:
        raise ValueError("a modulated DiscreteInsertion-v0 policy needs seed 000's reward "
                         f"(env_config.reward ''), got {cfg.reward!r}")
    if all(s is not policy_system for s in builder.GetSystems()):
        builder.AddSystem(policy_system)
    gmr = gmr_policy if gmr_policy is not None else getattr(policy_system, "gmr_policy", None)
    learned = add_env_wiring(builder=builder, station=station, scenario=scenario, env_config=cfg,
                             period=float(policy_system.policy_period), gmr_policy=gmr,
                             wiring_class=LearnedController)
    learned.policy = policy_system
    builder.Connect(policy_system.GetOutputPort("action_commanded"), learned.action_input)
    task = learned.task
    sources = {"F_E_W_measured": learned.wrench.port,
               "depth_measured": task.GetOutputPort("depth_measured"),
               "p_EG_W_estimated": task.GetOutputPort("p_EG_W_estimated"),
               "base_action_desired": task.GetOutputPort("base_action_desired")}
    for name, port in sources.items():
        if policy_system.HasInputPort(name):
            builder.Connect(port, policy_system.GetInputPort(name))
    return learned


def build_env_sim(*, scenario: Scenario, env_config, period: float, gmr_policy=None,
                  reward_input: bool = False):
    """An env's StationSim: the station, :func:`add_env_wiring` and an :class:`ActionSource`.

    The diagram :func:`add_learned_controller` builds, with the env's action
    in place of the policy: the exported input ``action_requested`` (SI
    units; DiscreteInsertion-v0: the index) feeds the ActionSource, and, with
    ``reward_input``, ``reward_measured`` feeds the discrete command's
    modulation reward. ``sim.systems`` is the :class:`EnvWiring`; the
    controller's command sources are exported as ``sim.commands``.
    """
    from precise_insert.envs._core import SimParts, build_sim

    def wire(builder, station, scenario):
        systems = add_env_wiring(builder=builder, station=station, scenario=scenario,
                                 env_config=env_config, period=period, gmr_policy=gmr_policy,
                                 reward_input=reward_input)
        size = systems.action_input.size()
        source = builder.AddSystem(ActionSource(size=size, period=period))
        builder.Connect(source.get_output_port(0), systems.action_input)
        inputs = {"action_requested": source.get_input_port(0)}
        if reward_input:
            inputs["reward_measured"] = systems.command.GetInputPort("reward_measured")
        return SimParts(systems.controller, systems.wrench, inputs, list(systems.reset_hooks),
                        commands=dict(systems.commands), systems=systems)

    return build_sim(scenario=scenario, wire=wire)
