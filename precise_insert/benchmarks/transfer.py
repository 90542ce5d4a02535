"""``precise-insert bench transfer --run DIR``: a policy trained on a train tier, on both tiers.

A preset's ``train`` tier (``--set fidelity=train``, :data:`precise_insert.scenarios.TRAIN_TIERS`)
is cheaper contact physics to train on; what users need to know is how much of
the trained policy survives on the faithful preset. This benchmark loads a run
folder trained on a train tier (``run.json`` with ``fidelity=train`` among its
overrides, :func:`precise_insert.learning.runs.load_trained`), and evaluates
its deterministic policy on the run's evaluation seeds twice through the one
rollout: on the tier it trained on and on the faithful preset (the same
overrides without ``fidelity=train``). It reports both success rates with
their Wilson 95 % intervals and the drop in points; the speed issue's target
is a drop of at most 10 points.

SCENARIO_OPTIONS is off: the scenario is the run's own.

JSON: ``{"run", "algorithm", "scenario", "episodes", "train_tier": {...},
"faithful": {...}, "drop_points", "target_drop_points", "target_met"}``, each
tier's entry ``{"overrides", "success_rate", "successes", "wilson95",
"mean_steps", "end_reasons", "mean_max_radial_force_N"}``.
"""

import argparse
import dataclasses
from pathlib import Path

import numpy as np

SCENARIO_OPTIONS = False
TRAIN_TIER = "fidelity=train"
TARGET_DROP_POINTS = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--run", metavar="DIR", required=True,
                        help="run folder trained with --set fidelity=train")
    parser.add_argument("--episodes", type=int, default=30,
                        help="evaluation episodes per tier, on the run's evaluation seeds")


def _tier(trained, overrides: list[str], episodes: int) -> dict:
    from precise_insert.experiments.report import end_reason_counts, success_interval
    from precise_insert.learning.rollout import evaluate

    result = evaluate(trained.env, trained.policy, seeds=trained.seeds(episodes),
                      radial_force=trained.radial_force)
    rows = result["episodes"]
    wins = int(sum(bool(r["success"]) for r in rows))
    # the peak radial force per episode: a cheaper contact tier can press softer (pin_header)
    # (NaN where the env reports none: the entry is then None)
    peaks = [float(r["max_radial_force"]) for r in rows if np.isfinite(r["max_radial_force"])]
    return {"overrides": overrides, "success_rate": result["success_rate"], "successes": wins,
            "wilson95": list(success_interval(wins, len(rows))),
            "mean_steps": result["mean_steps"], "end_reasons": end_reason_counts(rows),
            "mean_max_radial_force_N": float(np.mean(peaks)) if peaks else None}


def run(args: argparse.Namespace, scenario) -> dict:
    """Evaluate the run on its train tier and on the faithful preset (module docstring)."""
    from precise_insert.learning.runs import Trained, build_run, load_trained, read_spec

    if args.scenario or args.scenario_file or args.overrides or args.seed is not None:
        raise ValueError("bench transfer: --scenario, --scenario-file, --set and --seed do not "
                         "apply (the run's scenario and evaluation seeds are used)")
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    run_dir = Path(args.run)
    trained = load_trained(run_dir)  # names a folder without run.json or weights
    spec = read_spec(run_dir)
    if TRAIN_TIER not in spec.overrides:
        trained.env.close()
        raise ValueError(f"--run {str(run_dir)!r} was not trained on a train tier "
                         f"(no {TRAIN_TIER!r} in run.json's overrides {spec.overrides})")
    faithful = [o for o in spec.overrides if o != TRAIN_TIER]
    try:
        on_train = _tier(trained, list(spec.overrides), args.episodes)
    finally:
        trained.env.close()
    other = build_run(dataclasses.replace(spec, overrides=faithful), with_buffer=False)
    try:  # the same loaded policy and seeds, the faithful preset's env
        on_faithful = _tier(Trained(other.env, trained.policy, trained.seeds,
                                    other.radial_force, trained.info), faithful, args.episodes)
    finally:
        other.env.close()
    drop = 100.0 * (on_train["success_rate"] - on_faithful["success_rate"])
    return {"run": str(run_dir), "algorithm": spec.algorithm, "scenario": spec.scenario,
            "episodes": args.episodes, "train_tier": on_train, "faithful": on_faithful,
            "drop_points": drop, "target_drop_points": TARGET_DROP_POINTS,
            "target_met": bool(drop <= TARGET_DROP_POINTS)}


def _peak_text(peak_n: float | None) -> str:
    return "" if peak_n is None else f"mean peak radial force {1e3 * peak_n:.1f} mN, "


def format_human(result: dict) -> str:
    """The two tiers side by side and the drop."""
    lines = [f"transfer of {result['algorithm']} on {result['scenario']} "
             f"({result['episodes']} episodes per tier, the run's evaluation seeds)"]
    for name in ("train_tier", "faithful"):
        t = result[name]
        lo, hi = t["wilson95"]
        lines.append(f"{name:10s} {t['successes']:3d}/{result['episodes']} inserted "
                     f"({lo:.0f}-{hi:.0f} %), mean steps {t['mean_steps']:.1f}, "
                     f"{_peak_text(t['mean_max_radial_force_N'])}"
                     f"ends {t['end_reasons']}")
    verdict = "met" if result["target_met"] else "missed"
    lines.append(f"drop {result['drop_points']:.1f} points (target <= "
                 f"{result['target_drop_points']:g}: {verdict})")
    return "\n".join(lines)
