"""``precise-insert bench sim``: simulation speed and physical fidelity per preset.

For each scenario the built-in stage strategy
(:class:`precise_insert.strategies.StageForceGuidedInsertion`) runs the
insertion; once the part is ``insertion_depth`` deep and has settled, a
:class:`LateralProbe` takes over the stage command and pushes the stage
toward +x by ``travel_factor`` × the clearance. From the recorded X_HE:

- ``max_penetration_m``: deepest overlap of the true peg with the true hole
  solid over the whole run (:func:`precise_insert.fidelity.max_penetration`);
- ``lateral_travel_m``: farthest distance of Eo from the hole axis during the
  probe (:func:`precise_insert.fidelity.lateral_travel`); rigid parts give
  the radial clearance;
- ``real_time_factor``: simulated time / wall time of ``Simulator.AdvanceTo``;
- ``facet_error_m``: r(1 − cos(π/n)) of the peg's resolution hint.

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
_STRATEGY_NAME = "stage_strategy"

#: One-dimensional sweeps around the ``round_peg_20um`` preset: (label, --set list).
SWEEP: list[tuple[str, list[str]]] = (
    [(f"hint={h:g}", [f"contact.peg_resolution_hint={h}"]) for h in (2e-3, 1e-3, 0.5e-3, 0.25e-3)]
    + [(f"modulus={m:g}", [f"contact.peg_hydroelastic_modulus={m}"]) for m in (1e7, 1e8, 1e9, 5e9)]
    + [(f"dissipation={d:g}", [f"contact.hunt_crossley_dissipation={d}"]) for d in (0.0, 50.0)]
    + [(f"margin={m:g}", [f"contact.hydroelastic_margin={m}"]) for m in (1e-5, 1e-4)]
    + [(f"num_sides={n}", [f"hole.num_sides={n}"]) for n in (32, 128)]
    + [
        (
            "modulus=5e9,margin=1e-5",
            ["contact.peg_hydroelastic_modulus=5e9", "contact.hydroelastic_margin=1e-5"],
        ),
        (
            "hint=1e-3,modulus=5e9",
            ["contact.peg_resolution_hint=1e-3", "contact.peg_hydroelastic_modulus=5e9"],
        ),
        (
            "hint=1e-3,modulus=5e9,margin=1e-5",
            [
                "contact.peg_resolution_hint=1e-3",
                "contact.peg_hydroelastic_modulus=5e9",
                "contact.hydroelastic_margin=1e-5",
            ],
        ),
    ]
)


# ---------------------------------------------------------------- the probe


def _probe_class():
    """The LeafSystem class, defined lazily so that importing this module stays light."""
    from pydrake.common.value import AbstractValue
    from pydrake.math import RigidTransform
    from pydrake.systems.framework import BasicVector, LeafSystem

    class LateralProbe(LeafSystem):
        """Passes the strategy's stage command through, then probes the wall.

        .. pydrake_system::

            name: LateralProbe
            input_ports:
            - stage_position_desired
            - X_WE
            output_ports:
            - stage_position_commanded

        Until the part has been ``insertion_depth`` deep for ``settle_time``
        the output equals ``stage_position_desired`` (6: x, y, z m; rx, ry,
        rz rad). Then the command is frozen at its value at that instant and
        its x target ramps by ``travel`` (m, along W's x) over ``ramp_time``
        and holds.

        Discrete state (periodic update, ``period`` s): [phase (0 pass, 1
        probe), t_inserted (s, −1 before), t_switch (s), frozen command (6)].
        """

        def __init__(self, *, X_WH, insertion_depth, travel, settle_time, ramp_time, period):
            super().__init__()
            self._X_HW = X_WH.inverse()
            self._depth = float(insertion_depth)
            self._travel = float(travel)
            self._settle = float(settle_time)
            self._ramp = float(ramp_time)
            self._state = self.DeclareDiscreteState(
                BasicVector(np.concatenate([[0.0, -1.0, 0.0], np.zeros(6)]))
            )
            self.DeclareVectorInputPort("stage_position_desired", 6)
            self.DeclareAbstractInputPort("X_WE", AbstractValue.Make(RigidTransform()))
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
            self.DeclareVectorOutputPort("stage_position_commanded", 6, self._calc_command)

        def _update(self, context, discrete_state):
            x = context.get_discrete_state(self._state).value().copy()
            t = context.get_time()
            if x[0] == 0.0:
                X_HE = self._X_HW @ self.get_input_port(1).Eval(context)
                if x[1] < 0.0 and -X_HE.translation()[2] >= self._depth:
                    x[1] = t
                if x[1] >= 0.0 and t - x[1] >= self._settle:
                    x[0], x[2] = 1.0, t
                    x[3:] = self.get_input_port(0).Eval(context)
            discrete_state.set_value(self._state, x)

        def _calc_command(self, context, output):
            x = context.get_discrete_state(self._state).value()
            if x[0] == 0.0:
                output.SetFromVector(self.get_input_port(0).Eval(context))
                return
            q = x[3:].copy()
            ramp = 1.0 if self._ramp <= 0 else min(1.0, (context.get_time() - x[2]) / self._ramp)
            q[0] += ramp * self._travel
            output.SetFromVector(q)

        def probe_started_at(self, context) -> float | None:
            """Time the probe took over, s, or None."""
            x = context.get_discrete_state(self._state).value()
            return float(x[2]) if x[0] == 1.0 else None

    return LateralProbe


# ---------------------------------------------------------------- one trial


@dataclass
class ProbeConfig:
    """Timing and size of the lateral probe.

    Attributes:
        travel_factor: stage x target step, in units of the radial clearance.
        settle_time: wait after reaching the insertion depth, s.
        ramp_time: duration of the x ramp, s.
        hold_time: time held at the end of the ramp, s.
    """

    travel_factor: float = 3.0
    settle_time: float = 0.05
    ramp_time: float = 0.05
    hold_time: float = 0.05

    def validate(self) -> "ProbeConfig":
        for name in ("travel_factor", "settle_time", "ramp_time", "hold_time"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise ValueError(f"probe.{name} must be a finite number >= 0, got {value!r}")
        return self


@dataclass
class Trial:
    """A recorded insertion + probe.

    Attributes:
        inserted: the tip reached ``insertion_depth``.
        termination: "probed", "time_limit", "force_limit" or "non_finite".
        t: sample times, s, (N,).
        X_HE: poses of E in H, (N, 4, 4).
        F_E_W: true contact wrench on the part, Drake order [τ; f], (N, 6).
        probe_index: first sample of the probe phase (None if never probed).
        sim_time_s, wall_time_s: simulated and wall time of AdvanceTo, s.
        build_time_s: wall time to build the diagram, s.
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


def build_probe_diagram(scenario: Scenario, *, seed: int | None, probe: ProbeConfig, gains=None):
    """Station + built-in stage strategy + LateralProbe.

    Returns:
        (diagram, handles, probe_system).

    Raises:
        NotImplementedError: the scenario uses the arm (no built-in arm strategy yet).
    """
    from pydrake.systems.framework import DiagramBuilder

    from precise_insert.station import add_insertion_station
    from precise_insert.strategies import StageForceGuidedInsertion, StageStrategyGains

    if scenario.robot.kind != "stage":
        raise NotImplementedError(
            f"scenario {scenario.name!r} uses the arm; the built-in arm strategy "
            "(strategies._add_arm_strategy) is not implemented yet"
        )
    builder = DiagramBuilder()
    h = add_insertion_station(builder=builder, scenario=scenario, seed=seed)
    strategy = builder.AddNamedSystem(
        _STRATEGY_NAME,
        StageForceGuidedInsertion(
            q0=h.q0,
            X_WH=h.X_WH,
            X_SE=h.X_SE,
            insertion_depth=scenario.insertion_depth,
            period=scenario.control_period,
            gains=gains or StageStrategyGains(),
        ),
    )
    prober = builder.AddSystem(
        _probe_class()(
            X_WH=h.X_WH,
            insertion_depth=scenario.insertion_depth,
            travel=probe.travel_factor * scenario.hole.clearance,
            settle_time=probe.settle_time,
            ramp_time=probe.ramp_time,
            period=scenario.control_period,
        )
    )
    builder.Connect(h.ports["wrench_sensor_measured"], strategy.get_input_port(0))
    builder.Connect(h.ports["X_WE"], strategy.get_input_port(1))
    builder.Connect(strategy.get_output_port(), prober.get_input_port(0))
    builder.Connect(h.ports["X_WE"], prober.get_input_port(1))
    builder.Connect(prober.get_output_port(), h.ports["stage_position_commanded"])
    return builder.Build(), h, prober


def start_pose(scenario: Scenario, error) -> "RigidTransform":  # noqa: F821
    """X_HE at the start for a given InitialPoseError, by the station's rule.

    R_HE = Rx(tilt x)·Ry(tilt y)·Rz(yaw); p_HEo = (x, y, standoff + h·sin|tilt|)
    with h the peg's half extent, so the tilted tip clears the top face.
    """
    from pydrake.math import RigidTransform, RotationMatrix

    R = (
        RotationMatrix.MakeXRotation(error.tilt_xy[0])
        @ RotationMatrix.MakeYRotation(error.tilt_xy[1])
        @ RotationMatrix.MakeZRotation(error.yaw)
    )
    peg = scenario.peg
    half = peg.radius * (math.sqrt(2.0) if peg.shape == "square" else 1.0)
    half += 0.5 * (peg.num_pins - 1) * peg.pitch
    lift = half * math.sin(math.hypot(*error.tilt_xy))
    return RigidTransform(R, [error.p_xy[0], error.p_xy[1], scenario.robot.standoff + lift])


def _stage_q(plant, context, h, X_WE) -> np.ndarray:
    """Stage joints putting E at X_WE: rotary joints (Rx·Ry·Rz) first, then x, y, z."""
    q = np.zeros(6)
    plant.SetPositions(context, h.robot_instance, q)
    R0 = plant.CalcRelativeTransform(context, plant.world_frame(), h.frame_E).rotation()
    R = (R0.inverse() @ X_WE.rotation()).matrix()
    q[3:] = [
        math.atan2(-R[1, 2], R[2, 2]),
        math.asin(max(-1.0, min(1.0, R[0, 2]))),
        math.atan2(-R[0, 1], R[0, 0]),
    ]
    plant.SetPositions(context, h.robot_instance, q)
    p = plant.CalcRelativeTransform(context, plant.world_frame(), h.frame_E).translation()
    q[:3] = X_WE.translation() - p
    plant.SetPositions(context, h.robot_instance, q)
    return q


def run_trial(
    scenario: Scenario,
    *,
    seed: int | None = None,
    probe: ProbeConfig | None = None,
    duration: float | None = None,
    force_limit: float = 30.0,
    gains=None,
    start=None,
) -> Trial:
    """Insert with the built-in strategy, then probe the wall; record X_HE.

    Args:
        scenario: validated stage scenario.
        seed: initial pose seed (default ``scenario.seed``).
        probe: probe timing (default ProbeConfig()).
        duration: time limit of the insertion phase, s (default scenario.duration).
        force_limit: |f| of the true contact force that aborts the run, N.
        gains: StageStrategyGains of the built-in strategy (default gains).
        start: an InitialPoseError that replaces the sampled one (exact start
            poses for tests); the stage and the strategy's targets start there.
    """
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import EventStatus

    probe = (probe or ProbeConfig()).validate()
    duration = scenario.duration if duration is None else float(duration)
    if not math.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be > 0, got {duration!r}")
    t0 = time.perf_counter()
    diagram, h, prober = build_probe_diagram(scenario, seed=seed, probe=probe, gains=gains)
    simulator = Simulator(diagram)
    if start is not None:
        root = simulator.get_mutable_context()
        plant_context = h.plant.GetMyMutableContextFromRoot(root)
        q = _stage_q(h.plant, plant_context, h, h.X_WH @ start_pose(scenario, start))
        strategy = diagram.GetSubsystemByName(_STRATEGY_NAME)
        x = strategy.GetMyMutableContextFromRoot(root).get_mutable_discrete_state(0)
        for i in range(6):
            x.SetAtIndex(i, q[i])
    build_time = time.perf_counter() - t0
    X_port, F_port = h.ports["X_WE"], h.ports["F_E_W_true"]
    X_HW = h.X_WH.inverse()
    log_t, log_X, log_F = [], [], []
    state = {"reason": "probed", "probe_at": None, "inserted": False}
    probe_len = probe.ramp_time + probe.hold_time

    def monitor(root):
        t = root.get_time()
        X_HE = (X_HW @ X_port.Eval(X_port.get_system().GetMyContextFromRoot(root))).GetAsMatrix4()
        F = F_port.Eval(F_port.get_system().GetMyContextFromRoot(root))
        if not (np.all(np.isfinite(X_HE)) and np.all(np.isfinite(F))):
            state["reason"] = "non_finite"
            return EventStatus.ReachedTermination(diagram, "non-finite state")
        log_t.append(t)
        log_X.append(X_HE)
        log_F.append(np.array(F))
        state["inserted"] |= -X_HE[2, 3] >= scenario.insertion_depth
        if state["probe_at"] is None:
            started = prober.probe_started_at(prober.GetMyContextFromRoot(root))
            if started is not None:
                state["probe_at"] = len(log_t) - 1
                state["probe_t"] = started
            elif np.linalg.norm(F[3:]) > force_limit:
                state["reason"] = "force_limit"
                return EventStatus.ReachedTermination(diagram, "force limit")
            elif t >= duration:
                state["reason"] = "time_limit"
                return EventStatus.ReachedTermination(diagram, "time limit")
        elif t >= state["probe_t"] + probe_len:
            return EventStatus.ReachedTermination(diagram, "probe done")
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration + probe.settle_time + probe_len + 1.0)
    wall = time.perf_counter() - start
    return Trial(
        inserted=bool(state["inserted"]),
        termination=state["reason"],
        t=np.array(log_t),
        X_HE=np.array(log_X).reshape(-1, 4, 4),
        F_E_W=np.array(log_F).reshape(-1, 6),
        probe_index=state["probe_at"],
        sim_time_s=float(simulator.get_context().get_time()),
        wall_time_s=float(wall),
        build_time_s=float(build_time),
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
    return {
        "name": name,
        "engine": engine,
        "clearance_m": clearance,
        "facet_error_m": facet_error(scenario.peg.radius, scenario.contact.peg_resolution_hint),
        "hole_facet_error_m": float(scenario.peg.radius * (1 - math.cos(math.pi / sides))),
        "lateral_travel_m": travel,
        "travel_over_clearance": None if travel is None else travel / clearance,
        "max_penetration_m": pen.max_penetration_m,
        "penetration_over_clearance": pen.max_penetration_m / abs(clearance),
        "real_time_factor": float(rtf),
        "inserted": bool(trial.inserted),
        "termination": trial.termination,
        "depth_m": float(-trial.X_HE[-1, 2, 3]) if len(trial.X_HE) else 0.0,
        "max_contact_force_N": float(forces.max()),
        "sim_time_s": float(trial.sim_time_s),
        "wall_time_s": float(trial.wall_time_s),
        "time_step_s": float(scenario.time_step),
        "seed": int(scenario.seed),
    }


def bench_drake(scenario: Scenario, *, name: str | None = None, probe: ProbeConfig | None = None):
    """Run and measure one Drake row; arm scenarios give a row with ``missing``."""
    name = name or scenario.name
    try:
        trial = run_trial(scenario, probe=probe)
    except NotImplementedError as err:
        return {
            "name": name,
            "engine": "drake",
            "clearance_m": scenario.hole.clearance,
            "missing": str(err),
        }
    return measure(scenario, trial, name=name, engine="drake")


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


def run(args: argparse.Namespace, scenario: Scenario) -> dict:
    """Run the benchmark; returns ``{"machine", "scenarios", ["sweep"]}``."""
    probe = ProbeConfig(travel_factor=args.travel_factor).validate()
    rows = [bench_drake(s, probe=probe) for s in _selected(args, scenario)]
    reference = make_scenario(REFERENCE)
    if args.seed is not None:
        reference.seed = args.seed
    if args.peer == "mujoco":
        from precise_insert.benchmarks import mujoco_peer

        rows += mujoco_peer.bench_rows(reference, probe=probe)
    result = {"machine": machine_info(), "scenarios": rows}
    if args.sweep:
        result["sweep"] = [
            {
                **bench_drake(
                    apply_overrides(reference, sets), name=f"{REFERENCE}[{label}]", probe=probe
                ),
                "overrides": sets,
            }
            for label, sets in SWEEP
        ]
    return result


def _fmt(value, scale: float, digits: int = 1) -> str:
    return "—" if value is None else f"{value * scale:.{digits}f}"


def format_human(result: dict) -> str:
    """The rows as a fixed-width table (µm for lengths)."""
    head = (
        f"{'scenario':34s} {'engine':7s} {'clear µm':>8s} {'facet µm':>8s} "
        f"{'travel µm':>9s} {'pen µm':>7s} {'RTF':>6s}  inserted"
    )
    lines = [f"machine: {result['machine']['nproc']} × {result['machine']['cpu_model']}", head]
    for row in result["scenarios"] + result.get("sweep", []):
        if "missing" in row:
            lines.append(f"{row['name']:34s} {row['engine']:7s} missing: {row['missing']}")
            continue
        lines.append(
            f"{row['name']:34s} {row['engine']:7s} {_fmt(row['clearance_m'], 1e6):>8s} "
            f"{_fmt(row['facet_error_m'], 1e6):>8s} {_fmt(row['lateral_travel_m'], 1e6):>9s} "
            f"{_fmt(row['max_penetration_m'], 1e6):>7s} {row['real_time_factor']:6.2f}  "
            f"{row['inserted']} ({row['termination']})"
        )
    return "\n".join(lines)
