"""Zero action on the session design's first offset: where in the slide does the force peak?"""
import json, sys
import numpy as np
from precise_insert.configs.envs import SkillEnvConfig
from precise_insert.envs.skill import SkillEnv
from precise_insert.experiments import s003
R = {"main": s003.NOISE_READINGS["per_sample"], "variant": s003.NOISE_READINGS["per_episode"],
     "none": dict(force_noise_std=0.2, joint_offset_std=0.0, joint_noise_std=0.0)}
opts = s003.evaluation_options(2)
for name in sys.argv[1].split(","):
    env = SkillEnv(SkillEnvConfig(action_set="slide2", max_skills=15, **R[name]))
    for i in [int(x) for x in sys.argv[2].split(",")]:
        forces = []
        orig = env._observe
        def obs_hook():
            o = orig(); forces.append((round(env.sim.time, 3), round(float(np.linalg.norm(env.sim.F_observed()[3:])), 1))); return o
        env._observe = obs_hook
        _, info = env.reset(seed=s003.FINAL_SEED + i, options=opts[i])
        t_reset = env.sim.time; forces.clear()
        _, _, term, trunc, inf = env.step(np.zeros(2, np.float32))
        peak = max(forces, key=lambda x: x[1]) if forces else None
        print(json.dumps({"reading": name, "episode": i, "approach": info["approach_outcome"],
                          "outcome": inf["skill_outcome"], "max_force": round(inf["max_force"], 1),
                          "peak_at_s_into_slide": None if peak is None else round(peak[0] - t_reset, 3),
                          "samples": len(forces), "first10": [f for _, f in forces[:10]]}), flush=True)
        env._observe = orig
