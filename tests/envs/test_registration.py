"""Registration, picklable factories, AsyncVectorEnv, and a stable-baselines3 run."""

import pickle
import subprocess
import sys
import time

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


def test_stable_baselines3_td3_runs_unchanged():  # ~15 s here, under the 30 s slow bar
    from stable_baselines3 import TD3

    env = env_factory(ENV_IDS[0], InsertionEnvConfig(max_episode_steps=25))()
    start = time.perf_counter()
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
    model.learn(total_timesteps=300)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(action.astype(np.float32))
    assert model.num_timesteps >= 300
    assert time.perf_counter() - start < 300
