"""``precise-insert bench sim``: simulation speed and physical fidelity per preset.

For each scenario the demo's built-in strategy
(:func:`precise_insert.strategies.build_demo_diagram`: the force-guided stage
strategy, or Cartesian impedance tracking an ``ArmDescentTarget`` for the
arm) runs the insertion from the scenario's seeded start; once the part is
``insertion_depth`` deep and has settled, a lateral probe takes over the
stage command (or the arm's impedance target) and steps it toward +x of H by
``travel_factor`` × the clearance. From the recorded X_HE:

- ``max_penetration_m``: deepest overlap of the true peg with the true hole
  solid over the whole run (:func:`precise_insert.fidelity.max_penetration`);
- ``lateral_travel_m``: farthest distance of Eo from the hole axis during the
  probe (:func:`precise_insert.fidelity.lateral_travel`); rigid parts give
  the radial clearance;
- ``real_time_factor``: simulated time / wall time of ``Simulator.AdvanceTo``;
- ``facet_error_m``: r(1 − cos(π/n)) of the peg's resolution hint;
- ``inserted_at_zero_error``: whether
  :func:`precise_insert.strategies.run_insertion` (the demo's runner) inserts
  from the exact zero pose error.

``--peer mujoco`` adds the same measurements for ``round_peg_20um`` built in
MuJoCo (:mod:`precise_insert.benchmarks.mujoco_peer`); ``--sweep`` adds the
resolution/modulus/margin curve of ``round_peg_20um``.
"""

import argparse
import math
import os
import platform
import time
from dataclasses import dataclass, field

import numpy as np

from precise_insert import fidelity
from precise_insert.scenarios import Scenario, apply_overrides, make_scenario, preset_names

REFERENCE = "round_peg_20um"

#: ``--set`` assignments that restore the defaults every preset had before
#: issue 14 (1 ms plant step and control period, the "primitive" contact
#: geometry, the arm's torque-level impedance law): the "before" rows of
#: ``--baseline-defaults`` (here and in ``bench env``).
BASELINE_OVERRIDES = [
    "time_step=0.001",
    "control_period=0.001",
    "contact.model=primitive",
    "controller.arm_mode=torque",
]
#: What single presets changed beyond :data:`BASELINE_OVERRIDES` under issue 14.
BASELINE_PRESET_OVERRIDES: dict[str, list[str]] = {
    "shaft_bearing": [
        "contact.peg_hydroelastic_modulus=5e8",
        "contact.hydroelastic_margin=0",
        "contact.approximation=sap",
    ],
}


def baseline_overrides(preset: str) -> list[str]:
    """The ``--set`` list that restores ``preset``'s earlier shipped defaults
    (before the per-preset steps and implicit stage gains of issue 14, and
    shaft_bearing's Hunt–Crossley contact of issue 24)."""
    return [*BASELINE_OVERRIDES, *BASELINE_PRESET_OVERRIDES.get(preset, [])]

#: Sweeps around the ``round_peg_20um`` preset (peg hint 0.5 mm, modulus 5e9 Pa,
#: hydroelastic margin 10 µm, 64-sided hole): (label, --set list), one change
#: per row, then the older defaults (5e8 Pa, no margin) for comparison.
SWEEP: list[tuple[str, list[str]]] = (
    [(f"hint={h:g}", [f"contact.peg_resolution_hint={h}"]) for h in (2e-3, 1e-3, 0.25e-3)]
    + [(f"modulus={m:g}", [f"contact.peg_hydroelastic_modulus={m}"]) for m in (1e7, 1e8, 1e9)]
    + [(f"margin={m:g}", [f"contact.hydroelastic_margin={m}"]) for m in (0.0, 1e-4)]
    + [("dissipation=50", ["contact.hunt_crossley_dissipation=50"])]
    + [(f"num_sides={n}", [f"hole.num_sides={n}"]) for n in (32, 128)]
    + [
        (
            "modulus=5e8,margin=0",
            ["contact.peg_hydroelastic_modulus=5e8", "contact.hydroelastic_margin=0"],
        ),
        (
            "hint=1e-3,margin=0",
            ["contact.peg_resolution_hint=1e-3", "contact.hydroelastic_margin=0"],
        ),
    ]
)


# ---------------------------------------------------------------- the probes


@dataclass(frozen=True)
class _Ramp:
    """Offset ramp(t)·travel with ramp(t) = clip((t − t_switch)/ramp_time, 0, 1); m, m/s."""

    travel: float
    t_switch: float
    ramp_time: float

    def offset(self, t: float) -> float:
        if self.ramp_time <= 0:
            return self.travel if t >= self.t_switch else 0.0
        return self.travel * min(1.0, max(0.0, (t - self.t_switch) / self.ramp_time))

    def rate(self, t: float) -> float:
        inside = self.ramp_time > 0 and self.t_switch <= t < self.t_switch + self.ramp_time
        return self.travel / self.ramp_time if inside else 0.0


def _probe_classes():
    """(StageLateralProbe, ArmLateralProbe), defined lazily so that importing
    this module stays light."""
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform
    from pydrake.systems.framework import LeafSystem

    class StageLateralProbe(LeafSystem):
        """Holds the stage command the strategy left and ramps its x target.

        .. pydrake_system::

            name: StageLateralProbe
            output_ports:
            - stage_position_commanded

        Output (6: x, y, z m; rx, ry, rz rad): ``q_frozen`` (the built-in
        strategy's command when the probe took over) with ramp(t)·``travel``
        added to the x target (W's x, which is H's x for the stage);
        ramp(t) = clip((t − ``t_switch``)/``ramp_time``, 0, 1). The output is a
        function of time alone: no state.
        """

        def __init__(self, *, q_frozen, travel, t_switch, ramp_time):
            super().__init__()
            self._q = np.array(q_frozen, dtype=float)
            if self._q.shape != (6,) or not np.all(np.isfinite(self._q)):
                raise ValueError(f"q_frozen must be 6 finite values, got {q_frozen!r}")
            self._ramp = _Ramp(float(travel), float(t_switch), float(ramp_time))
            self.DeclareVectorOutputPort("stage_position_commanded", 6, self._calc_command)

        def _calc_command(self, context, output):
            q = self._q.copy()
            q[0] += self._ramp.offset(context.get_time())
            output.SetFromVector(q)

    class ArmLateralProbe(LeafSystem):
        """Holds the impedance target the arm strategy left and shifts it along H's x.

        .. pydrake_system::

            name: ArmLateralProbe
            output_ports:
            - X_WE_desired
            - V_WE_desired

        ``X_WE_desired`` (abstract RigidTransform): ``X_WE_frozen`` (the
        :class:`precise_insert.strategies.ArmDescentTarget` output when the
        probe took over) translated by ramp(t)·``travel`` along H's x axis
        (expressed in W); ``V_WE_desired`` (6, Drake order [ω; v], rad/s and
        m/s): the ramp's velocity, fed forward like the descent target's.
        No state: the outputs are functions of time alone.
        """

        def __init__(self, *, X_WE_frozen, X_WH, travel, t_switch, ramp_time):
            super().__init__()
            self._X = X_WE_frozen
            self._x_W = np.array(X_WH.rotation().matrix()[:, 0])
            self._ramp = _Ramp(float(travel), float(t_switch), float(ramp_time))
            self.DeclareAbstractOutputPort(
                "X_WE_desired", lambda: AbstractValue.Make(RigidTransform()), self._calc_X
            )
            self.DeclareVectorOutputPort("V_WE_desired", 6, self._calc_V)

        def _calc_X(self, context, output):
            shift = self._ramp.offset(context.get_time()) * self._x_W
            output.set_value(RigidTransform(self._X.rotation(), self._X.translation() + shift))

        def _calc_V(self, context, output):
            v = self._ramp.rate(context.get_time()) * self._x_W
            output.SetFromVector(np.concatenate([np.zeros(3), v]))

    return StageLateralProbe, ArmLateralProbe


# ---------------------------------------------------------------- one trial


@dataclass
class ProbeConfig:
    """Timing and size of the lateral probe.

    Attributes:
        travel_factor: lateral step of the stage's x target (or of the arm's
            impedance target along H's x), in units of the radial clearance.
        settle_time: wait after reaching the insertion depth, s.
        ramp_time: shortest duration of the ramp, s.
        hold_time: time held at the end of the ramp, s.
        max_speed: fastest ramp, m/s; a longer step ramps longer, so the part
            meets the wall quasi-statically (the default is the arm
            strategy's in-hole speed; 60 µm in 50 ms on the stage is slower).
    """

    travel_factor: float = 3.0
    settle_time: float = 0.05
    ramp_time: float = 0.05
    hold_time: float = 0.05
    max_speed: float = 4e-3

    def validate(self) -> "ProbeConfig":
        for name in ("travel_factor", "settle_time", "ramp_time", "hold_time", "max_speed"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, float))
                or not math.isfinite(value)
                or value < 0
            ):
                raise ValueError(f"probe.{name} must be a finite number >= 0, got {value!r}")
        if self.max_speed == 0:
            raise ValueError(f"probe.max_speed must be > 0 m/s, got {self.max_speed!r}")
        return self

    def travel(self, clearance: float) -> float:
        """Lateral step of the target, m, for a radial ``clearance`` (m)."""
        return self.travel_factor * abs(float(clearance))

    def ramp_duration(self, clearance: float) -> float:
        """Duration of the ramp, s: ``ramp_time`` or longer at ``max_speed``."""
        return max(self.ramp_time, self.travel(clearance) / self.max_speed)

    def duration(self, clearance: float) -> float:
        """Ramp plus hold, s."""
        return self.ramp_duration(clearance) + self.hold_time


@dataclass
class Trial:
    """A recorded insertion + probe.

    Attributes:
        inserted: the tip reached ``insertion_depth``.
        termination: "probed", "inserted" (no probe asked for), "time_limit",
            "force_limit" or "non_finite".
        t: sample times, s, (N,).
        X_HE: poses of E in H, (N, 4, 4).
        F_E_W: true contact wrench on the part about Eo in W, Drake order
            [τ; f] (N·m, N), (N, 6).
        probe_index: first sample of the probe phase (None if never probed).
        sim_time_s, wall_time_s: simulated and wall time of the simulation
            loops (AdvanceTo; strategy, controller and probe included), s.
        build_time_s: wall time to build the diagrams, s.
        cpu_time_s: CPU time of this process during the simulation loops, s
            (steadier than wall time on a shared machine).
    """

    inserted: bool
    termination: str
    t: np.ndarray = field(repr=False)
    X_HE: np.ndarray = field(repr=False)
    F_E_W: np.ndarray = field(repr=False)
    probe_index: int | None
    sim_time_s: float
    wall_time_s: float
    build_time_s: float
    cpu_time_s: float = float("nan")


@dataclass
class _Phase:
    """One simulated phase: its diagram, final context and logs."""

    diagram: object
    handles: object
    simulator: object
    strategy: object
    loggers: dict
    reason: str
    wall_time_s: float
    build_time_s: float
    cpu_time_s: float = 0.0

    def logs(self, since: float = -math.inf):
        """(t (N,), X_HE (N, 4, 4), F_E_W (N, 6)) of the samples after ``since`` s."""
        from precise_insert.strategies import part_trajectory

        root = self.simulator.get_context()
        t, X_HE = part_trajectory(self.handles, self.loggers["plant_state"].FindLog(root))
        F = self.loggers["F_E_W_true"].FindLog(root).data().T
        keep = t > since
        return t[keep], X_HE[keep], F[keep]


def _insertion_phase(
    scenario: Scenario, *, seed, initial_pose_error, gains, duration, settle_time, force_limit
) -> _Phase:
    """The demo's diagram (:func:`precise_insert.strategies.build_demo_diagram`)
    simulated until the part has been ``insertion_depth`` deep for
    ``settle_time`` ("settled"), or a time/force limit or a non-finite state."""
    from pydrake.systems.analysis import Simulator

    from precise_insert.run_monitor import MONITOR_STRIDE, InsertionMonitor, run_monitored
    from precise_insert.strategies import build_demo_diagram

    t0 = time.perf_counter()
    diagram, h, strategy, loggers = build_demo_diagram(
        scenario, seed=seed, gains=gains, log=True, initial_pose_error=initial_pose_error
    )
    simulator = Simulator(diagram)
    build = time.perf_counter() - t0
    monitor = InsertionMonitor(
        diagram=diagram,
        handles=h,
        insertion_depth=scenario.insertion_depth,
        force_limit=force_limit,
        settle_time=settle_time,
        settled_reason="settled",
        time_limit=duration,
    )
    end = duration + settle_time + 2 * MONITOR_STRIDE * scenario.time_step
    c0 = time.process_time()
    wall = run_monitored(simulator, monitor, end)
    cpu = time.process_time() - c0
    return _Phase(diagram, h, simulator, strategy, loggers, monitor.reason, wall, build, cpu)


#: Name the arm strategy's impedance controller gives itself, per controller.arm_mode.
_CONTROLLERS = {
    "torque": "cartesian_impedance_controller",
    "joint_pd": "joint_pd_impedance_controller",
}


def _copy_state(src_system, src_root, dst_system, dst_root) -> None:
    """Discrete and abstract state of ``src_system`` into its twin ``dst_system``."""
    src = src_system.GetMyContextFromRoot(src_root)
    dst = dst_system.GetMyMutableContextFromRoot(dst_root)
    for i in range(src.num_discrete_state_groups()):
        dst.SetDiscreteState(i, src.get_discrete_state(i).value())
    for i in range(src.num_abstract_states()):
        dst.get_mutable_abstract_state(i).SetFrom(src.get_abstract_state(i))


def _probe_phase(scenario: Scenario, first: _Phase, probe: ProbeConfig) -> _Phase:
    """Continue ``first`` in a twin diagram whose command source is a lateral probe.

    The twin is the same station (same start draw) with the robot command
    (stage) or the impedance target (arm) taken from the probe; the plant's
    and the controller's states and the time carry over, so the simulation
    continues where ``first`` stopped.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import LogVectorOutput

    from precise_insert.station import add_insertion_station

    t0 = time.perf_counter()
    src_root = first.simulator.get_context()
    t_switch = src_root.get_time()
    strategy_context = first.strategy.GetMyContextFromRoot(src_root)
    builder = DiagramBuilder()
    h = add_insertion_station(
        builder=builder, scenario=scenario, initial_pose_error=first.handles.initial_pose_error
    )
    StageLateralProbe, ArmLateralProbe = _probe_classes()
    clearance = scenario.hole.clearance
    ramp = {
        "travel": probe.travel(clearance),
        "t_switch": t_switch,
        "ramp_time": probe.ramp_duration(clearance),
    }
    carried = ["plant"]
    if h.robot_kind == "stage":
        q = first.strategy.get_output_port().Eval(strategy_context)
        source = builder.AddNamedSystem("lateral_probe", StageLateralProbe(q_frozen=q, **ramp))
        builder.Connect(source.get_output_port(), h.ports["stage_position_commanded"])
    else:
        from precise_insert.strategies import add_arm_strategy

        X = first.strategy.GetOutputPort("X_WE_desired").Eval(strategy_context)
        probe_target = ArmLateralProbe(X_WE_frozen=X, X_WH=h.X_WH, **ramp)
        probe_target.set_name("lateral_probe")
        add_arm_strategy(builder, h, scenario, target=probe_target)
        carried.append(_CONTROLLERS[scenario.controller.arm_mode])
    period = scenario.time_step  # the demo's loggers sample every plant step too
    loggers = {
        "plant_state": LogVectorOutput(h.plant.get_state_output_port(), builder, period),
        "F_E_W_true": LogVectorOutput(h.ports["F_E_W_true"], builder, period),
    }
    diagram = builder.Build()
    simulator = Simulator(diagram)
    root = simulator.get_mutable_context()
    root.SetTime(t_switch)
    for name in carried:
        _copy_state(
            first.diagram.GetSubsystemByName(name),
            src_root,
            diagram.GetSubsystemByName(name),
            root,
        )
    simulator.Initialize()
    build = time.perf_counter() - t0
    t0, c0 = time.perf_counter(), time.process_time()
    simulator.AdvanceTo(t_switch + probe.duration(clearance))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return _Phase(diagram, h, simulator, None, loggers, "probed", wall, build, cpu)


def run_trial(
    scenario: Scenario,
    *,
    seed: int | None = None,
    probe: ProbeConfig | None = None,
    duration: float | None = None,
    force_limit: float | None = None,
    gains=None,
    initial_pose_error=None,
) -> Trial:
    """Insert with the demo's built-in strategy, then probe the wall; record X_HE.

    Phase 1 is :func:`precise_insert.strategies.build_demo_diagram` (station,
    built-in stage or arm strategy, loggers), run until the part has been
    ``insertion_depth`` deep for ``probe.settle_time``. Phase 2 continues that
    state in a twin diagram where a lateral probe replaces the strategy's
    command (stage) or the descent target of the impedance controller (arm)
    for ``probe.duration(clearance)``; when that is zero there is no phase 2.

    Args:
        scenario: validated scenario (stage or arm).
        seed: initial pose seed (default ``scenario.seed``).
        probe: probe timing (default ProbeConfig()).
        duration: time limit of the insertion phase, s (default scenario.duration).
        force_limit: |f| of the true contact force that aborts the run, N
            (default: the strategy gains' ``force_limit``).
        gains: StageStrategyGains of the built-in stage strategy (default gains).
        initial_pose_error: an exact InitialPoseError replacing the seeded draw.

    Raises:
        ValueError: non-positive ``duration`` or ``force_limit``, bad probe values.
    """
    from precise_insert.strategies import StageStrategyGains

    probe = (probe or ProbeConfig()).validate()
    duration = scenario.duration if duration is None else float(duration)
    if not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be > 0 s, got {duration!r}")
    if force_limit is None:
        force_limit = (gains or StageStrategyGains()).force_limit
    if not math.isfinite(force_limit) or force_limit <= 0:
        raise ValueError(f"force_limit must be > 0 N, got {force_limit!r}")
    first = _insertion_phase(
        scenario,
        seed=seed,
        initial_pose_error=initial_pose_error,
        gains=gains,
        duration=duration,
        settle_time=probe.settle_time,
        force_limit=force_limit,
    )
    t, X_HE, F = first.logs()
    phases, probe_index, reason = [first], None, first.reason
    if reason == "settled":
        reason = "inserted"
        if probe.duration(scenario.hole.clearance) > 0:
            second = _probe_phase(scenario, first, probe)
            phases.append(second)
            t2, X2, F2 = second.logs(since=t[-1])
            probe_index, reason = len(t), "probed"
            t, X_HE, F = np.concatenate([t, t2]), np.concatenate([X_HE, X2]), np.vstack([F, F2])
    if reason == "probed" and not (np.all(np.isfinite(X_HE)) and np.all(np.isfinite(F))):
        reason = "non_finite"
    return Trial(
        inserted=bool(np.any(-X_HE[:, 2, 3] >= scenario.insertion_depth)),
        termination=reason,
        t=t,
        X_HE=X_HE,
        F_E_W=F,
        probe_index=probe_index,
        sim_time_s=float(phases[-1].simulator.get_context().get_time()),
        wall_time_s=float(sum(p.wall_time_s for p in phases)),
        build_time_s=float(sum(p.build_time_s for p in phases)),
        cpu_time_s=float(sum(p.cpu_time_s for p in phases)),
    )


# ---------------------------------------------------------------- measurement


def measure(scenario: Scenario, trial, *, name: str, engine: str) -> dict:
    """One benchmark row from a recorded trial (any engine with t, X_HE, F_E_W).

    ``trial`` needs ``inserted``, ``termination``, ``X_HE``, ``F_E_W``,
    ``probe_index``, ``sim_time_s`` and ``wall_time_s``.
    """
    from precise_insert.models_sdf import facet_error

    pen = fidelity.max_penetration(trial.X_HE, scenario.peg, scenario.hole)
    travel = None
    if trial.probe_index is not None:
        travel = fidelity.lateral_travel(trial.X_HE, start=trial.probe_index)
    clearance = float(scenario.hole.clearance)
    sides = 4 if scenario.peg.shape == "square" else scenario.hole.num_sides
    forces = np.linalg.norm(trial.F_E_W[:, 3:], axis=1) if len(trial.F_E_W) else np.zeros(1)
    rtf = trial.sim_time_s / trial.wall_time_s if trial.wall_time_s > 0 else float("inf")
    cpu = getattr(trial, "cpu_time_s", float("nan"))
    cpu_rtf = trial.sim_time_s / cpu if cpu > 0 else float("nan")
    return {
        "name": name,
        "engine": engine,
        "clearance_m": clearance,
        # a square peg is a box: its flat sides carry no facet error
        "facet_error_m": 0.0
        if scenario.peg.shape == "square"
        else facet_error(scenario.peg.radius, scenario.contact.peg_resolution_hint),
        "hole_facet_error_m": float(scenario.peg.radius * (1 - math.cos(math.pi / sides))),
        "lateral_travel_m": travel,
        "travel_over_clearance": None if travel is None else travel / clearance,
        "max_penetration_m": pen.max_penetration_m,
        "penetration_over_clearance": pen.max_penetration_m / abs(clearance),
        "real_time_factor": float(rtf),
        "cpu_real_time_factor": float(cpu_rtf),
        "inserted": bool(trial.inserted),
        "termination": trial.termination,
        "depth_m": float(-trial.X_HE[-1, 2, 3]) if len(trial.X_HE) else 0.0,
        "max_contact_force_N": float(forces.max()),
        "sim_time_s": float(trial.sim_time_s),
        "wall_time_s": float(trial.wall_time_s),
        "time_step_s": float(scenario.time_step),
        "plant_time_step_s": float(scenario.time_step),
        "control_period_s": float(scenario.control_period),
        "contact_model": scenario.contact.model,
        "fidelity": scenario.fidelity,
        "arm_mode": scenario.controller.arm_mode if scenario.robot.kind == "arm" else None,
        "seed": int(scenario.seed),
    }


def zero_error_check(scenario: Scenario) -> dict:
    """Does the demo's runner insert from the exact zero pose error?

    Runs :func:`precise_insert.strategies.run_insertion` with
    ``initial_pose_error=InitialPoseError()`` (no offset, tilt or yaw).

    Returns:
        ``{"inserted_at_zero_error": bool, "zero_error_termination": str,
        "zero_error_depth_m": float}``.
    """
    from precise_insert.scenarios import InitialPoseError
    from precise_insert.strategies import run_insertion

    run = run_insertion(scenario, initial_pose_error=InitialPoseError())
    return {
        "inserted_at_zero_error": bool(run.inserted),
        "zero_error_termination": run.termination,
        "zero_error_depth_m": float(run.depth_m),
    }


def bench_drake(
    scenario: Scenario,
    *,
    name: str | None = None,
    probe: ProbeConfig | None = None,
    zero_error: bool = True,
) -> dict:
    """Run and measure one Drake row (stage or arm scenario).

    Args:
        scenario: the scenario; its seed sets the start draw.
        name: row name (default ``scenario.name``).
        probe: probe settings.
        zero_error: also run :func:`zero_error_check` and add its fields.

    A RuntimeError of the build or the simulation (e.g. no inverse-kinematics
    solution) gives a row with ``error`` instead of the measurements, so that
    every preset keeps its row.
    """
    name = name or scenario.name
    try:
        row = measure(scenario, run_trial(scenario, probe=probe), name=name, engine="drake")
        if zero_error:
            row.update(zero_error_check(scenario))
    except RuntimeError as err:
        return {
            "name": name,
            "engine": "drake",
            "clearance_m": scenario.hole.clearance,
            "error": f"{type(err).__name__}: {err}",
        }
    return row


def machine_info() -> dict:
    """nproc (CPUs this process may use), CPU model, and library versions."""
    model = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        nproc = len(os.sched_getaffinity(0))
    except AttributeError:
        nproc = os.cpu_count()
    from importlib.metadata import PackageNotFoundError, version

    try:
        drake_version = version("drake")
    except PackageNotFoundError:
        drake_version = "unknown"
    info = {
        "nproc": nproc,
        "cpu_model": model,
        "python": platform.python_version(),
        "drake": drake_version,
    }
    try:
        import mujoco

        info["mujoco"] = mujoco.__version__
    except ImportError:
        pass
    return info


# ---------------------------------------------------------------- CLI


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``precise-insert bench sim``."""
    parser.add_argument("--peer", choices=["mujoco"], help="also run round_peg_20um in a peer")
    parser.add_argument(
        "--scenarios", metavar="A,B", help="comma-separated presets (default: all presets)"
    )
    parser.add_argument("--sweep", action="store_true", help="add the round_peg_20um curve")
    parser.add_argument(
        "--travel-factor",
        type=float,
        default=ProbeConfig.travel_factor,
        help="lateral probe step in units of the clearance (default 3)",
    )
    parser.add_argument(
        "--baseline-defaults",
        action="store_true",
        help="run every scenario twice, side by side: '/before' with the earlier shipped "
        "defaults (--set " + " ".join(BASELINE_OVERRIDES) + ", plus "
        + "; ".join(f"{k}: {' '.join(v)}" for k, v in BASELINE_PRESET_OVERRIDES.items())
        + ") and '/after' as given",
    )


def _selected(args, scenario: Scenario) -> list[Scenario]:
    if args.scenarios:
        names = [n.strip() for n in args.scenarios.split(",") if n.strip()]
        unknown = [n for n in names if n not in preset_names()]
        if unknown or not names:
            raise ValueError(
                f"--scenarios: unknown preset(s) {unknown!r}; choose from {preset_names()}"
            )
        chosen = [apply_overrides(make_scenario(n), args.overrides) for n in names]
    elif args.scenario or args.scenario_file or args.overrides:
        chosen = [scenario]
    else:
        chosen = [make_scenario(n) for n in preset_names()]
    if args.seed is not None:
        for s in chosen:
            s.seed = args.seed
    return chosen


def _bench_rows(scenario: Scenario, probe: ProbeConfig, baseline: bool) -> list[dict]:
    """One row, or with ``baseline`` "/before" (:func:`baseline_overrides`) and "/after" rows."""
    if not baseline:
        return [bench_drake(scenario, probe=probe)]
    before = apply_overrides(scenario, baseline_overrides(scenario.name))
    rows = [
        bench_drake(before, name=f"{scenario.name}/before", probe=probe),
        bench_drake(scenario, name=f"{scenario.name}/after", probe=probe),
    ]
    for row, variant in zip(rows, ("before", "after"), strict=True):
        row["variant"] = variant
    return rows


def _is_reference(row: dict) -> bool:
    return row.get("engine") == "drake" and row["name"].split("/")[0] == REFERENCE


def add_peer_ratio(rows: list[dict]) -> None:
    """Give each Drake ``round_peg_20um`` row ``drake_over_peer_rtf``: its RTF over
    that of the first peer row (MuJoCo defaults), and ``drake_over_peer_rtf_by_peer``
    (peer row name -> ratio); also the CPU-time ratios. Rows are changed in place."""
    peers = [r for r in rows if r.get("engine") not in (None, "drake") and "error" not in r]
    if not peers:
        return
    for row in rows:
        if not _is_reference(row) or "error" in row:
            continue
        ratios = {p["name"]: row["real_time_factor"] / p["real_time_factor"] for p in peers}
        row["drake_over_peer_rtf"] = ratios[peers[0]["name"]]
        row["drake_over_peer_rtf_by_peer"] = ratios
        peer_cpu = peers[0].get("cpu_real_time_factor", float("nan"))
        row["drake_over_peer_cpu_rtf"] = row.get("cpu_real_time_factor", math.nan) / peer_cpu


def run(args: argparse.Namespace, scenario: Scenario) -> dict:
    """Run the benchmark; returns ``{"machine", "scenarios", ["sweep"]}``."""
    probe = ProbeConfig(travel_factor=args.travel_factor).validate()
    baseline = bool(getattr(args, "baseline_defaults", False))
    chosen = _selected(args, scenario)
    from precise_insert.cli import with_progress

    bar = with_progress(args, chosen, desc="bench sim", unit="preset")
    rows = [row for s in bar for row in _bench_rows(s, probe, baseline)]
    reference = make_scenario(REFERENCE)
    if args.seed is not None:
        reference.seed = args.seed
    if args.peer == "mujoco":
        from precise_insert.benchmarks import mujoco_peer

        if not any(_is_reference(r) for r in rows):
            rows += _bench_rows(reference, probe, baseline)
        # the peer keeps its own 1 ms step (MuJoCo's defaults, the number to beat)
        peer_scene = apply_overrides(reference, BASELINE_OVERRIDES)
        rows += mujoco_peer.bench_rows(peer_scene, probe=probe)
        add_peer_ratio(rows)
    result = {"machine": machine_info(), "scenarios": rows}
    if args.sweep:
        result["sweep"] = [
            {
                **bench_drake(
                    apply_overrides(reference, sets),
                    name=f"{REFERENCE}[{label}]",
                    probe=probe,
                    zero_error=False,
                ),
                "overrides": sets,
            }
            for label, sets in with_progress(args, SWEEP, desc="sweep", unit="row")
        ]
    return result


def _fmt(value, scale: float, digits: int = 1) -> str:
    return "—" if value is None else f"{value * scale:.{digits}f}"


def _zero(row: dict) -> str:
    return "—" if "inserted_at_zero_error" not in row else str(row["inserted_at_zero_error"])


def format_human(result: dict) -> str:
    """The rows as a fixed-width table (µm for lengths)."""
    head = (
        f"{'scenario':34s} {'engine':7s} {'clear µm':>8s} {'facet µm':>8s} "
        f"{'travel µm':>9s} {'pen µm':>7s} {'h ms':>5s} {'RTF':>6s} {'cpuRTF':>6s} "
        f"{'zero-err':>8s}  inserted"
    )
    lines = [f"machine: {result['machine']['nproc']} × {result['machine']['cpu_model']}", head]
    for row in result["scenarios"] + result.get("sweep", []):
        if "error" in row:
            lines.append(f"{row['name']:34s} {row['engine']:7s} error: {row['error']}")
            continue
        lines.append(
            f"{row['name']:34s} {row['engine']:7s} {_fmt(row['clearance_m'], 1e6):>8s} "
            f"{_fmt(row['facet_error_m'], 1e6):>8s} {_fmt(row['lateral_travel_m'], 1e6):>9s} "
            f"{_fmt(row['max_penetration_m'], 1e6):>7s} "
            f"{_fmt(row.get('plant_time_step_s'), 1e3):>5s} {row['real_time_factor']:6.2f} "
            f"{row.get('cpu_real_time_factor', math.nan):6.2f} "
            f"{_zero(row):>8s}  {row['inserted']} ({row['termination']})"
        )
        if "drake_over_peer_rtf" in row:
            ratio = row["drake_over_peer_rtf"]
            lines.append(f"{'':34s} Drake / MuJoCo (defaults) RTF: {ratio:.3f}")
    return "\n".join(lines)
