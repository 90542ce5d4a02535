"""DiscreteInsertionEnv: checker, determinism, K = e^r modulation, terminations."""

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from precise_insert.configs.envs import DiscreteEnvConfig
from precise_insert.envs.discrete import DiscreteInsertionEnv
from precise_insert.rewards import log_ratio_force_reward


@pytest.fixture(scope="module")
def env():
    return DiscreteInsertionEnv(DiscreteEnvConfig(max_episode_steps=3))


def _target(env):
    return np.array(env.sim.commands["stage_position_desired"].Eval(env.sim.context))


def test_check_env(env):
    check_env(env, skip_render_check=True)


def test_reset_determinism_and_time_limit(env):
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=4)
        steps = [env.step(a) for a in (1, 3, 0)]
        runs.append(np.concatenate([obs] + [np.append(s[0], s[1]) for s in steps]))
    assert np.array_equal(runs[0], runs[1]), "same seed gave different episodes"
    _, _, te, tr, info = steps[-1]
    assert tr and not te and info["truncation_reason"] == "time_limit", info


def test_modulated_step_uses_previous_reward(env):
    env.reset(seed=0)
    q0 = _target(env)
    _, r1, *_ = env.step(0)
    q1 = _target(env)
    d_z = env.scenario.controller.discrete.d_z
    assert math.isclose(q1[2] - q0[2], -d_z, rel_tol=1e-12), "first step must use K = 1"
    _, _, _, _, info = env.step(0)
    K = float(np.clip(math.exp(r1), 0.05, 3.0))
    assert math.isclose(info["modulation"], K), f"K {info['modulation']} != clip(e^r) {K}"
    assert math.isclose(_target(env)[2] - q1[2], -K * d_z, rel_tol=1e-9)


def test_reward_is_log_ratio_of_radial_force(env):
    env.reset(seed=0)
    _, r, _, _, info = env.step(2)
    s = info["state"]
    assert r == float(log_ratio_force_reward(math.hypot(s[0], s[1])))


def test_force_limit_termination():
    env = DiscreteInsertionEnv(DiscreteEnvConfig(max_episode_steps=10, force_limit=0.05))
    env.reset(seed=0)
    for _ in range(10):
        _, _, te, tr, info = env.step(0)
        if te or tr:
            break
    assert te and info["termination_reason"] == "force_limit", info
    assert info["contact_force"] > 0.05


def test_bad_action_rejected(env):
    env.reset(seed=0)
    for bad in (5, -1, 1.5):
        with pytest.raises(ValueError, match="action"):
            env.step(bad)


@pytest.mark.slow
def test_straight_pushing_inserts():
    # Aligned start: with micro_peg's stiff contact, a peg tilted by the preset's
    # ≤ 1° in the 5 µm gap jams under straight pushing (as a real one would);
    # the tilt-correcting demonstrator handles that case (tests/demos).
    aligned = ["pose_error.position_xy=0", "pose_error.tilt=0", "pose_error.yaw=0"]
    env = DiscreteInsertionEnv(
        DiscreteEnvConfig(max_episode_steps=80, force_limit=30.0, scenario_overrides=aligned)
    )
    env.reset(seed=1)
    for _ in range(80):
        _, _, te, tr, info = env.step(0)
        if te or tr:
            break
    assert te and info["termination_reason"] == "inserted", info
