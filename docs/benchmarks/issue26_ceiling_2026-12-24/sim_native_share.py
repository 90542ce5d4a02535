"""Native share of `bench sim`'s trial per preset, cProfile: inside `Simulator.AdvanceTo` (what
the RTF times), Drake's own time over the call's whole time (Python systems called back included).

Run: PYTHONPATH=. python docs/benchmarks/issue26_ceiling_2026-12-24/sim_native_share.py [preset ...]
(default: round_peg_20um frame_insert peg_skill). Prints one JSON line per preset.
"""
import cProfile
import json
import pstats
import sys
import time

from precise_insert.benchmarks.sim import run_trial
from precise_insert.scenarios import make_scenario

for name in sys.argv[1:] or ["round_peg_20um", "frame_insert", "peg_skill"]:
    scenario = make_scenario(name)
    profile = cProfile.Profile()
    t0 = time.process_time()
    profile.enable()
    run_trial(scenario)
    profile.disable()
    cpu = time.process_time() - t0
    stats = pstats.Stats(profile).stats
    total = sum(entry[2] for entry in stats.values())
    advance = [entry for key, entry in stats.items() if "AdvanceTo" in key[2]]
    native = sum(entry[2] for entry in advance)  # own time
    inside = sum(entry[3] for entry in advance)  # cumulative: with the Python callbacks
    print(json.dumps({"preset": name, "cpu_s_profiled": round(cpu, 2),
                      "advance_share_of_trial": round(inside / total, 3),
                      "native_share": round(native / inside, 3),
                      "bound": round(inside / native, 2)}), flush=True)
