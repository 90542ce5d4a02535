"""The transfer of an s004 learner trained on shaft_bearing's train tier: one
``s004.learner_trial`` at the paper's budget (40 training episodes <= 1000 steps, tests <= 200
steps) with ``train_overrides=["fidelity=train"]``; its result holds the test on the faithful
task (``test_time``, ``success_rate``, ``end_reasons``) and on the tier (``train_tier_test``).
The probe behind BENCHMARKS.md "shaft_bearing train tier".

Usage: python docs/benchmarks/shaft_bearing_transfer.py OUT ALGO CRITIC_LR ITERATIONS TESTS
[SEED]; prints one JSON line."""
import json
import sys
import time
from pathlib import Path

from precise_insert.experiments import s004

out, algo = Path(sys.argv[1]), sys.argv[2]
lr, it, tests = float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
seed = int(sys.argv[6]) if len(sys.argv) > 6 else 0
out.mkdir(parents=True, exist_ok=True)
p = s004._PAPER
t = time.time()
r = s004.learner_trial(out_dir=out, seed=seed, algorithm=algo, critic_lr=lr, gradient_steps=it,
                       train_episodes=p["train_episodes"], train_max_steps=p["train_max_steps"],
                       test_max_steps=p["test_max_steps"], test_episodes=tests,
                       buffer_size=s004.BIG_MEMORY, reward=s004.GRID_REWARD,
                       checkpoint_every=p["checkpoint_every"], train_overrides=["fidelity=train"])
keep = ("test_time", "success_rate", "end_reasons", "train_tier_test", "train_episodes",
        "train_steps")
print(json.dumps({"algo": algo, "lr": lr, "it": it, "seed": seed, "tests": tests,
                  **{k: r[k] for k in keep}, "wall_s": round(time.time() - t)}))
