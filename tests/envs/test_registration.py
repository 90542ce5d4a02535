"""Registration, picklable factories, AsyncVectorEnv, and a stable-baselines3 run."""

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

from precise_insert.configs.envs import InsertionEnvConfig
from precise_insert.envs import ENV_IDS, env_factory, register_envs


def test_import_registers_nothing():
    code = (
        "import gymnasium, precise_insert.envs as e; "
        "print(any(i in gymnasium.registry for i in e.ENV_IDS))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", "importing precise_insert.envs must not register ids"


def test_register_and_make_every_id():
    assert (
        register_envs()
        == ENV_IDS
        == (
            "precise_insert/Insertion-v0",
            "precise_insert/DiscreteInsertion-v0",
            "precise_insert/Skill-v0",
        )
    )
    register_envs()  # idempotent
    env = gym.make(ENV_IDS[0], config=InsertionEnvConfig(max_episode_steps=2))
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for env_id in ENV_IDS[1:]:
        assert gym.spec(env_id).entry_point.startswith("precise_insert.envs.")


def test_factory_is_picklable_and_checks_id():
    factory = env_factory(ENV_IDS[0], InsertionEnvConfig(max_episode_steps=2))
    clone = pickle.loads(pickle.dumps(factory))
    env = clone()
    assert env.config.max_episode_steps == 2
    with pytest.raises(ValueError, match="env_id"):
        env_factory("precise_insert/Nope-v0")


def test_async_vector_env_with_two_workers_steps():
    factory = env_factory(ENV_IDS[0], InsertionEnvConfig(max_episode_steps=3))
    vec = gym.vector.AsyncVectorEnv([factory, factory])
    try:
        obs, _ = vec.reset(seed=[1, 2])
        assert obs.shape == (2, 10) and not np.array_equal(obs[0], obs[1])
        for _ in range(4):  # crosses the time limit: autoreset in the workers
            obs, rew, term, trunc, info = vec.step(np.zeros((2, 3), np.float32))
        assert np.all(np.isfinite(obs)) and rew.shape == (2,)
    finally:
        vec.close()


def test_stable_baselines3_env_checker_accepts_the_insertion_env():
    from stable_baselines3.common.env_checker import check_env

    env = env_factory(ENV_IDS[0], InsertionEnvConfig(max_episode_steps=25))()
    # Raises on a space/obs mismatch, a wrong reset/step signature or dtype;
    # warns on what SB3 would handle badly: both are failures here.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True, skip_render_check=True)


@pytest.mark.training
def test_stable_baselines3_td3_trains_on_the_env_unchanged():
    from stable_baselines3 import TD3

    env = env_factory(ENV_IDS[0], InsertionEnvConfig(max_episode_steps=25))()
    model = TD3(
        "MlpPolicy",
        env,
        learning_starts=50,
        train_freq=1,
        batch_size=32,
        seed=0,
        policy_kwargs={"net_arch": [32, 32]},
        device="cpu",
    )
    before = [p.detach().clone() for p in model.actor.parameters()]
    model.learn(total_timesteps=300)
    stored = model.replay_buffer.observations[: model.replay_buffer.size()]
    assert np.isfinite(stored).all(), "non-finite observations reached the replay buffer"
    assert np.ptp(stored[:, 0, :], axis=0).max() > 0, "the env's observations never changed"
    pairs = zip(model.actor.parameters(), before, strict=True)
    moved = max(float((p - b).abs().max()) for p, b in pairs)
    assert moved > 0, "250 gradient steps left the actor's weights unchanged"
