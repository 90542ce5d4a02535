"""Skill-v0's noise (seed 003): force noise, joint-position noise and offset, seeding."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform

from precise_insert.configs.controllers import SkillConfig
from precise_insert.configs.envs import SKILL_SCENARIO_OVERRIDES, SkillEnvConfig
from precise_insert.controllers.skills import SkillObservation, hole_found
from precise_insert.controllers.wiring import STATE_ERROR_INPUT
from precise_insert.envs.skill import SkillEnv

# 0.1 s skills: the approach ends in the air (5 mm standoff, 5 mm/s), so the true
# contact wrench is zero and every observed force is noise.
FAST = [*SKILL_SCENARIO_OVERRIDES, "controller.skills.timeout=0.1"]
QUIET = dict(force_noise_std=0.0, joint_noise_std=0.0, joint_offset_std=0.0)


def _env(**fields) -> SkillEnv:
    return SkillEnv(SkillEnvConfig(max_skills=2, scenario_overrides=FAST, **fields))


def _fz_samples(obs: np.ndarray, scale: float) -> np.ndarray:
    """F_z of the five lagged samples of a Skill-v0 observation, N."""
    return obs[4::5][:5] * scale


def test_defaults_are_the_papers_reading():
    cfg = SkillEnvConfig()
    assert cfg.force_noise_std == 0.2, "seed 003 §IV-A: N(0 N, 0.2² N²)"
    assert cfg.joint_offset_std == 0.02, "seed 003 §III-B: N(0 rad, 0.02² rad²), per episode"
    assert cfg.joint_noise_std == 0.0, "0.02 rad per sample trips the force limit"


@pytest.mark.parametrize("field", ["force_noise_std", "joint_noise_std", "joint_offset_std"])
@pytest.mark.parametrize(
    ("value", "error"),
    [(-0.1, ValueError), (math.nan, ValueError), ("0.2", TypeError), (True, TypeError)],
)
def test_bad_noise_fields_are_named(field, value, error):
    with pytest.raises(error, match=field):
        SkillEnvConfig(**{field: value}).validate()


def test_force_noise_has_the_configured_sigma_and_is_off_at_zero():
    env = _env(force_noise_std=0.2, joint_noise_std=0.0)
    scale = env.config.force_scale
    fz = np.concatenate([_fz_samples(env.reset(seed=s)[0], scale) for s in range(16)])
    assert np.all(env.sim.F_true()[3:] == 0.0), "the peg must hang in the air here"
    assert abs(fz.mean()) < 0.1, f"force noise mean {fz.mean()} N, want 0"
    assert 0.15 < fz.std() < 0.25, f"force noise σ {fz.std()} N over {fz.size} samples, want 0.2"
    quiet = _env(**QUIET)
    fz0 = np.concatenate([_fz_samples(quiet.reset(seed=s)[0], scale) for s in range(3)])
    assert np.all(fz0 == 0.0), f"noise off but F_z samples {fz0} N in the air"


def test_the_controller_receives_the_noisy_joint_positions():
    env = _env(force_noise_std=0.0, joint_noise_std=0.0, joint_offset_std=0.01)
    obs, _ = env.reset(seed=4)
    sim, h = env.sim, env.sim.handles
    q = h.plant.GetPositions(h.plant.GetMyContextFromRoot(sim.context), h.robot_instance)
    seen = sim.eval(sim.controller.GetInputPort("robot_state_measured"))
    err = env.joint_error
    assert np.linalg.norm(err) > 1e-3, f"no offset drawn: {err}"
    assert np.allclose(seen[: q.size], q + err, rtol=0, atol=1e-12), "controller's q is q + δq"
    # the observation's tip is the forward kinematics of q + δq (an independent context)
    ctx = h.plant.CreateDefaultContext()
    h.plant.SetPositions(ctx, h.robot_instance, q + err)
    p_fk = h.plant.CalcRelativeTransform(ctx, h.plant.world_frame(), h.frame_E).translation()
    p_obs = obs[5:8] * env.config.position_scale + env._p_ideal
    assert np.allclose(p_obs, p_fk, atol=1e-6), f"observed tip {p_obs} vs FK(q + δq) {p_fk}"
    miss = np.linalg.norm(p_fk - sim.X_WE().translation())
    assert miss > 1e-3, f"believed tip only {miss} m from the true one at δq = {err}"
    # the per-episode offset is constant within the episode
    env.step(np.zeros(2))
    assert np.array_equal(env.joint_error, err)


def test_joint_offset_and_noise_have_the_configured_sigma():
    env = _env(force_noise_std=0.0, joint_noise_std=0.0, joint_offset_std=0.02)
    offsets = np.array([(env.reset(seed=s), env.joint_error)[1] for s in range(12)])
    assert 0.015 < offsets.std() < 0.025, f"offset σ {offsets.std()} rad over {offsets.size}"
    noisy = _env(force_noise_std=0.0, joint_noise_std=0.02, joint_offset_std=0.0)
    noisy.reset(seed=1)
    a = noisy.joint_error
    noisy.step(np.zeros(2))
    b = noisy.joint_error
    assert not np.array_equal(a, b), "per-sample joint noise did not change over a skill"
    assert 0.005 < np.std(np.concatenate([a, b])) < 0.04


def test_same_seed_same_noise_other_seed_other_noise_same_hole():
    env = _env()
    runs = []
    for seed in (7, 7, 8):
        obs, info = env.reset(seed=seed)
        obs2 = env.step(np.array([0.3, 0.5]))[0]
        runs.append((np.concatenate([obs, obs2]), info["hole_offset"], env.joint_error))
    assert np.array_equal(runs[0][0], runs[1][0]), "same seed, different observations"
    assert np.array_equal(runs[0][2], runs[1][2]), "same seed, different joint noise"
    assert not np.array_equal(runs[0][2], runs[2][2]), "other seed, same joint noise"
    quiet = _env(**QUIET)
    _, info = quiet.reset(seed=7)
    assert np.array_equal(info["hole_offset"], runs[0][1]), "noise changed the hole draw"


def test_found_is_judged_on_the_true_pose():
    cfg = SkillConfig()
    p_WH = np.array([0.5, 0.0, 0.1])
    at_hole = RigidTransform(p_WH - [0.0, 0.0, 3e-3])  # 3 mm deep, centred
    away = RigidTransform(p_WH + [0.02, 0.0, 0.0])
    obs = SkillObservation(0.0, away, np.zeros(6), p_WH, p_WH, X_WE_true=at_hole)
    assert hole_found(obs, cfg), "the true tip is in the hole"
    obs = SkillObservation(0.0, at_hole, np.zeros(6), p_WH, p_WH, X_WE_true=away)
    assert not hole_found(obs, cfg), "only the believed tip is in the hole"
    assert hole_found(SkillObservation(0.0, at_hole, np.zeros(6), p_WH, p_WH), cfg)


def test_state_error_input_is_exported():
    env = _env(**QUIET)
    env.reset(seed=0)
    err = env.sim.eval(env.sim.inputs[STATE_ERROR_INPUT])
    assert np.all(np.asarray(err) == 0.0), f"noise off but state error {err}"


@pytest.mark.parametrize("field", ["joint_noise_renewal", "joint_noise_loop"])
def test_bad_joint_noise_choices_are_named(field):
    with pytest.raises(ValueError, match=field):
        SkillEnvConfig(**{field: "every_step"}).validate()


@pytest.mark.parametrize(("renewal", "draws_per_sample"), [("sample", 1), ("control", 2)])
def test_joint_noise_is_renewed_at_the_chosen_rate(monkeypatch, renewal, draws_per_sample):
    # the skills loop: in the impedance loop 0.02 rad trips the force limit within the skill
    env = _env(force_noise_std=0.0, joint_noise_std=0.02, joint_offset_std=0.0,
               joint_noise_renewal=renewal, joint_noise_loop="skills")
    assert env.scenario.control_period * 2 == pytest.approx(env.config.sample_period), (
        "this test assumes two controller updates per 10 ms sample")
    env.reset(seed=3)
    draws, samples = [], []
    original_draw, original_observe = env._draw_joint_error, env._observe
    monkeypatch.setattr(env, "_draw_joint_error", lambda: (draws.append(1), original_draw())[1])
    monkeypatch.setattr(env, "_observe", lambda: (samples.append(1), original_observe())[1])
    env.step(np.zeros(2))
    assert len(samples) > 5, f"only {len(samples)} samples in a 0.1 s skill"
    # one draw per sample (in _observe) or one per controller update (in _advance, with the
    # skill's first observation drawing none)
    want = draws_per_sample * (len(samples) - 1)
    assert len(draws) in (want, want + 1), (
        f"{renewal}: {len(draws)} draws over {len(samples)} samples, want ≈ {want}")


def test_skills_loop_keeps_the_noise_out_of_the_impedance_controller():
    env = _env(force_noise_std=0.0, joint_noise_std=0.02, joint_offset_std=0.01,
               joint_noise_loop="skills")
    obs, info = env.reset(seed=5)
    sim, h = env.sim, env.sim.handles
    q = h.plant.GetPositions(h.plant.GetMyContextFromRoot(sim.context), h.robot_instance)
    seen = np.asarray(sim.eval(sim.controller.GetInputPort("robot_state_measured")))[: q.size]
    offset = env._q_offset
    assert np.linalg.norm(offset) > 1e-3, "no per-episode offset drawn"
    assert np.allclose(seen, q + offset, rtol=0, atol=1e-12), "the controller gets q + offset"
    noise = env.joint_error - offset
    assert np.linalg.norm(noise) > 1e-3, f"no per-sample draw in the believed pose: {noise}"
    # the skills and the observation believe FK(q + offset + noise)
    ctx = h.plant.CreateDefaultContext()
    h.plant.SetPositions(ctx, h.robot_instance, q + env.joint_error)
    p_fk = h.plant.CalcRelativeTransform(ctx, h.plant.world_frame(), h.frame_E).translation()
    p_obs = obs[5:8] * env.config.position_scale + env._p_ideal
    assert np.allclose(p_obs, p_fk, atol=1e-6), f"observed tip {p_obs} vs FK {p_fk}"
    assert info["approach_max_force"] >= 0.0
    # the default reading feeds the impedance controller the noise as well
    imp = _env(force_noise_std=0.0, joint_noise_std=0.02, joint_offset_std=0.0)
    imp.reset(seed=5)
    qi = imp.sim.handles.plant.GetPositions(
        imp.sim.handles.plant.GetMyContextFromRoot(imp.sim.context), imp.sim.handles.robot_instance)
    seen = np.asarray(imp.sim.eval(imp.sim.controller.GetInputPort("robot_state_measured")))
    assert np.allclose(seen[: qi.size], qi + imp.joint_error, rtol=0, atol=1e-12)
