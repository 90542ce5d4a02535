"""``precise-insert bench controllers``: controller cost per step and real-time factors.

Per controller: median wall time of one control update (Python overhead) on
the shipped arm (impedance, hybrid) and the stage (admittance), timed on a
context taken from a simulation that already ran ``SETTLE_TIME`` (so the
state is a real one: the torque-rate limit does not bind as it does on a
default context), plus the OSQP allocation alone on a problem whose limits
bind. Per preset: RTF under its default controller and under a zero-cost
constant controller (arm: gravity torque at q0; stage: targets held at q0;
see ``controllers.wiring``), side by side in one run, their ratio, the
controller share of a step 1 − RTF_default/RTF_zero (target ≤ 30 %) and the
controller's wall time per plant step in the simulation, (1/RTF_default −
1/RTF_zero)·h (larger than the isolated median: the simulation's physics
evicts the interpreter's data from the CPU caches between updates). Each RTF
is the best of ``--rounds`` interleaved runs, the least-disturbed one on a
shared machine.
"""

import argparse
import math
import time

import numpy as np

SCENARIO_OPTIONS = False  # the benchmark runs its --presets; the CLI hides --scenario


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--sim-time", type=float, default=0.3, help="simulated s per run")
    parser.add_argument("--presets", nargs="*", help="presets to run (default: all)")
    parser.add_argument("--repeats", type=int, default=300, help="timed updates per controller")
    parser.add_argument(
        "--rounds",
        type=int,
        default=3,
        help="interleaved zero/default runs per preset; the fastest of each is kept",
    )


def _rtf(scenario, kind: str, sim_time: float) -> float:
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from precise_insert.controllers.wiring import add_default_controller
    from precise_insert.station import add_insertion_station

    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=scenario)
    add_default_controller(builder=builder, station=station, scenario=scenario, kind=kind)
    sim = Simulator(builder.Build())
    sim.Initialize()
    start = time.perf_counter()
    sim.AdvanceTo(sim_time)
    return sim_time / (time.perf_counter() - start)


#: Simulated time before the isolated update timing, s.
SETTLE_TIME = 0.05


def _step_cost(scenario_name: str, kind: str, repeats: int) -> float:
    """Median wall time of one controller update, s, at a state reached in simulation."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from precise_insert.controllers.wiring import add_default_controller
    from precise_insert.scenarios import make_scenario
    from precise_insert.station import add_insertion_station

    scenario = make_scenario(scenario_name)
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=scenario)
    ctrl = add_default_controller(builder=builder, station=station, scenario=scenario, kind=kind)
    sim = Simulator(builder.Build())
    sim.AdvanceTo(SETTLE_TIME)
    ctx = sim.get_context().Clone()
    cctx = ctrl.GetMyContextFromRoot(ctx)
    values = ctrl.AllocateDiscreteVariables()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ctrl.calc_discrete_update(cctx, values)  # as the simulator calls it
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def _allocation_cost(scenario_name: str, repeats: int) -> float:
    """Median wall time of one OSQP allocation with binding limits on the arm, s."""
    from pydrake.systems.framework import DiagramBuilder

    from precise_insert.controllers.allocation import TorqueAllocator
    from precise_insert.controllers.arm_model import ArmModel
    from precise_insert.scenarios import make_scenario
    from precise_insert.station import add_insertion_station

    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=make_scenario(scenario_name))
    arm = ArmModel(station.plant, station.frame_E, station.robot_instance)
    n = arm.nv
    terms = arm.terms(arm.default_positions(), np.zeros(n))
    limit = arm.effort_limits()
    u_des = -terms.tau_g + 2.0 * limit * np.sign(np.arange(n) % 2 - 0.5)  # every joint beyond
    alloc = TorqueAllocator(n)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        alloc.solve(u_des, terms.J_bar, -limit, limit, np.zeros(n))
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def run(args: argparse.Namespace, scenario) -> dict:
    """Run the benchmark; returns the JSON-ready table."""
    from precise_insert.scenarios import make_scenario, preset_names

    if args.scenario or args.scenario_file or args.overrides:
        raise ValueError(
            "bench controllers: --scenario, --scenario-file and --set do not apply "
            "(use --presets NAME ...)"
        )
    if not (math.isfinite(args.sim_time) and args.sim_time > 0):
        raise ValueError(f"--sim-time must be a finite time > 0 s, got {args.sim_time!r}")
    if args.repeats < 1:
        raise ValueError(f"--repeats must be >= 1, got {args.repeats!r}")
    rounds = getattr(args, "rounds", 3)
    if rounds < 1:
        raise ValueError(f"--rounds must be >= 1, got {rounds!r}")
    names = args.presets or preset_names()
    unknown = [n for n in names if n not in preset_names()]
    if unknown:
        raise ValueError(f"--presets: unknown preset(s) {unknown!r}")
    arm = next(n for n in preset_names() if make_scenario(n).robot.kind == "arm")
    stage = next(n for n in preset_names() if make_scenario(n).robot.kind == "stage")
    per_controller = {
        "impedance": _step_cost(arm, "impedance", args.repeats),
        "hybrid": _step_cost(arm, "hybrid", args.repeats),
        "admittance": _step_cost(stage, "admittance", args.repeats),
        "osqp_allocation": _allocation_cost(arm, args.repeats),
    }
    presets = {}
    for name in names:
        sc = make_scenario(name)
        # Interleaved, best of ``rounds``: the least-disturbed run on a shared machine.
        rtf_zero, rtf_default = 0.0, 0.0
        for _ in range(rounds):
            rtf_zero = max(rtf_zero, _rtf(sc, "zero", args.sim_time))
            rtf_default = max(rtf_default, _rtf(sc, "default", args.sim_time))
        presets[name] = {
            "robot": sc.robot.kind,
            "controller_seconds_per_step": (1.0 / rtf_default - 1.0 / rtf_zero) * sc.time_step,
            "rtf_default": rtf_default,
            "rtf_zero": rtf_zero,
            "ratio": rtf_default / rtf_zero,
            "controller_share": 1.0 - rtf_default / rtf_zero,
        }
    return {
        "benchmark": "controllers",
        "sim_time": args.sim_time,
        "settle_time": SETTLE_TIME,
        "rounds": rounds,
        "step_seconds": per_controller,
        "presets": presets,
        "target_controller_share": 0.30,
    }


def format_human(result: dict) -> str:
    """Table for the terminal."""
    lines = ["controller update wall time (median, isolated):"]
    for k, v in result["step_seconds"].items():
        lines.append(f"  {k:16s} {v * 1e6:8.1f} µs")
    lines.append(
        f"{'preset':16s} {'robot':6s} {'RTF default':>12s} {'RTF zero':>10s} {'share':>7s} "
        f"{'ctrl µs/step':>13s}"
    )
    for name, r in result["presets"].items():
        lines.append(
            f"{name:16s} {r['robot']:6s} {r['rtf_default']:12.3f} {r['rtf_zero']:10.3f} "
            f"{r['controller_share']:7.1%} {r['controller_seconds_per_step'] * 1e6:13.1f}"
        )
    return "\n".join(lines)
