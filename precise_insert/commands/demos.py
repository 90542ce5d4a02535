"""``precise-insert demos``: record scripted demonstrations, or summarise a file.

``demos record --scenario pin_header --episodes 4 --out FILE.npz [--env ID]``
runs the scripted force-guided demonstrator of the task
(:mod:`precise_insert.demos`) for seeded episodes (``--seed`` is the
first episode's seed) and writes the transitions atomically to FILE.npz.
``demos show --out FILE.npz`` loads (and so validates) a file and prints the
same summary. Recording shows a tqdm bar per episode on stderr (off with
``--json`` or ``--quiet``); forces are printed in N. The environment defaults
to the seed-000 discrete env for
``micro_peg`` and to the seed-001 continuous stage-step env otherwise; both
need a stage scenario. ``--set`` overrides reach the environment's scenario.
"""

import argparse
import time
from pathlib import Path

_ACTIONS = ("record", "show")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``demos``."""
    parser.add_argument("action", choices=_ACTIONS, help="record demonstrations or show a file")
    parser.add_argument("--out", metavar="FILE.npz", required=True, help="demonstration file")
    parser.add_argument("--episodes", type=int, default=4, help="episodes to record")
    parser.add_argument(
        "--env",
        metavar="ID",
        help="precise_insert/Insertion-v0 or precise_insert/DiscreteInsertion-v0 "
        "(default: discrete for micro_peg, else Insertion-v0)",
    )
    parser.add_argument(
        "--max-steps", type=int, help="policy steps before truncation (default: the env's)"
    )


def _env_id(requested: str | None, scenario_name: str) -> str:
    from precise_insert.demos import CONTINUOUS_ENV_ID, DISCRETE_ENV_ID

    if requested is None:
        return DISCRETE_ENV_ID if scenario_name == "micro_peg" else CONTINUOUS_ENV_ID
    full = requested if "/" in requested else f"precise_insert/{requested}"
    if full not in (CONTINUOUS_ENV_ID, DISCRETE_ENV_ID):
        raise ValueError(
            f"--env must be {CONTINUOUS_ENV_ID!r} or {DISCRETE_ENV_ID!r}, got {requested!r}"
        )
    return full


def _record(args: argparse.Namespace, scenario) -> dict:
    from precise_insert import demos

    if args.scenario_file:
        raise ValueError(
            "--scenario-file is not supported by demos record (environments take a preset "
            f"and --set overrides), got {args.scenario_file!r}"
        )
    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.max_steps is not None and args.max_steps < 1:
        raise ValueError(f"--max-steps must be >= 1, got {args.max_steps}")
    out = Path(args.out)
    if out.suffix != ".npz":
        raise ValueError(f"--out must end in .npz, got {args.out!r}")
    if not out.parent.is_dir():
        raise ValueError(f"--out: directory {str(out.parent)!r} does not exist")
    if scenario.robot.kind != "stage":
        raise ValueError(
            f"demos record needs a stage scenario (robot.kind 'stage'), got "
            f"{scenario.name!r} with robot.kind {scenario.robot.kind!r}"
        )
    env_id = _env_id(args.env, scenario.name)
    start = time.perf_counter()
    env = demos.make_demo_env(
        env_id,
        scenario=scenario.name,
        scenario_overrides=list(args.overrides),
        max_episode_steps=args.max_steps,
    )
    demonstrator = (
        demos.DiscreteDemonstrator()
        if env_id == demos.DISCRETE_ENV_ID
        else demos.StageStepDemonstrator()
    )
    from precise_insert.cli import progress_wrapper

    recorded = demos.record_demonstrations(
        env, demonstrator, episodes=args.episodes, seed=scenario.seed,
        progress=progress_wrapper(args, desc="recording", unit="episode"),
    )
    env.close()
    demos.save_demonstrations(recorded, out)
    result = recorded.summary()
    result.update(action="record", out=str(out), wall_time_s=time.perf_counter() - start)
    return result


def run(args: argparse.Namespace, scenario) -> dict:
    """Record (``record``) or load and summarise (``show``) a demonstration file."""
    if args.action == "record":
        return _record(args, scenario)
    from precise_insert.demos import load_demonstrations

    result = load_demonstrations(args.out).summary()
    result.update(action="show", out=str(args.out))
    return result


def format_human(result: dict) -> str:
    """A short summary of the demonstrations."""
    verb = "recorded" if result["action"] == "record" else "read"
    mean_ok = result["mean_steps_successful"]
    lines = [
        f"{verb} {result['episodes']} episode{'' if result['episodes'] == 1 else 's'} of "
        f"{result['scenario']} on {result['env_id']} "
        f"(seeds {result['seed']}..{result['seed'] + result['episodes'] - 1}): {result['out']}",
        f"  successes {result['successes']}/{result['episodes']}, mean steps "
        f"{result['mean_steps']:.1f}"
        + ("" if mean_ok is None else f" ({mean_ok:.1f} when inserted)"),
        f"  max radial force {result['max_radial_force_N']:.4g} N, "
        f"{result['transitions']} transitions",
    ]
    if "wall_time_s" in result:
        lines.append(f"  {result['wall_time_s']:.1f} s wall time")
    return "\n".join(lines)
