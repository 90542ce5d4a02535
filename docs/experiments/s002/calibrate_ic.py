"""Issue 30's calibration probe: IC + nominal alone (zero residual) on seed 002's task.

Usage (from the worktree root):
    PYTHONPATH=$PWD python docs/experiments/s002/calibrate_ic.py nodecay|decay N FIRST_SEED \
        [OVERRIDE ...]

Runs N episodes on reset seeds FIRST_SEED .. FIRST_SEED + N − 1 (the calibration used
50000–50149, never the experiment's evaluation seeds) with the paper's start (10 cm in front of
the assumed goal), T = 100 actions with λ per action, σ = 15 mm, and the frame_insert preset
plus OVERRIDEs (the candidate funnel and clip); prints one JSON line per episode (goal error in
mm, success, steps, end reason, peak contact force) and the success count.
"""
import json
import sys
import time

import numpy as np

from precise_insert.configs.envs import InsertionEnvConfig, TerminationConfig
from precise_insert.envs import make_env

decay = sys.argv[1] == "decay"
n, start, extra = int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
ov = ["controller.blend.horizon_steps=100"] + ([] if decay else ["controller.blend.decay=false"])
env = make_env("precise_insert/Insertion-v0", InsertionEnvConfig(
    base_policy="blend", scenario="frame_insert", scenario_overrides=ov + extra,
    start_above_goal=0.1, termination=TerminationConfig(workspace_radius=0.12,
                                                        workspace_height=0.2)))
wins, t0 = 0, time.time()
for i in range(n):
    obs, info = env.reset(seed=start + i)
    err = info["goal_assumed"] - env.unwrapped.p_goal
    done, k, fmax = False, 0, 0.0
    while not done:
        obs, r, term, trunc, inf = env.step(np.zeros(3, np.float32))
        done, k = term or trunc, k + 1
        fmax = max(fmax, inf.get("contact_force", 0.0))
    ok = bool(inf.get("is_success"))
    wins += ok
    print(json.dumps(dict(i=i, err=(err * 1e3).round(1).tolist(), ok=ok, steps=k,
                          depth=round(inf["depth"] * 1e3, 1),
                          end=inf.get("termination_reason", inf.get("truncation_reason")),
                          fmax=round(fmax, 1), t=round(time.time() - t0, 1))), flush=True)
print("WINS", wins, n, wins / n, "time", time.time() - t0)
