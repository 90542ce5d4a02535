"""Probe: demonstrations and GMR alone on the header at the preset's own depth (0.2 mm standoff,
1.0 mm insertion) instead of the fast variant; k_max = 50, 30 mN stop.

Usage: probe.py OUT DEMO_MAX_STEPS (demonstrations from reset seed 100, GMR alone on learner
seed 0's 6 evaluation resets); prints the demonstrations' and GMR's summaries."""
import json
import sys
import time
from pathlib import Path

from precise_insert.experiments import s001
from precise_insert.experiments.trials import eval_gmr_alone, record_demos

out = Path(sys.argv[1])
out.mkdir(parents=True, exist_ok=True)
over = s001.HEADER
t = time.time()
d = record_demos(out_dir=out, seed=100, kind="continuous", scenario="pin_header",
                 overrides=over, episodes=4, max_steps=int(sys.argv[2]))
print(json.dumps({k: v for k, v in d.items() if k != "path"}, default=str), flush=True)
(out / "gmr").mkdir(exist_ok=True)
g = eval_gmr_alone(out_dir=out / "gmr", seed=0, demos=str(out / "demos.npz"),
                   scenario="pin_header", overrides=over, episodes=6, max_steps=s001.K_MAX,
                   radial_force_limit=s001.RADIAL_STOP)
print(json.dumps(g, default=str)[:1500])
print("wall", round(time.time() - t))
