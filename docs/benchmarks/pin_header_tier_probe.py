"""GMR alone (s001's initial policy, zero residual) on the four-pin header at the preset's depth
with the 30 mN stop, with extra --set assignments: which pin_header train tier presses like the
faithful one. The probe behind BENCHMARKS.md "pin_header train tier".

Usage: python docs/benchmarks/pin_header_tier_probe.py OUT DEMOS EPISODES [key=value ...]
(DEMOS: a faithful demos.npz of s001's header, e.g. an s001 run's demos/pin_header/demos.npz;
learner seed 0's evaluation resets); prints one JSON line."""
import json
import sys
import time
from pathlib import Path

from precise_insert.experiments import s001
from precise_insert.experiments.trials import eval_gmr_alone

out, demos, episodes, extra = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4:]
out.mkdir(parents=True, exist_ok=True)
t = time.process_time()
g = eval_gmr_alone(out_dir=out, seed=0, demos=demos, scenario="pin_header",
                   overrides=[*s001.HEADER, *extra], episodes=episodes, max_steps=s001.K_MAX,
                   radial_force_limit=s001.RADIAL_STOP)
rows = json.loads((out / "eval_gmr_alone.json").read_text())["episodes"]
print(json.dumps({"extra": extra, "cpu_s": round(time.process_time() - t, 1),
                  "summary": g["summary"] if "summary" in g else g,
                  "ends": [(r["end_reason"], r["steps"], round(1e3 * r["max_radial_force"], 1))
                           for r in rows]}))
