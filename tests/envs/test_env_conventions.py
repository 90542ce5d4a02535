"""What an RL user expects of the envs: spec limit, scenario sources, reward choice, names."""

import dataclasses
import math

import gymnasium
import numpy as np
import pytest

from precise_insert import rewards
from precise_insert.configs.envs import ENV_REWARDS, DiscreteEnvConfig, InsertionEnvConfig
from precise_insert.envs import make_env, register_envs
from precise_insert.envs.observation import frame_names, observation_names
from precise_insert.scenarios import make_scenario, save_scenario

DISCRETE = "precise_insert/DiscreteInsertion-v0"


@pytest.fixture(scope="module")
def distance_env():
    env = make_env(DISCRETE, DiscreteEnvConfig(max_episode_steps=4, reward="distance"))
    yield env
    env.close()


def test_spec_carries_the_episode_limit_via_make_env_and_gymnasium_make():
    register_envs()
    direct = make_env(DISCRETE, DiscreteEnvConfig(max_episode_steps=7))
    assert direct.spec is not None and direct.spec.id == DISCRETE, direct.spec
    assert direct.spec.max_episode_steps == 7, direct.spec
    made = gymnasium.make(DISCRETE, config=DiscreteEnvConfig(max_episode_steps=9))
    assert made.spec.max_episode_steps == 9, made.spec
    assert made.unwrapped.spec.max_episode_steps == 9, made.unwrapped.spec
    # The env truncates itself: gymnasium must not add a TimeLimit wrapper.
    assert not isinstance(made, gymnasium.wrappers.TimeLimit), type(made)
    direct.close()
    made.close()


def test_scenario_object_and_yaml_file_reach_the_env(tmp_path):
    scenario = make_scenario("micro_peg")
    scenario.hole.clearance = 7e-6
    from_object = make_env(DISCRETE, DiscreteEnvConfig(scenario=scenario))
    assert from_object.scenario.hole.clearance == 7e-6, from_object.scenario.hole
    assert scenario.hole.clearance == 7e-6, "the env must not mutate the caller's Scenario"
    path = tmp_path / "tight.yaml"
    save_scenario(scenario, path)
    overrides = ["insertion_depth=4e-4"]
    for source in (str(path), path):
        env = make_env(DISCRETE, DiscreteEnvConfig(scenario=source, scenario_overrides=overrides))
        assert env.scenario.hole.clearance == pytest.approx(7e-6), (source, env.scenario.hole)
        assert env.scenario.insertion_depth == pytest.approx(4e-4), source
        env.close()
    from_object.close()


def test_bad_scenario_and_reward_name_the_field(tmp_path):
    with pytest.raises(ValueError, match=r"env\.scenario.*does not exist"):
        make_env(DISCRETE, DiscreteEnvConfig(scenario=str(tmp_path / "missing.yaml")))
    with pytest.raises(ValueError, match=r"env\.scenario must be a preset name"):
        DiscreteEnvConfig(scenario=3).validate()
    with pytest.raises(ValueError, match=r"env\.reward .*'fuzzy'"):
        InsertionEnvConfig(reward="fuzzy").validate()


def test_every_env_reward_name_is_a_seed_reward():
    for name in ENV_REWARDS:
        fn = rewards.make_reward(name)
        assert fn.signals, f"{name} reads no signals"


def test_chosen_reward_is_the_seed_reward_of_the_step(distance_env):
    env = distance_env
    env.reset(seed=2)
    for action in (0, 1):
        _, reward, terminated, truncated, _ = env.step(action)
        p = env.sim.X_HE().translation()
        expected = float(rewards.distance_reward(math.hypot(p[0], p[1])))
        assert reward == pytest.approx(expected, rel=1e-12), (reward, expected)
        assert expected < 0.0, "the distance reward of an off-axis tip is negative"
        if terminated or truncated:
            break


def test_sparse_reward_on_the_discrete_env_pays_the_step_cost():
    env = make_env(DISCRETE, DiscreteEnvConfig(max_episode_steps=2, reward="sparse"))
    env.reset(seed=0)
    _, reward, _, _, info = env.step(0)
    assert not info["is_success"], info
    assert reward == rewards.SEED002_SPARSE.step, reward
    env.close()


def test_observation_names_match_the_observation_layout(distance_env):
    names = distance_env.unwrapped.observation_names
    assert len(names) == distance_env.observation_space.shape[0], names
    assert names[:3] == ("F_x", "F_y", "F_z") and names[-1] == "P_z", names
    obs = InsertionEnvConfig().observation
    stacked = dataclasses.replace(obs, history=3)
    got = observation_names(stacked)
    assert len(got) == 3 * len(frame_names(obs)), got
    assert got[0] == "tau_x[t-2]" and got[-1] == "depth[t-0]", got
    xy = dataclasses.replace(obs, wrench_axes="xy", pose_error=False, depth=False)
    assert frame_names(xy) == ["f_x", "f_y", "tau_x", "tau_y"], "seed 004's [fx, fy, τx, τy]"


def test_forces_decoded_from_an_observation_frame():
    from precise_insert.envs.observation import forces_from_observation, observation_frame

    cfg = dataclasses.replace(InsertionEnvConfig().observation, history=2)
    F = np.array([0.1, -0.2, 0.3, 1.5, -2.5, 4.0])
    frame = observation_frame(cfg, F, np.array([1e-3, 0.0, -1e-3]), 2e-3)
    obs = np.concatenate([np.zeros_like(frame), frame])  # the newest frame is last
    np.testing.assert_allclose(forces_from_observation(obs, cfg), F[3:], rtol=1e-6)
