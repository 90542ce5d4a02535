"""Probe: does exploration noise alone (NAF's σ0 = 0.3 action units, no learning) keep GMR's
insertions on the four-pin header?

Usage: probe.py DX,DY,DZ SIGMA EPISODES SEED DEMOS (the residual bound in m, σ in action
units, the header run's demos.npz); prints one JSON line."""
import json
import sys
import time

import numpy as np

from precise_insert.envs import make_env
from precise_insert.experiments import s001
from precise_insert.experiments.trials import _fit_gmr, _scripted_episodes, residual_spec
from precise_insert.learning.demo_data import radial_force_fn
from precise_insert.learning.runs import env_config

limit = [float(v) for v in sys.argv[1].split(",")]
sigma = float(sys.argv[2])
episodes = int(sys.argv[3])
seed = int(sys.argv[4])
demos = sys.argv[5]
gmr = _fit_gmr(demos, seed)
spec = residual_spec("naf", "gmr", seed=seed, demos=demos, scenario="pin_header",
                     overrides=s001.HEADER_FAST, max_steps=s001.K_MAX,
                     radial_force_limit=s001.RADIAL_STOP, residual_limit=limit)
env = make_env(spec.env_id, env_config(spec), gmr_policy=gmr)
rng = np.random.default_rng(1000 + seed)

class Noise:
    def reset(self, info): pass
    def act(self, obs, info):
        return np.clip(rng.normal(0.0, sigma, env.action_space.shape), -1, 1).astype(np.float32)

t = time.time()
rows = _scripted_episodes(env, Noise(), seed=seed, episodes=episodes, radial=radial_force_fn(env))
ok = [r for r in rows if r.get("success")]
print(json.dumps({"limit": limit, "sigma": sigma, "episodes": episodes,
                  "success": len(ok),
                  "steps_ok": float(np.mean([r["steps"] for r in ok])) if ok else None,
                  "reasons": [r["end_reason"] for r in rows],
                  "wall_s": round(time.time() - t, 1)}))
