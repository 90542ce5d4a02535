"""How deep the foam part sinks when it lands on the frame's flat face (IC alone, no decay).

python face_probe.py MODULUS [MODULUS ...]: goal noise 40 mm on x only (others
1e-9 m), evaluation seeds eval_seed(0, j), j < 3; prints per episode the goal
error x (m), the end reason and the largest and last info["depth"] (m).
"""

import json
import sys

import numpy as np

from precise_insert.envs import make_env
from precise_insert.experiments import s002
from precise_insert.learning.core import eval_seed
from precise_insert.learning.rollout import ConstantPolicy, rollout


class Zero(ConstantPolicy):
    """The zero residual, recording info["depth"] (m) at each step."""

    def __init__(self, action, depths: list) -> None:
        super().__init__(action)
        self.depths = depths

    def act(self, obs, info):
        self.depths.append(float(info.get("depth", np.nan)))
        return super().act(obs, info)


for modulus in [float(m) for m in sys.argv[1:]]:
    overrides = [*s002.FOAM_TASK, s002.NO_DECAY, f"contact.peg_hydroelastic_modulus={modulus:g}"]
    env = make_env("precise_insert/Insertion-v0",
                   s002.paper_env_config(overrides, env={"goal_noise_std": [0.04, 1e-9, 1e-9]}))
    for j in range(3):
        depths: list[float] = []
        row = rollout(env, Zero(np.zeros(3, np.float32), depths), seed=eval_seed(0, j))
        _, info = env.reset(seed=eval_seed(0, j))
        ex = float(info["goal_assumed"][0] - env.unwrapped.p_goal[0])
        print(json.dumps({"modulus": modulus, "error_x_m": ex, "end_reason": row["end_reason"],
                          "steps": row["steps"], "max_depth_m": max(depths),
                          "last_depth_m": depths[-1],
                          "max_contact_force": row["max_contact_force"]}), flush=True)
    env.close()
