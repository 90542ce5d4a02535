"""``precise-insert evaluate DIR --episodes N``: the trained policy on fixed evaluation seeds.

Loads DIR's ``final/`` weights (else its newest checkpoint), rebuilds the env
of DIR's ``run.json`` (or of the ``trial.json`` of an experiment's residual
trial, ``experiments.trials.train_residual``) and runs the deterministic policy on the seeds of the
run's evaluations: success rate, mean steps, max radial force (N) and one row per
episode, in one format for every learner (the SB3 ones add the success rate
by hole radius). A tqdm bar on stderr counts the episodes (off with
``--json`` or ``--quiet``); a missing value prints as ``—``.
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

        result = evaluate_run(out, args.episodes, seed=args.seed or 0, progress=_progress(args))
        return {"algorithm": _algorithm_of(out), **result}
    spec = read_spec(out)
    folder = out / "final" if (out / "final").is_dir() else latest_checkpoint(out)
    if folder is None:
        raise ValueError(f"{str(out)!r} holds no weights (no final/ and no checkpoint)")
    built = build_run(spec, with_buffer=False)
    state = load_learner(built.learner, folder)
    obs_shape = tuple(state["obs_shape"])
    result = evaluate_policy(built.env, built.learner, episodes=args.episodes, seed=spec.seed,
                             config=built.loop, radial_force=built.radial_force,
                             progress=_progress(args))
    result.update(algorithm=spec.algorithm, env_id=spec.env_id, scenario=spec.scenario,
                  weights=str(folder), obs_shape=list(obs_shape))
    return result


def _algorithm_of(out: Path) -> str:
    import json

    path = out / "run.json"
    if not path.exists():
        raise ValueError(f"{str(out)!r} holds no training run (no run.json)")
    return str(json.loads(path.read_text()).get("algorithm", ""))


def _num(value, fmt: str = ".4g", width: int = 0) -> str:
    """``value`` formatted, or ``—`` when it is missing (None or NaN)."""
    import math

    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return f"{'—':>{width}}"
    return f"{value:>{width}{fmt}}"


def format_human(result: dict) -> str:
    """Summary line and the per-episode table (the same columns for every learner)."""
    sb3 = result["algorithm"].startswith("sb3-")
    if sb3:
        where = "precise_insert/Skill-v0"
        episodes = [
            {"seed": r["seed"], "return": r["episode_return"], "steps": r["episode_length"],
             "success": r["success"], "max_radial_force": r.get("max_radial_force_N"),
             "end_reason": r.get("end_reason", "")}
            for r in result.get("table", [])
        ]
        steps = result.get("mean_episode_length")
        forces = [e["max_radial_force"] for e in episodes if e["max_radial_force"] is not None]
        f_max = max(forces) if forces else None
    else:
        where = result["env_id"] + (f" {result['scenario']}" if result.get("scenario") else "")
        episodes, steps, f_max = result["episodes"], result["mean_steps"], result[
            "max_radial_force"]
    head = (f"{result['algorithm']} on {where}: success rate {result['success_rate']:.2f}, "
            f"mean steps {_num(steps, '.1f')}, mean return {_num(result['mean_return'])}, "
            f"max radial force {_num(f_max)}{'' if _num(f_max) == '—' else ' N'}")
    if sb3:
        radius = ", ".join(f"{k} {v['success_rate']:.2f}"
                           for k, v in result["success_by_radius"].items())
        skills = _num(result["mean_skills_used"], ".2f")
        head += (f"\nmean skills used (successful episodes) {skills}"
                 f"; success rate by hole radius: {radius}")
    columns = f"{'seed':>12} {'return':>10} {'steps':>6} {'success':>8} {'F_r max/N':>10}  end"
    lines = [head, columns]
    for r in episodes:
        lines.append(
            f"{r['seed']:>12} {_num(r['return'], '.4g', 10)} {r['steps']:>6} "
            f"{str(r['success']):>8} {_num(r['max_radial_force'], '.4g', 10)}  {r['end_reason']}"
        )
    return "\n".join(lines)
