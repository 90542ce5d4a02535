"""``precise-insert bench estimator``: EKF vs momentum observer against the true wrench.

Runs the phased validation of :mod:`precise_insert.estimation.validation`
(free motion, constant contact with a −15 N step, sliding, insertion with
lateral contact) once on an arm scenario and scores both observers on the
same run. A stage scenario (the CLI's default preset) is replaced by the
``shaft_bearing`` preset (seed 004's task) with the same seed; the result
names the scenario used.
"""

import argparse
import os
import tempfile
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Benchmark options."""
    parser.add_argument("--plot", metavar="FILE", help="write a PNG of true/sensed/estimated force")
    parser.add_argument(
        "--duration", type=float, default=None, help="simulated time, s (default: all phases)"
    )


def run(args: argparse.Namespace, scenario) -> dict:
    """Run the validation and return the JSON-ready result."""
    from precise_insert.estimation.validation import (
        DURATION,
        run_validation,
        score,
        speed_at_contacts,
        whole_run_rms,
    )
    from precise_insert.scenarios import make_scenario

    note = None
    if scenario.robot.kind != "arm":
        note = f"scenario {scenario.name!r} has no arm; used 'shaft_bearing'"
        scenario = make_scenario("shaft_bearing", seed=scenario.seed)
    duration = DURATION if getattr(args, "duration", None) is None else args.duration
    if not (isinstance(duration, (int, float)) and DURATION * 0.5 < duration <= 10.0):
        raise ValueError(f"--duration must be in ({DURATION * 0.5}, 10] s, got {duration!r}")
    plot = getattr(args, "plot", None)
    if plot:
        from precise_insert.checks import output_file

        output_file("--plot", plot)  # before the run, not after it
    log = run_validation(scenario, duration=duration)
    rows = score(log)
    rms = whole_run_rms(log, exclude_impacts=False)
    calm = whole_run_rms(log, exclude_impacts=True)
    result = {
        "scenario_used": scenario.name,
        "seed": scenario.seed,
        "rows": rows,
        "ekf_vs_momentum_rms_ratio": rms["ekf"] / rms["momentum"],
        "rms_error_whole_run_N": rms,
        "ekf_vs_momentum_rms_ratio_excluding_impacts": calm["ekf"] / calm["momentum"],
        "rms_error_whole_run_excluding_impacts_N": calm,
        "contacts": [
            {"t_s": t, "speed_m_per_s": v, "peak_force_N": f}
            for t, v, f in speed_at_contacts(log.t, log.truth, log.V_WE)
        ],
        "friction": log.friction,
        "sim_wall_s": log.wall_s,
        "sim_time_s": float(log.t[-1]),
    }
    if note:
        result["note"] = note
    if plot:
        write_plot(log, Path(plot))
        result["plot"] = str(plot)
    return result


def write_plot(log, path: Path) -> None:
    """Write true vs sensed vs estimated forces (x, z of W) as a PNG, atomically."""
    from matplotlib.figure import Figure

    # A bare Figure (no pyplot) renders with Agg without touching the user's backend.
    fig = Figure(figsize=(9, 6))
    axes = fig.subplots(2, 1, sharex=True)
    for ax, (axis, label) in zip(axes, ((3, "f_x"), (5, "f_z")), strict=True):
        ax.plot(log.t, log.truth[axis], "k", lw=1.5, label="true (contact results)")
        ax.plot(
            log.t,
            log.sensed[axis - 3],
            color="tab:orange",
            lw=0.8,
            label="sensed (F/T model + Butterworth, tared)",
        )
        ax.plot(
            log.t,
            log.momentum[axis],
            color="tab:green",
            lw=0.6,
            alpha=0.6,
            label="momentum observer",
        )
        ax.plot(log.t, log.ekf[axis], color="tab:blue", lw=0.8, label="EKF observer")
        ax.set_ylabel(f"{label} in W [N]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper left")
    axes[1].set_xlabel("time [s]")
    fig.suptitle("Contact force on the part: truth vs sensor vs observers")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".png")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=120, format="png")
        os.chmod(tmp, 0o644)  # mkstemp creates 0600; the image is for the README
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def format_human(result: dict) -> str:
    """The result as a table."""
    lines = [
        f"estimator benchmark on {result['scenario_used']} (seed {result['seed']})",
        f"{'scenario':<18}{'observer':<10}{'rms N':>8}{'peak N':>9}{'bias N':>8}"
        f"{'rise ms':>9}{'µs/step':>9}{'rms* N':>8}{'peak* N':>9}",
    ]
    for r in result["rows"]:
        rise = "-" if r["rise_time_s"] is None else f"{1e3 * r['rise_time_s']:.1f}"
        lines.append(
            f"{r['scenario']:<18}{r['observer']:<10}{r['rms_error_N']:>8.3f}"
            f"{r['peak_force_N']:>9.2f}{r['bias_N']:>8.3f}{rise:>9}"
            f"{1e6 * r['cost_per_step_s']:>9.0f}{r['rms_error_excluding_impacts_N']:>8.3f}"
            f"{r['peak_force_excluding_impacts_N']:>9.2f}"
        )
    lines.append(
        f"EKF / momentum RMS ratio, whole run: {result['ekf_vs_momentum_rms_ratio']:.3f}; "
        f"excluding impact samples: {result['ekf_vs_momentum_rms_ratio_excluding_impacts']:.3f}"
    )
    lines.append("* excluding 20 ms after each one-sample jump of the true force > 20 N")
    for c in result.get("contacts", []):
        lines.append(
            f"touch-down at {c['t_s']:.3f} s: {1e3 * c['speed_m_per_s']:.1f} mm/s, "
            f"peak {c['peak_force_N']:.1f} N"
        )
    friction = result.get("friction")
    if friction:
        fit = friction["identified"]
        lines.append(
            "identified friction: f_c "
            + " ".join(f"{x:.3f}" for x in fit["coulomb_N_m"])
            + " N·m; b "
            + " ".join(f"{x:.3f}" for x in fit["viscous_N_m_s_per_rad"])
            + f" N·m·s/rad; v_s {fit['stribeck_velocity_rad_per_s']:.4f} rad/s"
        )
    if "note" in result:
        lines.append(result["note"])
    return "\n".join(lines)
