"""Seed 002 with and without a failure price: the decay learners, and how their episodes end.

Usage::

    PYTHONPATH=. python docs/scripts/s002_failure_reward_check.py BEFORE AFTER \\
        [--set failure_reward=-100 ...] [--after-seeds 0,1] [--before-seeds 0] \\
        [--methods rtd3_decay,...]

BEFORE is an ``experiment s002 --paper-scale`` folder (trained with the default sparse
reward: a failure termination pays ``step_reward`` = −1); its final policies of
``--before-seeds`` are re-evaluated for their end reasons (the paper-scale run kept only the
success rate). AFTER receives new runs of the decay learners (TD3 and recurrent TD3 with decay,
``--after-seeds``, 3000 steps, 100 evaluation episodes) with the env settings of ``--set``
(``RunSpec.env``; JSON values; default ``failure_reward=-100``, e.g. also
``safety_stops="truncate"``). Prints one JSON line per run: success, mean steps, ends. Session 5
ran seeds 0, 1 at commit ``4bd6617`` (where −100 was the env's default, before ``RunSpec.env``
existed); session 6 reran seed 1 and ran seeds 2–4 at ``96465fc`` (``--failure-reward -100``,
the option this script had then).
"""

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

EPISODES = 100
METHODS = {"rtd3_decay": "td3", "rrtd3_decay": "td3-recurrent"}


def _after(out: str, key: str, seed: int, env: dict) -> dict:
    import torch

    from precise_insert.experiments import s002

    torch.set_num_threads(1)
    folder = Path(out) / key / f"seed{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    result = s002.learner_trial(out_dir=folder, seed=seed, algorithm=METHODS[key], decay=True,
                                steps=3000, eval_episodes=EPISODES, loop={},
                                env=env)
    return {"run": f"after/{key}/seed{seed}", "env": env, **result}


def _before(folder: str) -> dict:
    import torch

    from precise_insert.commands.evaluate import run
    from precise_insert.experiments.report import end_reason_counts

    torch.set_num_threads(1)
    result = run(argparse.Namespace(dir=folder, episodes=EPISODES, seed=None), None)
    return {"run": "before/" + "/".join(Path(folder).parts[-2:]),
            "success_rate": result["success_rate"], "mean_steps": result["mean_steps"],
            "end_reasons": end_reason_counts(result["episodes"])}


def _seeds(text: str) -> list[int]:
    return [int(s) for s in text.split(",") if s.strip()]


def _env_settings(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SystemExit(f"--set must be KEY=VALUE, got {item!r}")
        out[key] = json.loads(value)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--set", dest="env", action="append", default=[], metavar="KEY=JSON",
                        help="RunSpec.env setting of the AFTER runs (default failure_reward=-100)")
    parser.add_argument("--after-seeds", type=_seeds, default=[0, 1])
    parser.add_argument("--before-seeds", type=_seeds, default=[0])
    parser.add_argument("--methods", type=lambda t: t.split(","), default=list(METHODS))
    args = parser.parse_args(argv)
    unknown = sorted(set(args.methods) - set(METHODS))
    if unknown:
        parser.error(f"--methods: unknown {unknown}; choose from {sorted(METHODS)}")
    env = _env_settings(args.env or ["failure_reward=-100"])
    # seed-major: a run cut short leaves both learners with the same finished seeds
    jobs = [(_after, str(args.after), key, s, env)
            for s in args.after_seeds for key in args.methods]
    jobs += [(_before, str(args.before / "runs" / key / f"seed{s}"))
             for s in args.before_seeds for key in args.methods]
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(fn, *job) for fn, *job in jobs]
        for f in futures:
            print(json.dumps(f.result()), flush=True)


if __name__ == "__main__":
    main()
