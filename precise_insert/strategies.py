"""The built-in insertion strategies (stage and arm) and a runner that records them.

``StageForceGuidedInsertion`` is the simplest strategy that inserts a part
with a stiff position-controlled stage: it steps the stage's joint targets
down under an integral force law on the tared F/T reading (pushing with
``push_force``), slowly through the chamfer band, and lets the lateral force
and the moment about the tip shift and tilt the targets (an admittance), so
the chamfer guides the part in. It stops pushing once the part is
``insertion_depth`` deep.

For the arm, ``add_arm_strategy`` wires the Cartesian impedance controller
(seed 002 eq 5) to an ``ArmDescentTarget`` that moves down the hole axis,
slowly near the top face, with its velocity fed forward.

``run_insertion`` builds station + strategy, simulates, and returns what
happened with the trajectory of X_HE, so that benchmarks can measure travel
and penetration geometrically.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from precise_insert.checks import non_negative as _non_negative
from precise_insert.checks import positive as _positive
from precise_insert.run_monitor import InsertionMonitor, run_monitored
from precise_insert.scenarios import InitialPoseError, Scenario
from precise_insert.station import StationHandles, add_insertion_station


@dataclass
class StageStrategyGains:
    """Gains of :class:`StageForceGuidedInsertion`.

    Attributes:
        push_force: axial force the strategy pushes with once in contact, N.
        axial_gain: integral force gain of the z target, m/(N·s).
        max_speed: largest z target speed, m/s.
        lateral_gain: admittance of the x/y targets to lateral force, m/(N·s).
        tilt_gain: admittance of the rx/ry targets to the moment about the
            tip, rad/(N·m·s).
        force_limit: contact force magnitude that aborts the attempt, N.
        contact_speed: largest z target speed from ``slow_zone`` above the
            hole's top face to ``slow_depth`` below it (through the chamfers),
            m/s: a gentle first touch, since the stage's ~1 kg reflected mass
            would otherwise hit the stiff part at ``max_speed``.
        slow_zone: height above the top face where the slow band starts, m.
        slow_depth: depth below the top face where the slow band ends, m.
    """

    push_force: float = 1.0
    axial_gain: float = 5e-3
    max_speed: float = 5e-3
    lateral_gain: float = 2e-3
    tilt_gain: float = 15.0
    force_limit: float = 30.0
    contact_speed: float = 1e-3
    slow_zone: float = 0.1e-3
    slow_depth: float = 0.3e-3

    def validate(self) -> "StageStrategyGains":
        """Raise ValueError/TypeError naming the field; returns self."""
        for name in ("push_force", "axial_gain", "max_speed", "force_limit", "contact_speed"):
            _positive(f"strategy.{name}", getattr(self, name))
        for name in ("lateral_gain", "tilt_gain", "slow_zone", "slow_depth"):
            _non_negative(f"strategy.{name}", getattr(self, name))
        return self


class StageForceGuidedInsertion(LeafSystem):
    """Force-guided joint-target steps for the 6-axis stage.

    .. pydrake_system::

        name: StageForceGuidedInsertion
        input_ports:
        - wrench_sensor_true
        - X_WE
        output_ports:
        - stage_position_commanded

    State (discrete, in the Context): joint targets q_cmd (6), the tare
    wrench (6) taken at the first update, and a "tared" flag (1).

    Args:
        q0: initial joint targets (m, rad), (6,).
        X_WH: hole pose in W.
        X_SE: pose of the part frame E in the sensor frame S.
        insertion_depth: depth at which pushing stops, m.
        period: update period, s.
        gains: StageStrategyGains.
        servo_stiffness: the stage's z servo stiffness k, N/m, or None; see
            :func:`stage_strategy_step`.
    """

    def __init__(
        self,
        *,
        q0: np.ndarray,
        X_WH: RigidTransform,
        X_SE: RigidTransform,
        insertion_depth: float,
        period: float,
        gains: StageStrategyGains,
        servo_stiffness: float | None = None,
    ):
        super().__init__()
        gains.validate()
        if servo_stiffness is not None and not (0 < servo_stiffness < np.inf):
            raise ValueError(f"servo_stiffness must be > 0 N/m, got {servo_stiffness!r}")
        self._servo_stiffness = servo_stiffness
        self._gains = gains
        self._X_WH = X_WH
        self._p_SE = X_SE.translation()
        self._depth = insertion_depth
        self._period = period
        initial = np.concatenate([np.asarray(q0, float), np.zeros(6), [0.0]])
        self._state = self.DeclareDiscreteState(BasicVector(initial))
        self.DeclareVectorInputPort("wrench_sensor_true", 6)
        self.DeclareAbstractInputPort("X_WE", _rigid_transform_value())
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "stage_position_commanded", 6, self._calc_command, {self.xd_ticket()}
        )

    def _calc_command(self, context, output):
        output.SetFromVector(context.get_discrete_state(self._state).value()[:6])

    def _update(self, context, discrete_state):
        x = context.get_discrete_state(self._state).value().copy()
        wrench = self.get_input_port(0).Eval(context)
        if x[12] == 0.0:  # tare on the first sample: the part hangs free
            x[6:12] = wrench
            x[12] = 1.0
        X_WE = self.get_input_port(1).Eval(context)
        depth = -(self._X_WH.inverse() @ X_WE).translation()[2]
        x[:6] = stage_strategy_step(
            x[:6],
            x[6:12],
            wrench,
            depth,
            p_SE=self._p_SE,
            insertion_depth=self._depth,
            gains=self._gains,
            period=self._period,
            servo_stiffness=self._servo_stiffness,
        )
        discrete_state.set_value(self._state, x)


def stage_strategy_step(
    q_cmd, tare, wrench, depth, *, p_SE, insertion_depth, gains, period, servo_stiffness=None
):
    """One update of :class:`StageForceGuidedInsertion`'s law (pure function).

    The z target integrates the axial force error, axial_gain·(push − f_z)·h
    per update. Pressed against a part (f_z > push/2), the per-update loop
    gain is axial_gain·k·h (k: the stage servo's stiffness, stiffer contact in
    series); the default gains give 1 at h = 1 ms and 5 at 5 ms, where the
    push limit-cycles (2.3 N held instead of 1 N, issue 14). With
    ``servo_stiffness`` k given, a pressing step is bounded by the deadbeat
    step |push − f_z|/k, which the 1 ms law equals exactly (5e-3·1e-3·2e5 = 1),
    so only longer periods are changed.

    Args:
        q_cmd: joint targets (m, rad), (6,).
        tare: sensor reading at the first update, (6,), [τ; f] (N·m, N).
        wrench: sensor reading: wrench the part exerts on S, about So, in S
            (≈ W for the stage), (6,).
        depth: tip depth below the hole's top face, m.
        p_SE: position of Eo in S, m, (3,).
        insertion_depth: depth at which pushing stops, m.
        gains: StageStrategyGains.
        period: update period, s.
        servo_stiffness: the stage z servo's stiffness k, N/m; None: no bound.

    Returns:
        The new joint targets, (6,).
    """
    q = np.array(q_cmd, dtype=float)
    delta = np.asarray(wrench, dtype=float) - np.asarray(tare, dtype=float)
    torque_S, force_S = delta[:3], delta[3:]
    torque_tip = torque_S - cross3(p_SE, force_S)
    push = 0.0 if depth >= insertion_depth else gains.push_force
    step = gains.axial_gain * (push - force_S[2])
    slow = -gains.slow_zone < depth < gains.slow_depth
    limit = gains.contact_speed if slow else gains.max_speed
    dz = min(max(step, -limit), limit) * period
    if servo_stiffness is not None and force_S[2] > 0.5 * push:
        bound = abs(push - force_S[2]) / servo_stiffness
        dz = min(max(dz, -bound), bound)
    q[2] -= dz
    q[0] += gains.lateral_gain * force_S[0] * period
    q[1] += gains.lateral_gain * force_S[1] * period
    q[3] += gains.tilt_gain * torque_tip[0] * period
    q[4] += gains.tilt_gain * torque_tip[1] * period
    return q


def cross3(a, b) -> np.ndarray:
    """a × b of two 3-vectors, (3,) (np.cross costs tens of µs on 3-vectors)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _rigid_transform_value():
    from pydrake.common.value import AbstractValue

    return AbstractValue.Make(RigidTransform())


@dataclass
class InsertionRun:
    """Outcome and trajectory of one insertion attempt.

    Attributes:
        scenario: preset name.
        inserted: the tip reached ``insertion_depth``.
        depth_m: final depth of the tip below the hole's top face, m.
        max_contact_force_N: largest |f| of the true contact force, N.
        sim_time_s, wall_time_s, real_time_factor: timing of the simulation.
        termination: "inserted", "force_limit", "time_limit" or "non_finite".
        t: sample times, s, (N,).
        X_HE: poses of E in H at the samples, (N, 4, 4).
        F_E_W: true contact wrench on the part, Drake order, (N, 6).
        X_WH: the hole pose in W.
    """

    scenario: str
    inserted: bool
    depth_m: float
    max_contact_force_N: float
    sim_time_s: float
    wall_time_s: float
    real_time_factor: float
    termination: str
    t: np.ndarray = field(repr=False)
    X_HE: np.ndarray = field(repr=False)
    F_E_W: np.ndarray = field(repr=False)
    X_WH: RigidTransform = field(default_factory=RigidTransform, repr=False)

    def summary(self) -> dict:
        """The JSON-ready scalar fields."""
        return {
            "scenario": self.scenario,
            "inserted": self.inserted,
            "depth_m": self.depth_m,
            "max_contact_force_N": self.max_contact_force_N,
            "sim_time_s": self.sim_time_s,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": self.real_time_factor,
            "termination": self.termination,
        }


def build_demo_diagram(
    scenario: Scenario,
    *,
    seed: int | None = None,
    meshcat=None,
    gains: StageStrategyGains | None = None,
    log: bool = True,
    initial_pose_error: InitialPoseError | None = None,
):
    """Station + built-in strategy in one diagram, with loggers.

    Returns:
        (diagram, handles, strategy, loggers): strategy is the LeafSystem that
        sets the targets; loggers maps "plant_state" and "F_E_W_true" to
        VectorLogSinks sampling every plant step (empty if ``log`` is False).
    """
    builder = DiagramBuilder()
    h = add_insertion_station(
        builder=builder,
        scenario=scenario,
        seed=seed,
        meshcat=meshcat,
        initial_pose_error=initial_pose_error,
    )
    if h.robot_kind != "stage":
        strategy = add_arm_strategy(builder, h, scenario)
    else:
        strategy = builder.AddSystem(
            StageForceGuidedInsertion(
                q0=h.q0,
                X_WH=h.X_WH,
                X_SE=h.X_SE,
                insertion_depth=scenario.insertion_depth,
                period=scenario.control_period,
                gains=gains or StageStrategyGains(),
                servo_stiffness=scenario.robot.stage_kp_linear,
            )
        )
        builder.Connect(h.ports["wrench_sensor_true"], strategy.get_input_port(0))
        builder.Connect(h.ports["X_WE"], strategy.get_input_port(1))
        builder.Connect(strategy.get_output_port(), h.ports["stage_position_commanded"])
    loggers = {}
    if log:
        from pydrake.systems.primitives import LogVectorOutput

        period = scenario.time_step
        loggers["plant_state"] = LogVectorOutput(h.plant.get_state_output_port(), builder, period)
        loggers["F_E_W_true"] = LogVectorOutput(h.ports["F_E_W_true"], builder, period)
    diagram = builder.Build()
    return diagram, h, strategy, loggers


class ArmDescentTarget(LeafSystem):
    """Desired part pose for the arm: straight down the hole axis.

    Output ``X_WE_desired`` (abstract RigidTransform): E aligned with H, on
    the hole axis, at height z(t) in H; ``V_WE_desired`` (6, Drake order
    [ω; v], rad/s and m/s): the target's velocity, fed forward so that the
    impedance damping does not drag it back. z(t) starts at ``z0``, ramps up
    to ``fast_speed``, slows to ``slow_speed`` within ``slow_zone`` of the
    hole's top face (a gentle first contact for an arm with large reflected
    inertia) and stops at ``z_end``. The controller's compliance lets the
    chamfer correct a lateral error; the spring's stretch bounds the push.

    Args:
        X_WH: hole pose in W.
        z0: start height of the tip above the hole's top face, m.
        z_end: lowest target height (negative = below the top face), m.
        fast_speed: approach speed, m/s.
        slow_speed: speed near and in the hole, m/s.
        slow_zone: height above the top face where slowing ends, m.
        ramp_time: time to reach ``fast_speed`` from rest, s.
    """

    def __init__(
        self,
        *,
        X_WH: RigidTransform,
        z0: float,
        z_end: float,
        fast_speed: float,
        slow_speed: float,
        slow_zone: float,
        ramp_time: float = 0.2,
    ):
        super().__init__()
        for name, value in (
            ("fast_speed", fast_speed),
            ("slow_speed", slow_speed),
            ("ramp_time", ramp_time),
        ):
            if not np.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be > 0, got {value!r}")
        if not z_end < z0:
            raise ValueError(f"z_end {z_end!r} m must lie below z0 {z0!r} m")
        self._X_WH = X_WH
        self._t, self._z, self._v = _descent_profile(
            z0, z_end, fast_speed, slow_speed, slow_zone, ramp_time
        )
        self.DeclareAbstractOutputPort(
            "X_WE_desired", _rigid_transform_value, self._calc_X_WE_desired
        )
        self.DeclareVectorOutputPort("V_WE_desired", 6, self._calc_V_WE_desired)

    def _calc_X_WE_desired(self, context, output):
        z = np.interp(context.get_time(), self._t, self._z)
        output.set_value(self._X_WH @ RigidTransform([0.0, 0.0, z]))

    def _calc_V_WE_desired(self, context, output):
        vz = np.interp(context.get_time(), self._t, self._v, right=0.0)
        v_W = self._X_WH.rotation() @ np.array([0.0, 0.0, vz])
        output.SetFromVector(np.concatenate([np.zeros(3), v_W]))


def _descent_profile(z0, z_end, fast, slow, zone, ramp, dt=1e-3):
    """Tabulate z(t) (m) and dz/dt (m/s) of ArmDescentTarget's descent:
    speed changes at the ramp's acceleration; slow within ``zone`` of the top
    face (first contact with the chamfer), fast above and below it."""
    accel = fast / ramp
    brake_height = zone + (fast * fast - slow * slow) / (2 * accel)
    t, z, v = [0.0], [z0], [0.0]
    speed = 0.0
    while z[-1] > z_end:
        cruise = fast if (z[-1] > brake_height or z[-1] < -zone) else slow
        step = accel * dt
        speed = min(cruise, speed + step) if speed < cruise else max(cruise, speed - step)
        t.append(t[-1] + dt)
        z.append(max(z_end, z[-1] - speed * dt))
        v.append(-speed if z[-1] > z_end else 0.0)
    return np.array(t), np.array(z), np.array(v)


def add_arm_strategy(builder, h: StationHandles, scenario: Scenario, *, target=None):
    """Add the arm's built-in strategy (impedance controller + a target source).

    Args:
        builder: the builder holding the station ``h``.
        h: StationHandles (an arm station).
        scenario: the Scenario (impedance gains, control period, depths).
        target: the system that sets the controller's target: a LeafSystem
            with output ports ``X_WE_desired`` (abstract RigidTransform) and
            ``V_WE_desired`` (6, Drake order [ω; v], rad/s, m/s), not yet in
            ``builder``; None = the built-in :class:`ArmDescentTarget`.

    Returns:
        The target system (added to ``builder``), whose outputs feed the controller.
    """
    from precise_insert.controllers.wiring import add_arm_controller

    gains = scenario.controller.impedance
    controller = add_arm_controller(
        builder=builder,
        station=h,
        kind="joint_pd" if scenario.controller.arm_mode == "joint_pd" else "impedance",
        gains=gains,
        control_period=scenario.control_period,
        q_posture=h.q0,
    )
    # Overdrive: the spring's stretch below the goal sets the axial push
    # (S_z · overdrive) once the part bottoms out or jams.
    k_z = float(gains.stiffness[5][5])
    overdrive = ARM_PUSH_FORCE / k_z
    if target is None:
        target = ArmDescentTarget(
            X_WH=h.X_WH,
            z0=scenario.robot.standoff,
            z_end=-(scenario.insertion_depth + overdrive),
            fast_speed=ARM_APPROACH_SPEED,
            slow_speed=ARM_INSERTION_SPEED,
            slow_zone=1e-3,
        )
    builder.AddSystem(target)
    builder.Connect(target.GetOutputPort("X_WE_desired"), controller.GetInputPort("X_WE_desired"))
    builder.Connect(target.GetOutputPort("V_WE_desired"), controller.GetInputPort("V_WE_desired"))
    return target


#: Axial push of the arm strategy once the part stops, N.
ARM_PUSH_FORCE = 5.0
#: Approach and in-hole speeds of the arm strategy's target, m/s.
ARM_APPROACH_SPEED = 0.01
ARM_INSERTION_SPEED = 0.004


def run_insertion(
    scenario: Scenario,
    *,
    seed: int | None = None,
    duration: float | None = None,
    meshcat=None,
    gains: StageStrategyGains | None = None,
    stop_when_inserted: bool = True,
    settle_time: float = 0.1,
    initial_pose_error: InitialPoseError | None = None,
) -> InsertionRun:
    """Simulate one insertion with the built-in strategy and record it.

    The trajectory is logged at every plant step; the monitor that ends the
    run (inserted, force limit, non-finite state) looks every
    ``run_monitor.MONITOR_STRIDE`` steps, so a run ends at most that many steps late.

    Args:
        scenario: validated scenario.
        seed: initial-pose seed (default: scenario.seed).
        duration: simulated time limit, s (default: scenario.duration).
        meshcat: optional Meshcat for visualisation/recording.
        gains: stage strategy gains.
        stop_when_inserted: end the run ``settle_time`` after the depth is reached.
        settle_time: s.
        initial_pose_error: exact start error replacing the seeded draw.
    """
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    duration = scenario.duration if duration is None else duration
    _positive("duration", duration)
    _non_negative("settle_time", settle_time)
    force_limit = (gains or StageStrategyGains()).force_limit
    diagram, h, _, loggers = build_demo_diagram(
        scenario, seed=seed, meshcat=meshcat, gains=gains, initial_pose_error=initial_pose_error
    )
    simulator = Simulator(diagram)
    monitor = InsertionMonitor(
        diagram=diagram,
        handles=h,
        insertion_depth=scenario.insertion_depth,
        force_limit=force_limit,
        settle_time=settle_time,
        stop_when_inserted=stop_when_inserted,
    )
    wall = run_monitored(simulator, monitor, duration)
    root = simulator.get_context()
    t_end = root.get_time()
    t, X_HE = part_trajectory(h, loggers["plant_state"].FindLog(root))
    F = loggers["F_E_W_true"].FindLog(root).data().T
    inserted = monitor.inserted_at is not None
    reason = "inserted" if monitor.reason == "time_limit" and inserted else monitor.reason
    return InsertionRun(
        scenario=scenario.name,
        inserted=inserted,
        depth_m=float(-X_HE[-1, 2, 3]) if len(X_HE) else 0.0,
        max_contact_force_N=float(np.max(np.linalg.norm(F[:, 3:], axis=1))) if len(F) else 0.0,
        sim_time_s=float(t_end),
        wall_time_s=float(wall),
        real_time_factor=float(t_end / wall) if wall > 0 else float("inf"),
        termination=reason,
        t=t,
        X_HE=X_HE,
        F_E_W=F,
        X_WH=h.X_WH,
    )


def part_trajectory(h: StationHandles, log) -> tuple[np.ndarray, np.ndarray]:
    """Times (N,) and X_HE (N, 4, 4) from a log of the full plant state."""
    plant = h.plant
    context = plant.CreateDefaultContext()
    nq = plant.num_positions()
    X_HW = h.X_WH.inverse()
    samples = log.data()
    X_HE = np.empty((samples.shape[1], 4, 4))
    for k in range(samples.shape[1]):
        plant.SetPositions(context, samples[:nq, k])
        X_HE[k] = (X_HW @ h.frame_E.CalcPoseInWorld(context)).GetAsMatrix4()
    return log.sample_times().copy(), X_HE
