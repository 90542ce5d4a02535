"""``precise-insert evaluate DIR --episodes N``: the trained policy on fixed evaluation seeds.

Reads any run folder (``run.json``, ``progress.csv``, ``checkpoints/``,
``final/``) the same way, :func:`precise_insert.learning.runs.load_trained`:
the learner's ``final/`` weights (else its newest checkpoint; the SB3 learners:
their newest checkpoint), the env of ``run.json``, and the run's own
evaluation seeds; then the one rollout
(:func:`precise_insert.learning.rollout.evaluate`) of the deterministic
policy: success rate, mean steps, max radial force (N) and one row per
episode, in one format for every learner (episodes on Skill-v0 add the
success rate by hole radius, seed 003's Table I). A tqdm bar on stderr counts
the episodes (off with ``--json`` or ``--quiet``); a missing value prints as ``—``.
"""

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``evaluate``."""
    parser.add_argument("dir", metavar="DIR", help="run folder written by train")
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes")


def _progress(args):
    from precise_insert.cli import progress_wrapper

    return progress_wrapper(args, desc="evaluating", unit="episode")


def run(args: argparse.Namespace, scenario) -> dict:
    """Evaluate and return the summary with the per-episode table."""
    import math

    from precise_insert.learning.rollout import evaluate
    from precise_insert.learning.runs import load_trained

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    trained = load_trained(Path(args.dir))
    try:
        result = evaluate(trained.env, trained.policy, seeds=trained.seeds(args.episodes),
                          radial_force=trained.radial_force, progress=_progress(args))
    finally:
        trained.env.close()
    rows = result["episodes"]
    if all("hole_radius_m" in r for r in rows):  # Skill-v0: seed 003's Table I
        from precise_insert.learning.sb3_evaluate import success_by_radius

        ok = [r["steps"] for r in rows if r["success"]]
        result["success_by_radius"] = success_by_radius(
            [r["hole_radius_m"] for r in rows], [r["success"] for r in rows])
        result["mean_skills_used"] = sum(ok) / len(ok) if ok else math.nan
    result.update(trained.info)
    return result


def _num(value, fmt: str = ".4g", width: int = 0) -> str:
    """``value`` formatted, or ``—`` when it is missing (None or NaN)."""
    import math

    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return f"{'—':>{width}}"
    return f"{value:>{width}{fmt}}"


def format_human(result: dict) -> str:
    """Summary line and the per-episode table (the same columns for every learner)."""
    where = result["env_id"] + (f" {result['scenario']}" if result.get("scenario") else "")
    f_max = result["max_radial_force"]
    head = (f"{result['algorithm']} on {where}: success rate {result['success_rate']:.2f}, "
            f"mean steps {_num(result['mean_steps'], '.1f')}, "
            f"mean return {_num(result['mean_return'])}, "
            f"max radial force {_num(f_max)}{'' if _num(f_max) == '—' else ' N'}")
    if "success_by_radius" in result:
        radius = ", ".join(f"{k} {v['success_rate']:.2f}"
                           for k, v in result["success_by_radius"].items())
        skills = _num(result["mean_skills_used"], ".2f")
        head += (f"\nmean skills used (successful episodes) {skills}"
                 f"; success rate by hole radius: {radius}")
    columns = f"{'seed':>12} {'return':>10} {'steps':>6} {'success':>8} {'F_r max/N':>10}  end"
    lines = [head, columns]
    for r in result["episodes"]:
        lines.append(
            f"{r['seed']:>12} {_num(r['return'], '.4g', 10)} {r['steps']:>6} "
            f"{str(r['success']):>8} {_num(r['max_radial_force'], '.4g', 10)}  {r['end_reason']}"
        )
    return "\n".join(lines)
