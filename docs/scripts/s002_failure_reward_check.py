"""Seed 002 before/after the failure reward: the decay learners, and how their episodes end.

Usage: ``PYTHONPATH=. python docs/scripts/s002_failure_reward_check.py BEFORE AFTER [SEEDS]``.
BEFORE is an ``experiment s002 --paper-scale`` folder trained with the old sparse reward (a
failure termination paid −1); its final policies are re-evaluated for their end reasons.
AFTER receives new runs of the two decay learners (TD3 and recurrent TD3 with decay, seeds
0..SEEDS−1, 3000 steps, 100 evaluation episodes) with the env's default reward. It was run at
commit ``4bd6617``, where that default charged a failure termination ``step_reward ×
max_episode_steps`` (−100); the default went back to ``step_reward`` after this check (it
lowered success), so reproduce the AFTER runs on that commit. Prints one JSON line per run:
success, mean steps, ends.
"""

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

EPISODES = 100
METHODS = {"rtd3_decay": "td3", "rrtd3_decay": "td3-recurrent"}


def _after(out: str, key: str, seed: int) -> dict:
    import torch

    from precise_insert.experiments import s002

    torch.set_num_threads(1)
    folder = Path(out) / key / f"seed{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    result = s002.learner_trial(out_dir=folder, seed=seed, algorithm=METHODS[key], decay=True,
                                steps=3000, eval_episodes=EPISODES, loop={})
    return {"run": f"after/{key}/seed{seed}", **result}


def _before(folder: str) -> dict:
    import torch

    from precise_insert.commands.evaluate import run
    from precise_insert.experiments.report import end_reason_counts

    torch.set_num_threads(1)
    result = run(argparse.Namespace(dir=folder, episodes=EPISODES, seed=None), None)
    return {"run": "before/" + "/".join(Path(folder).parts[-2:]),
            "success_rate": result["success_rate"], "mean_steps": result["mean_steps"],
            "end_reasons": end_reason_counts(result["episodes"])}


def main(before: Path, after: Path, seeds: int) -> None:
    jobs = [(_after, str(after), "rtd3_decay", s) for s in range(seeds)]
    jobs.append((_before, str(before / "runs" / "rtd3_decay" / "seed0")))
    jobs += [(_after, str(after), "rrtd3_decay", s) for s in range(seeds)]
    jobs.append((_before, str(before / "runs" / "rrtd3_decay" / "seed0")))
    with ProcessPoolExecutor(2, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(fn, *args) for fn, *args in jobs]
        for f in futures:
            print(json.dumps(f.result()), flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]) if len(sys.argv) > 3 else 2)
