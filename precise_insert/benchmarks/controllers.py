"""``precise-insert bench controllers``: controller cost per step and real-time factors.

Per controller: wall time of one control update (Python overhead) on the
shipped arm (impedance, hybrid) and the stage (admittance). Per preset: RTF
under its default controller and under a zero-cost constant controller
(arm: gravity torque at q0; stage: targets held at q0; see
``controllers.wiring``), side by side in one run, and their ratio; the controller
share of a step is 1 − RTF_default/RTF_zero (target ≤ 30 %).
"""

import argparse
import time

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--sim-time", type=float, default=0.3, help="simulated s per run")
    parser.add_argument("--presets", nargs="*", help="presets to run (default: all)")
    parser.add_argument("--repeats", type=int, default=300, help="timed updates per controller")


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


def _step_cost(scenario_name: str, kind: str, repeats: int) -> float:
    """Median wall time of one controller update, s."""
    from pydrake.systems.framework import DiagramBuilder

    from precise_insert.controllers.wiring import add_default_controller
    from precise_insert.scenarios import make_scenario
    from precise_insert.station import add_insertion_station

    scenario = make_scenario(scenario_name)
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=scenario)
    ctrl = add_default_controller(builder=builder, station=station, scenario=scenario, kind=kind)
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    cctx = ctrl.GetMyContextFromRoot(ctx)
    values = ctrl.AllocateDiscreteVariables()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        ctrl._update(cctx, values)  # the periodic update handler, as the simulator calls it
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def run(args: argparse.Namespace, scenario) -> dict:
    """Run the benchmark; returns the JSON-ready table."""
    from precise_insert.scenarios import make_scenario, preset_names

    if not args.sim_time > 0:
        raise ValueError(f"--sim-time must be > 0 s, got {args.sim_time!r}")
    if args.repeats < 1:
        raise ValueError(f"--repeats must be >= 1, got {args.repeats!r}")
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
    }
    presets = {}
    for name in names:
        sc = make_scenario(name)
        rtf_zero = _rtf(sc, "zero", args.sim_time)
        rtf_default = _rtf(sc, "default", args.sim_time)
        presets[name] = {
            "robot": sc.robot.kind,
            "rtf_default": rtf_default,
            "rtf_zero": rtf_zero,
            "ratio": rtf_default / rtf_zero,
            "controller_share": 1.0 - rtf_default / rtf_zero,
        }
    return {
        "benchmark": "controllers",
        "sim_time": args.sim_time,
        "step_seconds": per_controller,
        "presets": presets,
        "target_controller_share": 0.30,
    }


def format_human(result: dict) -> str:
    """Table for the terminal."""
    lines = ["controller update wall time (median):"]
    for k, v in result["step_seconds"].items():
        lines.append(f"  {k:12s} {v * 1e6:8.1f} µs")
    lines.append(
        f"{'preset':16s} {'robot':6s} {'RTF default':>12s} {'RTF zero':>10s} {'share':>7s}"
    )
    for name, r in result["presets"].items():
        lines.append(
            f"{name:16s} {r['robot']:6s} {r['rtf_default']:12.3f} {r['rtf_zero']:10.3f} "
            f"{r['controller_share']:7.1%}"
        )
    return "\n".join(lines)
