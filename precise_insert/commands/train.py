"""``precise-insert train ALGO --steps N --out DIR``: train a learner on the off-policy core.

ALGO is ``dqfd`` (seed 000, DiscreteInsertion-v0 on micro_peg), ``naf`` (seed
001, Insertion-v0 with the GMR base on pin_header), ``td3`` (Insertion-v0
residual), ``td3-recurrent`` (seed 002), ``ddpg`` or ``qg-ddpg`` (seed 004),
on the off-policy core with defaults in :mod:`precise_insert.learning.runs`;
``sb3-sac``, ``sb3-td3``, ``sb3-ppo`` (seed 003, stable-baselines3 unchanged on
Skill-v0 through :mod:`precise_insert.learning.sb3_runner`, same run folder
layout, checkpoints with the replay buffer); ``--set learner.KEY=VALUE``
(JSON value) overrides an algorithm setting, ``--set env.KEY=VALUE`` an env
config field of a precise_insert env (e.g. ``env.failure_reward=-100``; other
``--set`` items are scenario overrides); ``--env ID`` picks any gymnasium
id for toy runs (Pendulum-v1, CartPole-v1). The run folder gets ``run.json``
(the run's spec), ``progress.csv``, ``checkpoints/``
every ``--checkpoint-every`` steps (at the next episode end) and ``final/``. ``--resume`` continues
the newest checkpoint of DIR up to ``--steps`` steps in all; at most one
checkpoint interval (plus the episode it fell due in) is recomputed after a
crash.

Errors (exit 2, one line): unknown algorithm, DIR exists without
``--resume``, a checkpoint of another algorithm or observation size, a NaN
loss (training stops; the last checkpoint stays intact).
"""

import argparse
from pathlib import Path

from precise_insert.learning.sb3_config import ALGORITHMS as SB3_ALGORITHMS


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``train``."""
    from precise_insert.learning.runs import ALGORITHMS

    parser.add_argument("algo", metavar="ALGO", help=" | ".join((*ALGORITHMS, *SB3_ALGORITHMS)))
    parser.add_argument("--steps", type=int, required=True, help="env steps in all")
    parser.add_argument("--out", required=True, metavar="DIR", help="run folder (new)")
    parser.add_argument("--env", metavar="ID", default="", help="env id (default: per ALGO)")
    parser.add_argument("--checkpoint-every", type=int, default=0, metavar="N",
                        help="checkpoint at the first episode end after every N steps")
    parser.add_argument("--resume", action="store_true", help="continue DIR's newest checkpoint")
    parser.add_argument("--demos", default="", metavar="FILE.npz",
                        help="demonstrations (dqfd pretraining; naf GMR fit)")
    parser.add_argument("--gmr-policy", default="", metavar="FILE.npz", help="naf base policy")
    parser.add_argument("--max-episode-steps", type=int, default=0, metavar="N")
    parser.add_argument("--reward", default="", metavar="NAME",
                        help="env reward: sparse|pose|hierarchical|distance|log_ratio "
                        "(default: the algorithm's seed reward)")
    parser.add_argument("--learning-starts", type=int, metavar="N")
    parser.add_argument("--learning-starts-episodes", type=int, metavar="N",
                        help="finished episodes before the first update "
                        "(dqfd default: E_threshold = 20)")
    parser.add_argument("--pretrain-updates", type=int, metavar="N")
    parser.add_argument("--batch-size", type=int, metavar="N")
    parser.add_argument("--buffer-size", type=int, default=0, metavar="N")
    parser.add_argument("--eval-every", type=int, metavar="N")
    parser.add_argument("--progress-bar", action="store_true", help="tqdm bar (return, success)")
    parser.add_argument("--tensorboard", action="store_true",
                        help="also write TensorBoard scalars to DIR/tb (when installed)")
    parser.add_argument("--learner-set", dest="learner_set", action="append", default=[],
                        metavar="KEY=VALUE",
                        help="algorithm config field, JSON value, e.g. hidden=[64,64] (repeatable)")


def _key_values(items: list[str], option: str) -> dict:
    """``KEY=VALUE`` items as a dict; a value is JSON when it parses, else a string."""
    import json

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"{option} must be KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def _spec(args):
    from precise_insert.learning.runs import RunSpec

    if args.scenario_file:
        raise ValueError(
            f"--scenario-file is not supported by train (envs take a preset and --set), "
            f"got {args.scenario_file!r}"
        )
    scenario_sets = [o for o in args.overrides if not o.startswith(("learner.", "env."))]
    if args.env and not args.env.startswith("precise_insert/") and (
        args.scenario or scenario_sets
    ):
        raise ValueError(f"--scenario and --set do not apply to the gymnasium env {args.env!r}")

    loop = {}
    for name in ("learning_starts", "learning_starts_episodes", "pretrain_updates",
                 "batch_size", "eval_every"):
        if getattr(args, name) is not None:
            loop[name] = getattr(args, name)
    if args.checkpoint_every < 0:
        raise ValueError(f"--checkpoint-every must be >= 0, got {args.checkpoint_every}")
    loop["checkpoint_every"] = args.checkpoint_every
    loop["progress_bar"] = bool(args.progress_bar)
    loop["tensorboard"] = bool(args.tensorboard)
    learner_sets = [o[len("learner."):] for o in args.overrides if o.startswith("learner.")]
    env_sets = [o[len("env."):] for o in args.overrides if o.startswith("env.")]
    return RunSpec(
        algorithm=args.algo, env_id=args.env, scenario=args.scenario or "",
        overrides=scenario_sets, seed=args.seed or 0, demos=args.demos,
        gmr_policy=args.gmr_policy, max_episode_steps=args.max_episode_steps, loop=loop,
        reward=args.reward,
        buffer_size=args.buffer_size,
        learner=_key_values([*learner_sets, *args.learner_set], "--learner-set"),
        env=_key_values(env_sets, "--set env."),
    )


def run(args: argparse.Namespace, scenario) -> dict:
    """Train (or resume) and summarise the run."""
    from dataclasses import asdict

    from precise_insert.learning.checkpoint import load_checkpoint
    from precise_insert.learning.runs import build_run, read_spec, write_spec

    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    if args.algo in SB3_ALGORITHMS:
        return _run_sb3(args)
    out = Path(args.out)
    spec = _spec(args)  # validates ALGO first
    if args.resume:
        saved = read_spec(out)
        if saved.algorithm != spec.algorithm:
            raise ValueError(
                f"checkpoint in {str(out)!r} is of algorithm {saved.algorithm!r}, "
                f"not {spec.algorithm!r}"
            )
        if args.env or args.scenario or spec.overrides:  # explicit options win (and are checked)
            saved.env_id, saved.scenario = spec.env_id, spec.scenario
            saved.overrides = spec.overrides
        saved.loop.update({k: v for k, v in spec.loop.items() if k != "checkpoint_every"})
        saved.learner.update(spec.learner)
        saved.env.update(spec.env)
        saved = type(saved)(**asdict(saved))  # re-checks the merged settings
        if args.checkpoint_every:
            saved.loop["checkpoint_every"] = args.checkpoint_every
        spec = saved
    elif out.exists() and any(out.iterdir()):
        raise ValueError(f"output dir {str(out)!r} exists; pass --resume to continue it")
    else:
        out.mkdir(parents=True, exist_ok=True)
    built = build_run(spec)
    trainer = built.trainer(out)
    rows = load_checkpoint(trainer, out) if args.resume else None
    if not args.resume:
        write_spec(spec, out)
    counters = trainer.learn(args.steps, resumed_rows=rows)
    from precise_insert.learning.progress import read_progress

    progress = read_progress(out / "progress.csv")
    last = progress[-20:]
    returns = [float(r["return"]) for r in last]
    return {
        "algorithm": spec.algorithm,
        "env_id": spec.env_id,
        "scenario": spec.scenario,
        "seed": spec.seed,
        "out": str(out),
        "steps": counters.steps,
        "episodes": counters.episodes,
        "updates": counters.updates,
        "pretrain_updates": counters.pretrain_done,
        "mean_return_last_20": sum(returns) / len(returns) if returns else float("nan"),
        "success_rate": float(last[-1]["success_rate"]) if last else 0.0,
        "resumed": bool(args.resume),
    }


def _run_sb3(args: argparse.Namespace) -> dict:
    """Seed 003's SB3 learners on Skill-v0 (scenario options reach the env config)."""
    from precise_insert.learning.sb3_runner import RunSettings, train

    env_sets = [o for o in args.overrides if o.startswith("env.")]
    if (args.scenario_file or args.demos or args.gmr_policy or args.learner_set or args.reward
            or env_sets):
        raise ValueError(f"{args.algo} takes --scenario, --set and learner.KEY=VALUE only")
    if args.checkpoint_every < 0:
        raise ValueError(f"--checkpoint-every must be >= 0, got {args.checkpoint_every}")
    learner = [o for o in args.overrides if o.startswith("learner.")]
    scenario_sets = [o for o in args.overrides if not o.startswith("learner.")]
    env_config = None
    if not args.env or args.env == "precise_insert/Skill-v0":
        from precise_insert.configs.envs import SkillEnvConfig

        base = SkillEnvConfig()
        env_config = SkillEnvConfig(
            scenario=args.scenario or base.scenario,
            scenario_overrides=[*base.scenario_overrides, *scenario_sets],
        )
    elif args.scenario or scenario_sets:
        raise ValueError(f"--scenario and --set do not apply to the gymnasium env {args.env!r}")
    given = {"checkpoint_every": args.checkpoint_every or None, "eval_every": args.eval_every}
    settings = RunSettings(**{k: v for k, v in given.items() if v is not None})
    result = train(
        args.algo, out_dir=args.out, total_steps=args.steps, seed=args.seed,
        learner_overrides=learner, env_id=args.env or None,
        env_config=None if args.resume else env_config, settings=settings, resume=args.resume,
    )
    return {
        "algorithm": args.algo, "env_id": args.env or "precise_insert/Skill-v0",
        "scenario": args.scenario or "", "seed": args.seed or 0, "out": str(args.out),
        "steps": result["steps"], "episodes": result["episodes"], "updates": None,
        "evaluations": result["evaluations"], "resumed": bool(args.resume),
        "resume_exact": result.get("resume_exact"),
    }


def format_human(result: dict) -> str:
    """Two lines of summary."""
    if result["algorithm"] in SB3_ALGORITHMS:
        return (f"{result['algorithm']} on {result['env_id']} (seed {result['seed']}): "
                f"{result['steps']} steps, {result['episodes']} episodes -> {result['out']}")
    return (
        f"{result['algorithm']} on {result['env_id']} {result['scenario']} "
        f"(seed {result['seed']}): "
        f"{result['steps']} steps, {result['episodes']} episodes, {result['updates']} updates\n"
        f"  mean return (last 20 episodes) {result['mean_return_last_20']:.4g}, success rate "
        f"{result['success_rate']:.2f} -> {result['out']}"
    )
