"""Believed-pose error of a 0.02 rad joint draw and the impedance wrench it commands."""
import numpy as np
from pydrake.math import RollPitchYaw
from precise_insert.configs.envs import SkillEnvConfig
from precise_insert.envs.skill import SkillEnv
env = SkillEnv(SkillEnvConfig(force_noise_std=0.0, joint_offset_std=0.0, joint_noise_std=0.0))
env.reset(seed=21)
h = env.sim.handles; plant = h.plant
q = plant.GetPositions(plant.GetMyContextFromRoot(env.sim.context), h.robot_instance)
ctx = plant.CreateDefaultContext()
X0 = env.sim.X_WE()
X0 = type(X0)(X0)
rng = np.random.default_rng(0)
K = env.scenario.controller.impedance.stiffness
kt, kr = K[3][3], K[0][0]
ep, er = [], []
for _ in range(2000):
    plant.SetPositions(ctx, h.robot_instance, q + rng.normal(0, 0.02, q.size))
    X = plant.CalcRelativeTransform(ctx, plant.world_frame(), h.frame_E)
    ep.append(X.translation() - X0.translation())
    er.append((X0.rotation().inverse() @ X.rotation()).ToAngleAxis().angle())
ep, er = np.array(ep), np.array(er)
r_peg = env.scenario.peg.radius
print(f"nq {q.size}; |dp| RMS {1e3*np.sqrt((ep**2).sum(1).mean()):.1f} mm (xy {1e3*np.sqrt((ep[:,:2]**2).sum(1).mean()):.1f}, z RMS {1e3*np.sqrt((ep[:,2]**2).mean()):.1f}); angle RMS {np.degrees(np.sqrt((er**2).mean())):.2f} deg")
print(f"impedance: translational {kt} N/m -> |F| RMS {kt*np.sqrt((ep**2).sum(1).mean()):.1f} N, F_z RMS {kt*np.sqrt((ep[:,2]**2).mean()):.1f} N; rotational {kr} N m/rad -> |tau| RMS {kr*np.sqrt((er**2).mean()):.2f} N m, /peg radius {r_peg*1e3:.1f} mm = {kr*np.sqrt((er**2).mean())/r_peg:.0f} N at the rim")
