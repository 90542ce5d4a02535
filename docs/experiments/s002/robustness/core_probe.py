"""Where the foam part sits laterally in the frame: does the 10 mm core enter the wall?

python core_probe.py KIND EPISODES OUT.json, KIND = policy (the stored rrtd3_decay
seed 3 on s002.FOAM, seeds eval_seed(3, j)), policy_base (it on the base task),
ic (IC alone on s002.FOAM_TASK without decay, seeds eval_seed(0, j)) or ic_base
(IC alone on s002.PAPER_TASK without decay); an optional 4th argument MODULUS
(Pa, foam kinds) sets contact.peg_hydroelastic_modulus after s002.FOAM. The
same rollout as the trials; the policy is wrapped to read p_HE (E in the hole
frame H, m) before every action and once after the episode. Per episode: the largest lateral offset
max(|x|, |y|) of E from the hole axis while the tip is deeper than the frame's
10 mm chamfer (the straight walls, opening half width 11.5 mm): the rigid 10 mm
core would touch the wall beyond 1.5 mm, and the 5 mm foam layer on the tight
side would be compressed by 3.5 mm + offset (more than 5 mm is past the foam).
"""

import json
import sys
from pathlib import Path

import numpy as np
import torch

from precise_insert.envs import make_env
from precise_insert.experiments import s002
from precise_insert.experiments.s002_robustness import load_run
from precise_insert.learning.core import eval_seed
from precise_insert.learning.rollout import ConstantPolicy, LearnerPolicy, rollout

RUN = Path("/work/runs30/s002_paper/runs/rrtd3_decay/seed3")
CHAMFER = 0.01  # m, hole.chamfer of s002.PAPER_TASK


class Recording:
    """``policy`` that records p_HE (m) of ``env`` before each action."""

    def __init__(self, policy, env) -> None:
        self.policy, self.env, self.p = policy, env, []

    def reset(self, info):
        self.p = []
        return self.policy.reset(info)

    def act(self, obs, info):
        self.p.append(self.env.unwrapped.sim.X_HE().translation().copy())
        return self.policy.act(obs, info)


torch.set_num_threads(1)  # as the trials
kind, n, out = sys.argv[1], int(sys.argv[2]), Path(sys.argv[3])
extra = [f"contact.peg_hydroelastic_modulus={float(sys.argv[4]):g}"] if len(sys.argv) > 4 else []
if kind in ("policy", "policy_base"):
    run, _ = load_run(run_dir=RUN, overrides=[*s002.FOAM, *extra] if kind == "policy" else [])
    env, seed = run.env, 3
    policy = LearnerPolicy(run.learner, base_in_obs=run.loop.base_in_obs,
                           residual_add=run.loop.residual_add)
elif kind in ("ic", "ic_base"):
    task = s002.FOAM_TASK if kind == "ic" else s002.PAPER_TASK
    env = make_env("precise_insert/Insertion-v0",
                   s002.paper_env_config([*task, s002.NO_DECAY, *extra]))
    seed, policy = 0, ConstantPolicy(np.zeros(3, np.float32))
else:
    raise SystemExit(f"unknown kind {kind!r}")
rec = Recording(policy, env)
rows = []
for j in range(n):
    row = rollout(env, rec, seed=eval_seed(seed, j))
    p = np.array([*rec.p, env.unwrapped.sim.X_HE().translation()])
    deep = p[-p[:, 2] > CHAMFER]
    lateral = np.max(np.abs(deep[:, :2]), axis=1) if len(deep) else np.array([np.nan])
    rows.append({"seed": row["seed"], "success": row["success"], "steps": row["steps"],
                 "end_reason": row["end_reason"], "final_depth_m": float(-p[-1, 2]),
                 "final_lateral_m": [float(v) for v in p[-1, :2]],
                 "max_lateral_below_chamfer_m": float(np.nanmax(lateral))})
    print(json.dumps(rows[-1]), flush=True)
env.close()
out.write_text(json.dumps(rows, indent=1))
