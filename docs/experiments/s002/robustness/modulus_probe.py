"""Impedance control alone (zero residual, no decay) on the foam part, goal noise 0.

python modulus_probe.py OUT EPISODES MODULUS [MODULUS ...]: for each Drake
modulus (Pa) the lined-up part (goal noise 0) on the core's evaluation seeds
eval_seed(0, j) (those of s002.ic_trial), through the one rollout; writes
OUT/modulus_probe.json with steps, end reason, max contact force (N) and the
final depth (m, info["depth"]) per episode.
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

from precise_insert.envs import make_env
from precise_insert.experiments import s002
from precise_insert.learning.core import eval_seed
from precise_insert.learning.rollout import ConstantPolicy, evaluate

out, episodes = Path(sys.argv[1]), int(sys.argv[2])
out.mkdir(parents=True, exist_ok=True)
results = {}


class Zero(ConstantPolicy):
    """The zero residual, recording info["depth"] (m) at each step."""

    def __init__(self, action, depths: list) -> None:
        super().__init__(action)
        self.depths = depths

    def act(self, obs, info):
        self.depths.append(float(info.get("depth", np.nan)))
        return super().act(obs, info)


for modulus in [float(m) for m in sys.argv[3:]]:
    overrides = [*s002.FOAM_TASK, s002.NO_DECAY, f"contact.peg_hydroelastic_modulus={modulus:g}"]
    env = make_env("precise_insert/Insertion-v0",
                   s002.paper_env_config(overrides, env={"goal_noise_std": [0.0, 0.0, 0.0]}))
    depths = []
    t0 = time.time()
    try:
        r = evaluate(env, Zero(np.zeros(3, np.float32), depths),
                     seeds=[eval_seed(0, j) for j in range(episodes)])
        rows = r["episodes"]
    except Exception as err:  # the simulator's failure is a result here
        rows = [{"error": repr(err)}]
    env.close()
    results[f"{modulus:g}"] = {"episodes": rows, "wall_s": time.time() - t0,
                               "max_depth_seen_m": float(np.nanmax(depths)) if depths else None}
    print(modulus, json.dumps(results[f"{modulus:g}"]), flush=True)
    (out / "modulus_probe.json").write_text(json.dumps(results, indent=1))
