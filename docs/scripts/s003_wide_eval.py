"""Seed 003 on more hole offsets: a full run's final policies against the scripted slide.

Usage::

    PYTHONPATH=. python docs/scripts/s003_wide_eval.py RUN OUT [--per-stratum 20] \\
        [--methods td3_t1,straight]

RUN is an ``experiment s003`` folder. Each method in ``--methods`` (a learner's run folder
name under ``RUN/runs/``, or ``straight`` for the scripted slide) is rolled out on the same
``4 × --per-stratum`` stratified hole offsets with the same reset seeds (``s003.FINAL_SEED +
i``), one process per method, so the comparison is paired. Writes ``OUT/<method>.json`` (the
episode rows) and prints one JSON line per method (Table I bins, skills used) and, for two
methods, the paired counts (episodes only the first / only the second inserted) with the exact
two-sided McNemar p. The full run evaluates 2 offsets per stratum; this asks whether more
offsets separate a learner from the slide (session 7).
"""

import argparse
import json
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from scipy.stats import binomtest


def _rows(run: str, out: str, method: str, per_stratum: int) -> list[dict]:
    import torch

    from precise_insert.experiments import s003
    from precise_insert.learning.sb3_runner import evaluate_run

    torch.set_num_threads(1)
    if method == "straight":  # the full run's scripted trial, on more offsets
        folder = Path(out) / "straight"
        folder.mkdir(parents=True, exist_ok=True)
        s003.scripted_trial(out_dir=folder, seed=0, action_set="slide2",
                            max_skills=s003._FULL["max_skills"], per_stratum=per_stratum)
        return json.loads((folder / "final_episodes.json").read_text())
    options = s003.evaluation_options(per_stratum)
    folder = Path(run) / "runs" / method / "seed0"
    return evaluate_run(folder, len(options), s003.FINAL_SEED, reset_options=options)["table"]


def _paired(a: list[dict], b: list[dict]) -> dict:
    only_a = sum(x["success"] and not y["success"] for x, y in zip(a, b, strict=True))
    only_b = sum(y["success"] and not x["success"] for x, y in zip(a, b, strict=True))
    p = binomtest(only_a, only_a + only_b).pvalue if only_a + only_b else 1.0
    return {"only_first": only_a, "only_second": only_b, "mcnemar_exact_p": p}


def main(argv=None) -> None:
    from precise_insert.atomic import write_text_atomically
    from precise_insert.experiments.s003_table import pool_rows

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--per-stratum", type=int, default=20)
    parser.add_argument("--methods", type=lambda t: t.split(","), default=["td3_t1", "straight"])
    args = parser.parse_args(argv)
    if args.per_stratum < 1:
        raise SystemExit(f"--per-stratum must be >= 1, got {args.per_stratum}")
    args.out.mkdir(parents=True, exist_ok=True)
    results = {}
    with ProcessPoolExecutor(len(args.methods), mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(_rows, str(args.run), str(args.out), m, args.per_stratum): m
                   for m in args.methods}
        for future in as_completed(futures):  # each method's rows on disk as soon as it ends
            method, rows = futures[future], future.result()
            results[method] = rows
            write_text_atomically(args.out / f"{method}.json", json.dumps(rows, indent=1))
            pooled = pool_rows(rows)
            print(json.dumps({"method": method, "bins": pooled["bins"],
                              "mean_skills_used": pooled["mean_skills_used"],
                              "episodes": pooled["episodes"]}), flush=True)
    if len(args.methods) == 2:
        print(json.dumps({"paired": args.methods,
                          **_paired(*(results[m] for m in args.methods))}))


if __name__ == "__main__":
    main()
