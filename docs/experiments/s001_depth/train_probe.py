"""Probe: one s001 learner trial (seed 0, 1600 steps) on the header at the preset's own depth.

Usage: train_probe.py ALGO DX,DY,DZ OUT DEMOS [LEARNER_JSON] (the residual bound in m; the
demonstrations recorded by probe.py; NAF's config overrides); prints one JSON line."""
import json
import sys
import time
from pathlib import Path

from precise_insert.experiments import s001
from precise_insert.experiments.trials import train_residual

algo, limit, out = sys.argv[1], [float(v) for v in sys.argv[2].split(",")], sys.argv[3]
demos = sys.argv[4]
learner = json.loads(sys.argv[5]) if len(sys.argv) > 5 else None
t = time.time()
r = train_residual(out_dir=Path(out), seed=0, algorithm=algo, base="gmr",
                   demos=demos,
                   scenario="pin_header", overrides=[s001.HEADER[0], *s001.STAGE], steps=1600,
                   max_steps=s001.K_MAX,
                   eval_episodes=6, loop=s001.LOOP, learner=learner, reward=s001.REWARD,
                   radial_force_limit=s001.RADIAL_STOP, residual_limit=limit,
                   failure_remaining_step_reward=s001.FAILURE_PRICE)
ev = json.load(open(Path(out) / "eval_final.json"))
print(json.dumps({"algo": algo, "limit": limit, "learner": learner, "episodes": r["episodes"],
                  "eval": ev["summary"],
                  "ends": [(e["success"], e["steps"], e["end_reason"],
                            round(e["max_radial_force"] * 1e3, 1)) for e in ev["episodes"]],
                  "wall_s": round(time.time() - t)}))
