"""Probe: one s001 learner trial (seed 0 unless --seed=N, the full budget's 1600 steps) on the header.

Usage: train_probe.py [--preset-depth] [--train-tier] [--step-limit-failure] [--seed=N] ALGO DX,DY,DZ OUT DEMOS [LEARNER_JSON]: the residual
bound in m, the demonstrations' demos.npz, NAF's config overrides; prints one JSON line.
``--preset-depth`` drops the fast variant's standoff and depth (pin_header's own 0.2 mm and
1.0 mm; docs/experiments/s001_depth, with the demonstrations its probe.py records);
``--train-tier`` trains on pin_header's train tier (``fidelity=train``; ``precise-insert bench
transfer --run OUT`` then evaluates the policy on both tiers); ``--step-limit-failure`` makes
k_max a failure (``termination.step_limit_failure``, seed 001's k > k_max)."""
import json
import sys
import time
from pathlib import Path

from precise_insert.experiments import s001
from precise_insert.experiments.trials import train_residual

FLAGS = ("--preset-depth", "--train-tier", "--step-limit-failure")
seed = next((int(a.split("=")[1]) for a in sys.argv[1:] if a.startswith("--seed=")), 0)
args = [a for a in sys.argv[1:] if a not in FLAGS and not a.startswith("--seed=")]
overrides = s001.HEADER if "--preset-depth" in sys.argv else s001.HEADER_FAST
overrides = [*overrides, "fidelity=train"] if "--train-tier" in sys.argv else list(overrides)
algo, limit, out = args[0], [float(v) for v in args[1].split(",")], args[2]
demos = args[3]
learner = json.loads(args[4]) if len(args) > 4 else None
t = time.time()
r = train_residual(out_dir=Path(out), seed=seed, algorithm=algo, base="gmr",
                   demos=demos,
                   scenario="pin_header", overrides=overrides, steps=1600, max_steps=s001.K_MAX,
                   eval_episodes=6, loop=s001.LOOP, learner=learner, reward=s001.REWARD,
                   radial_force_limit=s001.RADIAL_STOP, residual_limit=limit,
                   failure_remaining_step_reward=s001.FAILURE_PRICE,
                   step_limit_failure="--step-limit-failure" in sys.argv)
ev = json.load(open(Path(out) / "eval_final.json"))
print(json.dumps({"algo": algo, "seed": seed, "limit": limit, "learner": learner, "episodes": r["episodes"],
                  "eval": ev["summary"],
                  "ends": [(e["success"], e["steps"], e["end_reason"],
                            round(e["max_radial_force"] * 1e3, 1)) for e in ev["episodes"]],
                  "wall_s": round(time.time() - t)}))
