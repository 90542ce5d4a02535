"""``precise-insert bench estimator``: EKF vs momentum observer against the true wrench.

Runs the phased validation of :mod:`precise_insert.estimation.validation`
(free motion, constant contact with a −15 N step, sliding, insertion with
lateral contact) on an arm scenario and scores both observers on the same
run. A stage scenario (the CLI's default preset) is replaced by the
``shaft_bearing`` preset (seed 004's task) with the same seed and the same
``--set`` overrides; the result names the scenario used.

The rig runs at the scenario's own plant step and control period (the
observers at the plant step). ``--steps H [H ...]`` sweeps the plant step
and control period together (s, e.g. ``--steps 1e-3 2e-3 5e-3``);
``--seeds S [S ...]`` repeats each step on several seeds. Every run is
scored against issue 4's criterion (:func:`~precise_insert.estimation.validation.criterion`):
EKF insertion RMS ≤ 5 % of the insertion window's peak true force, 63 % lag
≤ 10 ms, constant-contact bias ≤ 0.30 N, whole-run EKF/momentum RMS ratio
< 1. JSON: the first run's fields at the top level (``rows``, ratios,
``friction``…), plus ``runs`` (one entry per step and seed, each with its
``time_step_s``, ``seed``, ``rows``, ``criterion``) and ``criterion_by_step``
({step: {"seeds", "met_on", "met"}}).
"""

import argparse
import copy
import os
import tempfile
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Benchmark options."""
    parser.add_argument("--plot", metavar="FILE", help="write a PNG of true/sensed/estimated force")
    parser.add_argument(
        "--duration", type=float, default=None, help="simulated time, s (default: all phases)"
    )
    parser.add_argument(
        "--steps",
        type=float,
        nargs="+",
        default=None,
        metavar="H",
        help="plant steps = control periods to sweep, s (default: the scenario's own)",
    )
    parser.add_argument(
        "--seeds",
        type=int,
        nargs="+",
        default=None,
        metavar="S",
        help="seeds to run at each step (default: the scenario's seed)",
    )


def _arm_scenario(args: argparse.Namespace, scenario):
    """(scenario, note): ``scenario`` or, for a stage, shaft_bearing with the same --set."""
    from precise_insert.scenarios import apply_overrides, make_scenario

    if scenario.robot.kind == "arm":
        return scenario, None
    note = f"scenario {scenario.name!r} has no arm; used 'shaft_bearing'"
    arm = make_scenario("shaft_bearing", seed=scenario.seed)
    overrides = list(getattr(args, "overrides", None) or [])
    if overrides:  # the --set of the command line apply to the preset actually run
        arm = apply_overrides(arm, overrides)
        note += " with the same --set overrides"
    return arm.validate(), note


def _check_list(name: str, values, check) -> list:
    if values is None:
        return []
    values = list(values)
    if not values:
        raise ValueError(f"{name} needs at least one value, got {values!r}")
    for value in values:
        if not check(value):
            raise ValueError(f"{name} has a bad value {value!r}")
    return values


def _one_run(scenario, duration: float) -> tuple[dict, object]:
    from precise_insert.estimation.validation import (
        criterion,
        run_validation,
        score,
        speed_at_contacts,
        whole_run_rms,
    )

    log = run_validation(scenario, duration=duration)
    rows = score(log)
    rms = whole_run_rms(log, exclude_impacts=False)
    calm = whole_run_rms(log, exclude_impacts=True)
    run = {
        "time_step_s": scenario.time_step,
        "control_period_s": scenario.control_period,
        "seed": scenario.seed,
        "rows": rows,
        "ekf_vs_momentum_rms_ratio": rms["ekf"] / rms["momentum"],
        "rms_error_whole_run_N": rms,
        "ekf_vs_momentum_rms_ratio_excluding_impacts": calm["ekf"] / calm["momentum"],
        "rms_error_whole_run_excluding_impacts_N": calm,
        "criterion": criterion(log, rows),
        "contacts": [
            {"t_s": t, "speed_m_per_s": v, "peak_force_N": f}
            for t, v, f in speed_at_contacts(log.t, log.truth, log.V_WE)
        ],
        "friction": log.friction,
        "sim_wall_s": log.wall_s,
        "sim_time_s": float(log.t[-1]),
    }
    return run, log


def run(args: argparse.Namespace, scenario) -> dict:
    """Run the validation(s) and return the JSON-ready result."""
    from precise_insert.estimation.validation import DURATION

    scenario, note = _arm_scenario(args, scenario)
    duration = DURATION if getattr(args, "duration", None) is None else args.duration
    if not (isinstance(duration, (int, float)) and DURATION * 0.5 < duration <= 10.0):
        raise ValueError(f"--duration must be in ({DURATION * 0.5}, 10] s, got {duration!r}")
    steps = _check_list(
        "--steps",
        getattr(args, "steps", None),
        lambda h: isinstance(h, (int, float)) and 1e-4 <= h <= 0.02,
    )
    seeds = _check_list(
        "--seeds",
        getattr(args, "seeds", None),
        lambda s: isinstance(s, int) and not isinstance(s, bool) and s >= 0,
    )
    plot = getattr(args, "plot", None)
    if plot:
        from precise_insert.checks import output_file

        output_file("--plot", plot)  # before the run, not after it
    from precise_insert.cli import with_progress

    runs, first_log = [], None
    cases = [(h, s) for h in steps or [None] for s in seeds or [scenario.seed]]
    for step, seed in with_progress(args, cases, desc="bench estimator", unit="run"):
        sc = copy.deepcopy(scenario)
        sc.seed = seed
        if step is not None:
            sc.time_step = sc.control_period = float(step)
        run_result, log = _one_run(sc.validate(), duration)
        runs.append(run_result)
        first_log = first_log or log
    by_step: dict = {}
    for r in runs:
        entry = by_step.setdefault(str(r["time_step_s"]), {"seeds": [], "met_on": []})
        entry["seeds"].append(r["seed"])
        if r["criterion"]["met"]:
            entry["met_on"].append(r["seed"])
    for entry in by_step.values():
        entry["met"] = entry["seeds"] == entry["met_on"]
    result = {
        "scenario_used": scenario.name,
        **{k: v for k, v in runs[0].items() if k != "criterion"},
        "criterion": runs[0]["criterion"],
        "runs": runs,
        "criterion_by_step": by_step,
    }
    if note:
        result["note"] = note
    if plot:
        write_plot(first_log, Path(plot))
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
    """The result as tables: the first run by phase, then every run's criterion."""
    lines = [
        f"estimator benchmark on {result['scenario_used']} (seed {result['seed']}, "
        f"plant step {1e3 * result['time_step_s']:g} ms, control period "
        f"{1e3 * result['control_period_s']:g} ms)",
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
    lines.append(
        f"{'step ms':>8}{'seed':>6}{'ins. RMS N':>12}{'5 % lim. N':>12}{'lag ms':>8}"
        f"{'bias N':>8}{'ratio':>8}  criterion"
    )
    for r in result.get("runs", []):
        c = r["criterion"]
        lag = "-" if c["lag_s"] is None else f"{1e3 * c['lag_s']:.0f}"
        verdict = "met" if c["met"] else "missed: " + ", ".join(c["failed"])
        lines.append(
            f"{1e3 * r['time_step_s']:>8g}{r['seed']:>6}{c['insertion_rms_N']:>12.3f}"
            f"{c['insertion_rms_limit_N']:>12.3f}{lag:>8}{c['bias_N']:>8.3f}"
            f"{c['whole_run_ratio']:>8.3f}  {verdict}"
        )
    if "note" in result:
        lines.append(result["note"])
    return "\n".join(lines)
