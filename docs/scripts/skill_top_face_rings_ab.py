"""Interleaved A/B of Skill-v0 slide executions: plate top face as slivers (A) vs rings (B).

CPU time (time.process_time) of each env.step (one slide skill) only; resets excluded.
Same seeds and actions for both variants, alternating A/B order per repeat.
Usage: PYTHONPATH=. python docs/scripts/skill_top_face_rings_ab.py [repeats]
"""

import json
import sys
import time

import numpy as np

from precise_insert.configs.envs import SKILL_SCENARIO_OVERRIDES, SkillEnvConfig
from precise_insert.envs import ENV_IDS, make_env


def _env(rings: bool):
    overrides = [o for o in SKILL_SCENARIO_OVERRIDES if not o.startswith("hole.top_face_rings")]
    overrides.append(f"hole.top_face_rings={'true' if rings else 'false'}")
    return make_env(ENV_IDS[2], SkillEnvConfig(scenario_overrides=overrides))


def _slide(env, seed: int, action) -> tuple[float, float, dict]:
    env.reset(seed=seed)
    sim = env.unwrapped.sim
    t0, c0 = sim.time, time.process_time()
    _, reward, te, tr, info = env.step(action)
    cpu = time.process_time() - c0
    p = sim.X_WE().translation()
    outcome = {
        "skill_outcome": info["skill_outcome"],
        "reward": round(float(reward), 9),
        "d_xy_um": round(1e6 * info["d_xy"], 3),
        "max_radial_force_N": round(info["max_radial_force"], 3),
        "p_WE_end_um": [round(1e6 * x, 2) for x in p],
    }
    return cpu, sim.time - t0, outcome


def main(repeats: int = 3) -> dict:
    envs = {"slivers": _env(False), "rings": _env(True)}
    action = np.array([0.2, 0.5], np.float32)
    rows = {name: {"cpu": [], "sim": [], "outcomes": []} for name in envs}
    for rep in range(repeats):
        order = list(envs) if rep % 2 == 0 else list(envs)[::-1]
        for seed in (0, 1):
            for name in order:
                cpu, sim_t, outcome = _slide(envs[name], 100 * rep + seed, action)
                rows[name]["cpu"].append(cpu)
                rows[name]["sim"].append(sim_t)
                rows[name]["outcomes"].append(outcome)
    out = {}
    for name, r in rows.items():
        cpu, sim_t = np.array(r["cpu"]), np.array(r["sim"])
        out[name] = {
            "executions_per_cpu_s": float(len(cpu) / cpu.sum()),
            "cpu_s_per_sim_s": float(cpu.sum() / sim_t.sum()),
            "cpu_s_per_execution": [round(float(c), 3) for c in cpu],
            "outcomes": r["outcomes"],
        }
    pairs = np.array(rows["slivers"]["cpu"]) / np.array(rows["rings"]["cpu"])
    out["speedup_per_pair"] = [round(float(x), 3) for x in pairs]
    out["speedup_total"] = out["rings"]["executions_per_cpu_s"] / out["slivers"][
        "executions_per_cpu_s"
    ]
    out["outcomes_identical"] = rows["slivers"]["outcomes"] == rows["rings"]["outcomes"]
    return out


if __name__ == "__main__":
    print(json.dumps(main(int(sys.argv[1]) if len(sys.argv) > 1 else 3), indent=1))
