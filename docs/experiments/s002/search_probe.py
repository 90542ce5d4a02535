"""A scripted search residual (not a learner) on seed 002's task: can 100 actions find the hole?

Usage: PYTHONPATH=$PWD python docs/experiments/s002/search_probe.py N FIRST_SEED
(issue 30 ran N = 100 on the calibration reset seeds 50000–50099).

Resting on the frame's face (contact, depth < 1 mm, 3 steps), the part visits a square spiral
of lateral waypoints (12 mm pitch, 3 actions each) around where it landed, pushed down by
the nominal; once deeper than 1 mm the residual is zero (the funnel guides).
"""
import json
import sys

import numpy as np

from precise_insert.envs import make_env
from precise_insert.experiments import s002

n, first = int(sys.argv[1]), int(sys.argv[2])
env = make_env("precise_insert/Insertion-v0",
               s002.paper_env_config([*s002.PAPER_TASK, s002.NO_DECAY]))
u = env.unwrapped
limit = 0.01
d = 0.012
spiral = [(0, 0)]  # square rings of waypoints, in units of d
for ring in range(1, 4):
    spiral += [(ring, j) for j in range(-ring + 1, ring + 1)]
    spiral += [(i, ring) for i in range(ring - 1, -ring - 1, -1)]
    spiral += [(-ring, j) for j in range(ring - 1, -ring - 1, -1)]
    spiral += [(i, -ring) for i in range(-ring + 1, ring + 1)]
wins = 0
for i in range(n):
    _, info = env.reset(seed=first + i)
    err = info["goal_assumed"] - u.p_goal
    on_face, centre, k_search, done, steps = 0, None, 0, False, 0
    while not done:
        p = u.sim.X_WE().translation()
        depth = u.sim.depth()
        fz = abs(u.sim.F_true()[5])
        a = np.zeros(3)
        if centre is None:
            on_face = on_face + 1 if (fz > 3.0 and depth < 1e-3) else 0
            if on_face >= 3:
                centre = p[:2].copy()
        if centre is not None and depth < 1e-3:
            w = centre + d * np.array(spiral[min(k_search // 3, len(spiral) - 1)])
            k_search += 1
            base = info["base_action_si"][:2]
            a[:2] = np.clip((w - p[:2] - base) / limit, -1, 1)
        _, _, term, trunc, info = env.step(a.astype(np.float32))
        done, steps = term or trunc, steps + 1
    ok = bool(info.get("is_success"))
    wins += ok
    print(json.dumps(dict(i=i, err=(err * 1e3).round(1).tolist(), ok=ok, steps=steps,
                          end=info.get("termination_reason", info.get("truncation_reason")))),
          flush=True)
print("WINS", wins, n)
