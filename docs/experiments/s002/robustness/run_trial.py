"""Run one robustness trial and write its result.json.

python run_trial.py KIND OUT [EPISODES [MODULUS]] (MODULUS, Pa: ic_foam only, a
sensitivity run with contact.peg_hydroelastic_modulus=MODULUS after s002.FOAM_TASK).

KIND: base (the stored best policy on the base task, today's code), foam (it on
s002.FOAM, no training), ic_foam (impedance control alone, s002.ic_trial on
s002.FOAM_TASK without decay). The run folder is RUN below.
"""

import json
import sys
import time
from pathlib import Path

import torch

from precise_insert.experiments import s002
from precise_insert.experiments.s002_robustness import robustness_trial

RUN = Path("/work/runs30/s002_paper/runs/rrtd3_decay/seed3")

torch.set_num_threads(1)  # as the stored learner trials (one torch thread)
kind, out = sys.argv[1], Path(sys.argv[2])
episodes = int(sys.argv[3]) if len(sys.argv) > 3 else 100
out.mkdir(parents=True, exist_ok=True)
t0 = time.time()
if kind == "base":
    result = robustness_trial(out_dir=out, seed=3, run_dir=RUN, overrides=[], episodes=episodes)
elif kind == "foam":
    result = robustness_trial(out_dir=out, seed=3, run_dir=RUN, overrides=list(s002.FOAM),
                              episodes=episodes)
elif kind == "ic_foam":
    extra = ([f"contact.peg_hydroelastic_modulus={float(sys.argv[4]):g}"]
             if len(sys.argv) > 4 else [])
    result = s002.ic_trial(out_dir=out, seed=0, episodes=episodes,
                           overrides=[*s002.FOAM_TASK, s002.NO_DECAY, *extra])
else:
    raise SystemExit(f"unknown kind {kind!r}")
result["wall_s"] = time.time() - t0
(out / "result.json").write_text(json.dumps(result, indent=1))
print(json.dumps(result))
