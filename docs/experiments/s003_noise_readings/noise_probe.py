"""Probe: scripted straight slide (ω=0, 10 mm/s) under each joint-noise reading."""
import json, sys, time
import numpy as np
from precise_insert.configs.envs import SkillEnvConfig
from precise_insert.envs.skill import SkillEnv

VARIANTS = {
    "none": dict(joint_offset_std=0.0, joint_noise_std=0.0),
    "offset": dict(joint_offset_std=0.02, joint_noise_std=0.0),
    "sample_impedance": dict(joint_offset_std=0.0, joint_noise_std=0.02, joint_noise_renewal="sample"),
    "control_impedance": dict(joint_offset_std=0.0, joint_noise_std=0.02, joint_noise_renewal="control"),
    "sample_skills": dict(joint_offset_std=0.0, joint_noise_std=0.02, joint_noise_loop="skills"),
    "skills_offset": dict(joint_offset_std=0.02, joint_noise_std=0.02, joint_noise_loop="skills"),
}
name, seeds = sys.argv[1], [int(s) for s in sys.argv[2].split(",")]
env = SkillEnv(SkillEnvConfig(action_set="slide2", max_skills=15, force_noise_std=0.2, **VARIANTS[name]))
for seed in seeds:
    t = time.process_time()
    obs, info = env.reset(seed=seed)
    row = dict(variant=name, seed=seed, approach=info["approach_outcome"],
               approach_max_force=round(info["approach_max_force"], 2), hole_r_mm=round(1e3*float(np.hypot(*info["hole_offset"])), 1))
    peaks, n, end, ok = [], 0, "", False
    if info["approach_outcome"] in ("done", "timeout"):
        while True:
            obs, r, term, trunc, inf = env.step(np.array([0.0, 1.0], np.float32)); n += 1
            peaks.append(inf.get("max_force", float("nan")))
            if term or trunc:
                end = inf.get("termination_reason") or inf.get("truncation_reason"); ok = bool(inf.get("is_success")); break
    row.update(skills=n, end=end, success=ok, slide_max_force=round(max(peaks), 2) if peaks else None,
               cpu_s=round(time.process_time() - t, 1))
    print(json.dumps(row), flush=True)
