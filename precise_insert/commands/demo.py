"""``precise-insert demo``: one insertion with the built-in strategy."""

import argparse
from pathlib import Path

from precise_insert.atomic import write_text_atomically
from precise_insert.checks import output_file


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--duration", type=float, help="simulated time limit, s")
    parser.add_argument("--html", metavar="FILE", help="write a Meshcat recording (HTML)")


def run(args: argparse.Namespace, scenario) -> dict:
    from precise_insert.strategies import run_insertion

    meshcat = None
    if args.html:
        out = Path(args.html)
        output_file("--html", out)  # before the (long) run, not after it
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
        meshcat.StartRecording(frames_per_second=60.0)
    result = run_insertion(scenario, duration=args.duration, meshcat=meshcat)
    summary = result.summary()
    summary["seed"] = scenario.seed
    if result.termination == "non_finite":
        summary["failure"] = f"the simulation of {scenario.name!r} reached a non-finite state"
    summary["initial_offset_m"] = (
        [float(v) for v in result.X_HE[0, :2, 3]] if len(result.X_HE) else None
    )
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
        _aim_camera(meshcat, result, scenario)
        write_text_atomically(out, meshcat.StaticHtml())
        summary["html"] = str(out)
    return summary


def _aim_camera(meshcat, result, scenario) -> None:
    """Look at the hole from a distance that frames the part (mm to cm)."""
    import numpy as np

    p_WH = np.asarray(result.X_WH.translation())
    d = 6.0 * max(scenario.hole.outer_half_width, scenario.peg.length)
    meshcat.SetCameraPose(p_WH + np.array([d, -d, 0.7 * d]), p_WH)


def format_human(result: dict) -> str:
    verdict = "inserted" if result["inserted"] else f"not inserted ({result['termination']})"
    lines = [
        f"{result['scenario']} (seed {result['seed']}): {verdict}",
        f"  depth {result['depth_m'] * 1e3:.3f} mm, peak contact force "
        f"{result['max_contact_force_N']:.3f} N",
        f"  {result['sim_time_s']:.3f} s simulated in {result['wall_time_s']:.2f} s "
        f"(real-time factor {result['real_time_factor']:.2f})",
    ]
    if "html" in result:
        lines.append(f"  recording: {result['html']}")
    return "\n".join(lines)
