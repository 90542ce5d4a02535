"""CPU time of two StageStepDemonstrator episodes on s001's four-pin header (seed 100), with extra
--set assignments from argv: the probe behind BENCHMARKS.md "pin_header: where a four-pin
step goes". Run: python docs/benchmarks/pin_header_step_cost.py [key=value ...]"""
import sys, time
from precise_insert import demos as d
from precise_insert.experiments import s001
extra = sys.argv[1:]
env = d.make_demo_env(d.CONTINUOUS_ENV_ID, scenario="pin_header",
                      scenario_overrides=[*s001.HEADER_FAST, *extra], max_episode_steps=s001.K_MAX)
t0 = time.process_time()
rec = d.record_demonstrations(env, d.StageStepDemonstrator(), episodes=2, seed=100)
cpu = time.process_time() - t0
steps = int(sum(rec.episode_lengths)) if hasattr(rec, "episode_lengths") else None
print("extra", extra, "cpu", round(cpu, 2), "success", rec.episode_success, "peaks mN", (1e3*rec.radial_force_max()).round(1), "steps", steps)
