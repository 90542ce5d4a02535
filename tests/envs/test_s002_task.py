"""Seed 002's task on Insertion-v0 (issue 30): the start, the per-action decay, safe resets."""

import numpy as np
import pytest

from precise_insert.configs.envs import InsertionEnvConfig
from precise_insert.controllers import wiring
from precise_insert.envs import make_env
from precise_insert.experiments import s002


@pytest.fixture(scope="module")
def env():
    e = make_env("precise_insert/Insertion-v0", s002.paper_env_config())
    yield e
    e.close()


def _lambda(env):
    sim = env.unwrapped.sim
    blend = sim.diagram.GetSubsystemByName(wiring.BLEND_NAME)
    ctx = blend.GetMyContextFromRoot(sim.context)
    return float(blend.GetOutputPort("blend_weight_commanded").Eval(ctx)[0])


def test_paper_task_settings(env):
    u = env.unwrapped
    assert u.policy_period == pytest.approx(0.065)  # 13 ticks of 5 ms: 15.4 Hz (paper 15 Hz)
    assert u.config.max_episode_steps == 100
    assert u.config.resolved_goal_noise() == [0.015] * 3
    assert (u.config.step_reward, u.config.success_reward) == (-1.0, 100.0)
    blend = u.scenario.controller.blend
    assert blend.horizon_steps == 100 and blend.action_period == pytest.approx(0.065)


def test_start_is_10_cm_in_front_of_the_assumed_goal(env):
    u = env.unwrapped
    for seed in range(5):
        _, info = env.reset(seed=seed)
        p_HGc = u.sim.handles.X_WH.inverse() @ info["goal_assumed"]
        p_HE = u.sim.X_HE().translation()
        assert np.allclose(p_HE, p_HGc + [0.0, 0.0, 0.1], atol=1e-4), (seed, p_HE, p_HGc)


def test_a_goal_assumed_far_below_never_starts_the_part_below_the_standoff(env):
    u = env.unwrapped
    low = [s for s in range(10_000, 10_200)
           if (env.reset(seed=s)[1]["goal_assumed"] - u.p_goal)[2] < -0.045]
    assert low, "no seed of the 200 drew e_z < -45 mm"
    for s in low:
        env.reset(seed=s)
        assert u.sim.depth() == pytest.approx(-u.scenario.robot.standoff, abs=2e-3), s


def test_lambda_falls_by_one_hundredth_per_action(env):
    env.reset(seed=3)
    seen = []
    for _ in range(50):
        _, _, term, trunc, _ = env.step(np.zeros(3, np.float32))
        seen.append(_lambda(env))  # the weight of the action just taken
        if term or trunc:
            break
    k = np.arange(len(seen))
    assert np.allclose(seen, np.maximum(0.0, 1.0 - k / 100.0)), seen


def test_an_explicit_action_period_must_match_the_policy_period():
    cfg = s002.paper_env_config([*s002.PAPER_TASK, "controller.blend.action_period=0.05"])
    with pytest.raises(ValueError, match="controller.blend.action_period"):
        make_env("precise_insert/Insertion-v0", cfg)


def test_start_above_goal_must_be_non_negative():
    with pytest.raises(ValueError, match="env.start_above_goal"):
        InsertionEnvConfig(start_above_goal=-0.1).validate()


def test_200_resets_start_out_of_contact_and_never_hit_the_force_limit_early(env):
    """Issue 30: no reset starts in contact or reaches the force limit in 5 zero-residual steps."""
    limit = env.unwrapped.config.termination.force_limit
    for seed in range(200):
        env.reset(seed=10_000 + seed)
        assert np.linalg.norm(env.unwrapped.sim.F_true()[3:]) == 0.0, seed
        assert env.unwrapped.sim.depth() <= -env.unwrapped.scenario.robot.standoff, seed
        for k in range(5):
            _, _, term, trunc, info = env.step(np.zeros(3, np.float32))
            assert info["contact_force"] < limit, (seed, k, info["contact_force"])
            assert not (term or trunc), (seed, k, info)
