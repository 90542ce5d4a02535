"""``precise-insert evaluate DIR --episodes N``: the trained policy on fixed evaluation seeds.

Loads DIR's ``final/`` weights (else its newest checkpoint), rebuilds the env
of DIR's ``run.json`` (or of the ``trial.json`` of an experiment's residual
trial, ``experiments.trials.train_residual``) and runs the deterministic policy on the seeds of the
run's evaluations: success rate, mean steps, max radial force and one row per
episode.
"""

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``evaluate``."""
    parser.add_argument("dir", metavar="DIR", help="run folder written by train")
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes")


def run(args: argparse.Namespace, scenario) -> dict:
    """Evaluate and return the summary with the per-episode table."""
    from precise_insert.learning.checkpoint import latest_checkpoint, load_learner
    from precise_insert.learning.core import evaluate_policy
    from precise_insert.learning.runs import build_run, read_spec

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    out = Path(args.dir)
    if not (out / "run.json").exists():
        from precise_insert.experiments.trials import evaluate_residual_folder, is_residual_folder

        if is_residual_folder(out):  # an experiment's residual trial (s001): trial.json
            return evaluate_residual_folder(out, episodes=args.episodes)
    if _algorithm_of(out).startswith("sb3-"):
        from precise_insert.learning.sb3_runner import evaluate_run

        result = evaluate_run(out, args.episodes, seed=args.seed or 0)
        return {"algorithm": _algorithm_of(out), **result}
    spec = read_spec(out)
    folder = out / "final" if (out / "final").is_dir() else latest_checkpoint(out)
    if folder is None:
        raise ValueError(f"{str(out)!r} holds no weights (no final/ and no checkpoint)")
    built = build_run(spec, with_buffer=False)
    state = load_learner(built.learner, folder)
    obs_shape = tuple(state["obs_shape"])
    result = evaluate_policy(built.env, built.learner, episodes=args.episodes, seed=spec.seed,
                             config=built.loop, radial_force=built.radial_force)
    result.update(algorithm=spec.algorithm, env_id=spec.env_id, scenario=spec.scenario,
                  weights=str(folder), obs_shape=list(obs_shape))
    return result


def _algorithm_of(out: Path) -> str:
    import json

    path = out / "run.json"
    if not path.exists():
        raise ValueError(f"{str(out)!r} holds no training run (no run.json)")
    return str(json.loads(path.read_text()).get("algorithm", ""))


def format_human(result: dict) -> str:
    """Summary line and the per-episode table."""
    if result["algorithm"].startswith("sb3-"):
        radius = ", ".join(f"{k} {v['success_rate']:.2f}"
                           for k, v in result["success_by_radius"].items())
        return (f"{result['algorithm']}: success rate {result['success_rate']:.2f}, mean skills "
                f"{result['mean_skills_used']:.2f}; by hole radius: {radius}")
    lines = [
        f"{result['algorithm']} on {result['env_id']} {result['scenario']}: success rate "
        f"{result['success_rate']:.2f}, mean steps {result['mean_steps']:.1f}, mean return "
        f"{result['mean_return']:.4g}, max radial force {result['max_radial_force']:.4g} N",
        f"{'seed':>12} {'return':>10} {'steps':>6} {'success':>8} {'F_r max/N':>10}  end",
    ]
    for r in result["episodes"]:
        lines.append(
            f"{r['seed']:>12} {r['return']:>10.4g} {r['steps']:>6} {str(r['success']):>8} "
            f"{r['max_radial_force']:>10.4g}  {r['end_reason']}"
        )
    return "\n".join(lines)
