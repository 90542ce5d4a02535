"""Table of an interrupted ``experiment s004`` run: the finished trials only.

Usage: ``PYTHONPATH=. python docs/scripts/s004_partial_table.py DIR`` (the run's ``--out``).
Prints each random baseline's test time, then each finished grid setting's test-time curve
for DDPG and QG-DDPG and whether it beats every random baseline (seed 004 Fig. 4's rule).
"""

import json
import sys
from pathlib import Path

from precise_insert.experiments import s004


def main(out: Path) -> None:
    runs = out / "runs"
    results = {str(p.parent.relative_to(runs)): json.loads(p.read_text())
               for p in sorted(runs.glob("**/result.json"))}
    rand = s004.random_baselines(results)
    if not rand:
        raise SystemExit(f"{out}: no finished random baseline yet")
    bar = [r["test_time"] for r in rand.values()]
    for name, r in rand.items():
        print(f"{name:28s} test time {r['test_time']:6.1f}  ends {r['end_reasons']}")
    print(f"bar (fastest baseline): {min(bar):.1f} steps")
    for lr, it in s004.GRID:
        for algo in s004.ALGOS:
            r = results.get(f"{s004._name(algo, lr, it)}/seed0")
            if r is None:
                continue
            curve = " ".join(f"{p['test_time']:.0f}" for p in r["curve"])
            beats = s004.beats_every_baseline(r["test_time"], bar)
            print(f"{algo:8s} lr {lr:.0e} it {it:2d}: curve {curve:15s} final "
                  f"{r['test_time']:6.1f} beats random {beats}  ends {r['end_reasons']}")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
