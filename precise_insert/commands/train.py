"""``precise-insert train ALGO --steps N --out DIR``: train a learner on the off-policy core.

ALGO is ``dqfd`` (seed 000, DiscreteInsertion-v0 on micro_peg), ``naf`` (seed
001, Insertion-v0 with the GMR base on pin_header), ``td3`` (Insertion-v0
residual), ``td3-recurrent`` (seed 002), ``ddpg`` or ``qg-ddpg`` (seed 004),
on the off-policy core with defaults in :mod:`precise_insert.learning.runs`;
``sb3-sac``, ``sb3-td3``, ``sb3-ppo`` (seed 003, stable-baselines3 unchanged on
Skill-v0 through :mod:`precise_insert.learning.sb3_runner`: the run folder
described below, checkpoints with the replay buffer); every name comes from
:mod:`precise_insert.learning.registry`;
``--set learner.KEY=VALUE`` (JSON value) overrides an algorithm setting
(``--learner-set KEY=VALUE`` is the older spelling of the same), ``--set env.KEY=VALUE`` an env
config field of a precise_insert env (e.g. ``env.failure_reward=-100``; other
``--set`` items are scenario overrides); ``--env ID`` picks any gymnasium
id for toy runs (Pendulum-v1, CartPole-v1). Every learner's run folder gets
``run.json`` (the run's spec), ``progress.csv`` (the same columns for every
learner, :data:`precise_insert.learning.progress.COLUMNS`),
``checkpoints/step_N/`` every ``--checkpoint-every`` steps (at the next
episode end) and ``final/`` (the SB3 learners add ``evaluations.csv`` and
``evaluation_episodes.csv``). ``--resume`` continues
the newest checkpoint of DIR up to ``--steps`` steps in all; at most one
checkpoint interval (plus the episode it fell due in) is recomputed after a
crash. The two newest checkpoints are kept: when the newest is damaged (a
truncated ``learner.pt``, half a ``state.json``), ``--resume`` warns, naming
the file, and continues from the previous one.

Budgets: ``--steps N`` bounds the env steps. dqfd with ``--demos`` runs
``--pretrain-updates`` updates first, by default ``min(8000, N)`` (seed 000's
8000, cut to one update per budgeted step); sb3-ppo's rollout ``n_steps``
(2048) is clipped to ``N`` with a warning, and a ``learner.n_steps`` above
``N`` or an ``N`` that is not a multiple of the rollout is refused; sb3-sac and
sb3-td3 refuse ``N <= learning_starts`` (no update would run). Pretraining
and training show tqdm bars on stderr unless ``--json`` or ``--quiet``. A run
that fails before its first checkpoint leaves no ``--out`` folder behind.

Errors (exit 2, one line): unknown algorithm, DIR exists without
``--resume``, a checkpoint of another algorithm or observation size, every
checkpoint damaged (the file and what is wrong named), a NaN
loss (training stops; the last checkpoint stays intact).
"""

import argparse
import shutil
import sys
from pathlib import Path

DQFD_PRETRAIN_UPDATES = 8000  # seed 000's pretraining length; the CLI caps it at --steps
SB3_PPO_N_STEPS = 2048  # PpoConfig.n_steps (stable-baselines3's default rollout)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``train``."""
    from precise_insert.learning.registry import names

    for action in parser._actions:  # --set here also carries learner. and env. settings
        if action.dest == "overrides":
            action.help = ("learner.KEY=VALUE (algorithm setting, JSON value, e.g. "
                           "learner.hidden=[64,64]), env.KEY=VALUE (env config field) or "
                           "a scenario field (repeatable)")
    parser.add_argument("algo", metavar="ALGO", help=" | ".join(names()))
    parser.add_argument("--steps", type=int, required=True,
                        help="env steps in all (the budget: see --pretrain-updates)")
    parser.add_argument("--out", required=True, metavar="DIR", help="run folder (new)")
    parser.add_argument("--env", metavar="ID", default="", help="env id (default: per ALGO)")
    parser.add_argument("--checkpoint-every", type=int, default=0, metavar="N",
                        help="checkpoint at the first episode end after every N steps")
    parser.add_argument("--resume", action="store_true", help="continue DIR's newest checkpoint")
    parser.add_argument("--demos", default="", metavar="FILE.npz",
                        help="demonstrations (dqfd pretraining; naf GMR fit)")
    parser.add_argument("--gmr-policy", default="", metavar="FILE.npz", help="naf base policy")
    parser.add_argument("--max-episode-steps", type=int, default=0, metavar="N",
                        help="episode limit (default: 0 = the env's own)")
    parser.add_argument("--reward", default="", metavar="NAME",
                        help="env reward: sparse|pose|hierarchical|distance|log_ratio "
                        "(default: the algorithm's seed reward)")
    parser.add_argument("--learning-starts", type=int, metavar="N",
                        help="env steps before the first update (default: per ALGO, "
                        "e.g. 1000 for td3 on a gymnasium env)")
    parser.add_argument("--learning-starts-episodes", type=int, metavar="N",
                        help="finished episodes before the first update "
                        "(dqfd default: E_threshold = 20)")
    parser.add_argument("--pretrain-updates", type=int, metavar="N",
                        help=f"dqfd: updates on the demonstrations before any interaction "
                        f"(default: min({DQFD_PRETRAIN_UPDATES}, --steps) with --demos, else 0)")
    parser.add_argument("--batch-size", type=int, metavar="N",
                        help="mini-batch size (default: per ALGO, e.g. 64 dqfd/naf, 256 td3)")
    parser.add_argument("--buffer-size", type=int, default=0, metavar="N",
                        help="replay capacity (default: 0 = per ALGO)")
    parser.add_argument("--eval-every", type=int, metavar="N",
                        help="evaluate every N env steps (default: per ALGO; 0 = never)")
    parser.add_argument("--progress-bar", action="store_true",
                        help="kept for old scripts: the tqdm bars are on by default "
                        "(--quiet or --json turns them off)")
    parser.add_argument("--tensorboard", action="store_true",
                        help="also write TensorBoard scalars to DIR/tb (when installed)")
    parser.add_argument("--learner-set", dest="learner_set", action="append", default=[],
                        metavar="KEY=VALUE", help=argparse.SUPPRESS)  # old: --set learner.KEY


def _key_values(items: list[str], option: str) -> dict:
    """``KEY=VALUE`` items as a dict; a value is JSON when it parses, else a string.

    A value that starts as JSON does (``[``, ``{``, ``"``) but does not parse
    is refused, naming the key and the value (``hidden=[64`` is a typo, not
    the string "[64").
    """
    import json

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"{option} must be KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError as err:
            if value.lstrip().startswith(("[", "{", '"')):
                raise ValueError(
                    f"{option} {key!r}: {value!r} is not valid JSON "
                    f"({err.msg}, column {err.colno})"
                ) from None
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
    if args.algo == "dqfd" and args.demos and "pretrain_updates" not in loop and not args.resume:
        loop["pretrain_updates"] = min(DQFD_PRETRAIN_UPDATES, args.steps)
    loop["progress_bar"] = _bars(args)
    loop["tensorboard"] = bool(args.tensorboard)
    learner_sets = [o[len("learner."):] for o in args.overrides if o.startswith("learner.")]
    env_sets = [o[len("env."):] for o in args.overrides if o.startswith("env.")]
    return RunSpec(
        algorithm=args.algo, env_id=args.env, scenario=args.scenario or "",
        overrides=scenario_sets, seed=args.seed or 0, demos=args.demos,
        gmr_policy=args.gmr_policy, max_episode_steps=args.max_episode_steps, loop=loop,
        reward=args.reward,
        buffer_size=args.buffer_size,
        learner=_key_values([*learner_sets, *args.learner_set], "learner setting"),
        env=_key_values(env_sets, "env setting"),
    )


def _bars(args: argparse.Namespace) -> bool:
    from precise_insert.cli import progress_enabled

    return progress_enabled(args)


def _has_checkpoint(out: Path) -> bool:
    return any(p.is_file() for d in ("checkpoints", "final") for p in (out / d).rglob("*"))


def run(args: argparse.Namespace, scenario) -> dict:
    """Train (or resume) and summarise the run; a fresh run that fails before its
    first checkpoint removes what it wrote into ``--out`` (the folder too, if it made it)."""
    out = Path(args.out)
    existed = out.exists()
    was_empty = not existed or (out.is_dir() and not any(out.iterdir()))
    try:
        return _run(args, scenario)
    except BaseException:
        if was_empty and not args.resume and out.is_dir() and not _has_checkpoint(out):
            if existed:  # an empty folder the user made: leave it empty, as it was found
                for child in out.iterdir():
                    shutil.rmtree(child) if child.is_dir() else child.unlink()
            else:
                shutil.rmtree(out, ignore_errors=True)
        raise


def _run(args: argparse.Namespace, scenario) -> dict:
    from dataclasses import asdict

    from precise_insert.learning import registry
    from precise_insert.learning.checkpoint import load_checkpoint
    from precise_insert.learning.runs import build_run, read_spec, write_spec

    entry = registry.algorithm(args.algo)  # names every algorithm when unknown
    if args.steps < 1:
        raise ValueError(f"--steps must be >= 1, got {args.steps}")
    if entry.family == "sb3":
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
    trainer = built.trainer(out, overwrite=True)  # checked above: new, empty or --resume
    rows = load_checkpoint(trainer, out, warn=_warn) if args.resume else None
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
        "success_rate": float(last[-1]["success_rate"]) if last else float("nan"),
        "resumed": bool(args.resume),
    }


def _run_sb3(args: argparse.Namespace) -> dict:
    """Seed 003's SB3 learners on Skill-v0 (scenario options reach the env config)."""
    from precise_insert.learning.sb3_runner import RunSettings, train

    env_sets = [o for o in args.overrides if o.startswith("env.")]
    if args.scenario_file or args.demos or args.gmr_policy or args.reward or env_sets:
        raise ValueError(f"{args.algo} takes --scenario, --set and learner.KEY=VALUE only")
    if args.checkpoint_every < 0:
        raise ValueError(f"--checkpoint-every must be >= 0, got {args.checkpoint_every}")
    learner = [o for o in args.overrides if o.startswith("learner.")]
    learner += [f"learner.{o}" for o in args.learner_set]  # the older spelling
    if args.algo == "sb3-ppo" and not args.resume:
        learner = _ppo_rollout_within_budget(learner, args.steps)
    elif not args.resume:
        _off_policy_updates_within_budget(args.algo, learner, args.steps)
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
        warn=_warn,
    )
    return {
        "algorithm": args.algo, "env_id": args.env or "precise_insert/Skill-v0",
        "scenario": args.scenario or "", "seed": args.seed or 0, "out": str(args.out),
        "steps": result["steps"], "episodes": result["episodes"], "updates": None,
        "evaluations": result["evaluations"], "resumed": bool(args.resume),
        "resume_exact": result.get("resume_exact"),
    }


def _warn(message: str) -> None:
    """A one-line warning on stderr (a damaged checkpoint passed over on ``--resume``)."""
    print(f"precise-insert: warning: {message}", file=sys.stderr)


def _ppo_rollout_within_budget(learner: list[str], steps: int) -> list[str]:
    """PPO collects ``n_steps`` before it stops: clip the default rollout to
    ``--steps`` (warning on stderr) and refuse an explicit one above it."""
    given = _key_values([o[len("learner."):] for o in learner], "--set learner.")
    if steps < 2:
        raise ValueError(f"sb3-ppo needs --steps >= 2 (its smallest rollout), got {steps}")
    if "n_steps" in given:
        n = given["n_steps"]
        if isinstance(n, int) and not isinstance(n, bool) and n > steps:
            raise ValueError(
                f"learner.n_steps={n} exceeds --steps {steps}: sb3-ppo would run {n} steps "
                f"(one whole rollout); pass learner.n_steps <= {steps}"
            )
        if isinstance(n, int) and not isinstance(n, bool) and n >= 2:
            _whole_rollouts(n, steps, "learner.n_steps")
        return learner
    if steps >= SB3_PPO_N_STEPS:
        _whole_rollouts(SB3_PPO_N_STEPS, steps, "its default n_steps")
        return learner
    out = [*learner, f"learner.n_steps={steps}"]
    note = ""
    if "batch_size" not in given and steps < 64:
        out.append(f"learner.batch_size={steps}")
        note = f" and batch_size 64 to {steps}"
    print(f"precise-insert: warning: sb3-ppo's rollout n_steps {SB3_PPO_N_STEPS} clipped to "
          f"--steps {steps}{note} (set learner.n_steps to choose)", file=sys.stderr)
    return out


def _whole_rollouts(n_steps: int, steps: int, which: str) -> None:
    """PPO stops only after a whole rollout: refuse a --steps it would overrun."""
    if steps % n_steps:
        up = -(-steps // n_steps) * n_steps
        raise ValueError(
            f"--steps {steps} is not a multiple of sb3-ppo's rollout ({which} = {n_steps}): it "
            f"would run {up} steps; pass --steps {up - n_steps or n_steps} or {up}, or a "
            "learner.n_steps that divides --steps"
        )


def _off_policy_updates_within_budget(algo: str, learner: list[str], steps: int) -> None:
    """SAC/TD3 act at random for ``learning_starts`` steps: refuse a budget with no update."""
    from precise_insert.learning import registry

    config = registry.algorithm(algo).config
    if not hasattr(config, "learning_starts"):  # on-policy: no warm-up phase
        return
    given = _key_values([o[len("learner."):] for o in learner], "--set learner.")
    starts = given.get("learning_starts", config.learning_starts)
    if isinstance(starts, int) and not isinstance(starts, bool) and starts >= steps:
        raise ValueError(
            f"{algo}'s learning_starts {starts} >= --steps {steps}: the run would act at "
            f"random and never update; pass learner.learning_starts < {steps} or more --steps"
        )


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def format_human(result: dict) -> str:
    """Two lines of summary (scenario named only where there is one)."""
    where = result["env_id"] + (f" {result['scenario']}" if result.get("scenario") else "")
    episodes = result["episodes"]
    counts = (f"{_count(result['steps'], 'step')}, {_count(episodes, 'episode')}")
    if result.get("updates") is None:  # stable-baselines3 counts no updates for us
        return (f"{result['algorithm']} on {where} (seed {result['seed']}): "
                f"{counts} -> {result['out']}")
    head = (f"{result['algorithm']} on {where} (seed {result['seed']}): "
            f"{counts}, {_count(result['updates'], 'update')}")
    if result.get("pretrain_updates"):
        head += f" after {result['pretrain_updates']} pretraining updates"
    if not episodes:
        tail = "no episode finished (mean return and success rate: —)"
    else:
        n = min(20, episodes)
        tail = (f"mean return (last {n} episode{'s' if n > 1 else ''}) "
                f"{result['mean_return_last_20']:.4g}, success rate {result['success_rate']:.2f}")
    return f"{head}\n  {tail} -> {result['out']}"
