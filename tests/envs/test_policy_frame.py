"""The hole frame H as the policy's frame (seed 002's hanging setup, issue 30 item 5).

Ground truth: rotation algebra for PolicyFrame and the clip of eq 8, the
station's own poses for the observation, and a physical outcome on the rotated
frame (impedance control alone inserts with the goal known).
"""

import math

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from precise_insert.controllers.blend import hole_axes, nominal_action
from precise_insert.envs import make_env
from precise_insert.envs.learned_controller import ResidualCommand
from precise_insert.envs.observation import PolicyFrame
from precise_insert.experiments import s002
from precise_insert.scenarios import apply_overrides, make_scenario

R_TILT = RotationMatrix(RollPitchYaw(0.0, -math.pi / 4, 0.0))  # s002.HANGING's R_WH


def test_identity_frame_passes_vectors_through_unchanged():
    frame = PolicyFrame(RotationMatrix())
    v = np.array([0.1, -2.0, 3.5])
    assert not frame.rotated
    assert np.array_equal(frame.to_H(v), v) and np.array_equal(frame.to_W(v), v)
    assert np.array_equal(frame.wrench_to_H(np.arange(6.0)), np.arange(6.0))


def test_rotated_frame_maps_w_vectors_into_h_axes():
    frame = PolicyFrame(R_TILT)
    z_H_in_W = R_TILT.matrix()[:, 2]  # H's axis in W: (−1/√2, 0, 1/√2)
    np.testing.assert_allclose(z_H_in_W, [-math.sqrt(0.5), 0.0, math.sqrt(0.5)], atol=1e-15)
    np.testing.assert_allclose(frame.to_H(z_H_in_W), [0.0, 0.0, 1.0], atol=1e-15)
    v = np.array([0.3, -0.2, 0.7])
    np.testing.assert_allclose(frame.to_W(frame.to_H(v)), v, atol=1e-15)
    F_W = np.concatenate([z_H_in_W * 2.0, z_H_in_W * -5.0])  # τ along +z_H, f along −z_H
    np.testing.assert_allclose(frame.wrench_to_H(F_W), [0, 0, 2.0, 0, 0, -5.0], atol=1e-14)


def test_policy_frame_rejects_a_bad_rotation():
    with pytest.raises(ValueError, match="R_WH"):
        PolicyFrame(np.full((3, 3), np.nan))
    with pytest.raises(ValueError, match="R_WH"):
        PolicyFrame(2.0 * np.eye(3))  # a scaling, not a rotation


def test_nominal_clip_acts_along_the_hole_axes():
    # A goal 50 mm along the tilted hole's axis and 1 mm sideways in H: eq 8
    # clips the approach to 20 mm and keeps the 1 mm, along H's axes.
    clip = np.array([0.003, 0.003, 0.02])
    R = R_TILT.matrix()
    p_t = np.array([0.4, 0.0, 0.3])
    goal = p_t + R @ np.array([0.001, 0.0, -0.05])
    step_H = R.T @ (nominal_action(p_t, goal, clip, hole_axes(R_TILT)) - p_t)
    np.testing.assert_allclose(step_H, [0.001, 0.0, -0.02], atol=1e-15)
    # W's axes would clip differently (the error is 35 mm on x and z each).
    step_W = nominal_action(p_t, goal, clip) - p_t
    assert not np.allclose(R.T @ step_W, step_H, atol=1e-4)
    assert hole_axes(RotationMatrix()) is None
    assert np.array_equal(nominal_action(p_t, goal, clip, hole_axes(RotationMatrix())),
                          nominal_action(p_t, goal, clip))


def test_residual_command_adds_the_residual_along_h():
    command = ResidualCommand(base="blend", size=3, period=0.065, R_WH=R_TILT)
    ctx = command.CreateDefaultContext()
    command.hold(ctx, p_t=[0.5, 0.0, 0.2], targets=np.zeros(6))
    command.GetInputPort("residual_commanded").FixValue(ctx, [0.0, 0.0, -0.01])
    out = command.GetOutputPort("residual_desired").Eval(ctx)
    np.testing.assert_allclose(out, np.array([0.5, 0.0, 0.2]) - 0.01 * R_TILT.matrix()[:, 2],
                               atol=1e-15)


@pytest.mark.parametrize("rpy, field", [([0.0, 1.0], "robot.hole_rpy"),
                                         ([0.0, math.nan, 0.0], "robot.hole_rpy[1]")])
def test_bad_hole_rpy_is_named(rpy, field):
    scenario = make_scenario("frame_insert")
    scenario.robot.hole_rpy = rpy
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        scenario.validate()


def test_stage_refuses_a_rotated_hole():
    with pytest.raises(ValueError, match=r"robot.hole_rpy must be \[0, 0, 0\] for the stage"):
        apply_overrides(make_scenario("micro_peg"), ["robot.hole_rpy=[0.1,0,0]"])


@pytest.fixture(scope="module")
def hanging_env():
    cfg = s002.paper_env_config(overrides=s002.HANGING_TASK)
    env = make_env("precise_insert/Insertion-v0", cfg)
    yield env
    env.close()


def test_hanging_observation_is_the_goal_error_in_h(hanging_env):
    u = hanging_env.unwrapped
    R_WH = u.sim.handles.X_WH.rotation()
    np.testing.assert_allclose(R_WH.matrix(), R_TILT.matrix(), atol=1e-15)
    assert u.policy_frame.rotated
    obs, info = hanging_env.reset(seed=7)
    names = list(u.observation_names)
    cfg = u.config.observation
    e_obs = np.array([obs[names.index(n)] for n in ("e_x", "e_y", "e_z")]) * cfg.position_scale
    p_t = u.sim.X_WE().translation()
    expected = R_WH.matrix().T @ (info["goal_assumed"] - p_t)
    np.testing.assert_allclose(e_obs, np.clip(expected, -cfg.clip * cfg.position_scale,
                                              cfg.clip * cfg.position_scale), atol=1e-6)
    # the 10 cm start is along H's axis: the error is mostly axial, in H
    assert expected[2] < -0.05 and abs(expected[2]) > 3 * np.abs(expected[:2]).max(), expected


@pytest.mark.slow
def test_every_evaluation_reset_of_the_hanging_frame_is_reachable(hanging_env):
    from precise_insert.learning.core import eval_seed

    failed = []
    for seed in (eval_seed(s, j) for s in range(5) for j in range(100)):
        try:
            hanging_env.reset(seed=seed)
        except RuntimeError as err:
            failed.append((seed, str(err)[:80]))
    assert not failed, f"{len(failed)} of 500 hanging-frame resets had no arm start: {failed[:3]}"


@pytest.mark.slow
def test_impedance_alone_inserts_into_the_tilted_frame_with_the_goal_known():
    cfg = s002.paper_env_config(overrides=[*s002.HANGING_TASK, s002.NO_DECAY],
                                env={"goal_noise_std": [0.0, 0.0, 0.0]})
    env = make_env("precise_insert/Insertion-v0", cfg)
    try:
        for seed in (0, 1):
            env.reset(seed=seed)
            steps, done = 0, False
            while not done and steps < 100:
                _, _, term, trunc, info = env.step(np.zeros(3, np.float32))
                steps, done = steps + 1, term or trunc
            assert info.get("termination_reason") == "inserted", (
                f"seed {seed}: IC alone on the 45° frame with the goal known ended "
                f"{info.get('termination_reason') or info.get('truncation_reason')} after "
                f"{steps} steps at depth {info['depth'] * 1e3:.1f} mm")
    finally:
        env.close()
