"""The runner's env plumbing: env specs stored in ``run.json``, and the episode tracker.

An env spec is ``{"id": ...}`` plus either ``config_class``/``config`` (a
``precise_insert/…`` id with its config dataclass as nested JSON dicts, rebuilt
field by field so that nested configs round-trip) or ``kwargs`` (any other
gymnasium id).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from typing import Any

import gymnasium as gym
import numpy as np


def generator_states(env: gym.Env) -> dict[str, dict]:
    """Every numpy Generator of ``env.unwrapped`` by attribute name → its bit-generator state.

    ``np_random`` is gymnasium's; an env may keep more (Skill-v0 draws its
    joint and sensor noise from a second generator that only ``reset(seed=…)``
    reseeds), and SB3 resets without a seed, so an exact resume must restore
    them all, not only ``np_random``.
    """
    env = env.unwrapped
    env.np_random  # noqa: B018 - gymnasium makes it on first use: make it before listing
    return {("np_random" if name == "_np_random" else name): dict(value.bit_generator.state)
            for name, value in sorted(vars(env).items())
            if isinstance(value, np.random.Generator)}


def set_generator_states(env: gym.Env, states: dict) -> None:
    """Inverse of :func:`generator_states` (an old single ``np_random`` state works too).

    Raises:
        ValueError: a named generator the env does not have.
    """
    env = env.unwrapped
    if "bit_generator" in states:  # checkpoints before issue 25: np_random only
        states = {"np_random": states}
    for name, state in states.items():
        generator = getattr(env, name, None)
        if not isinstance(generator, np.random.Generator):
            raise ValueError(f"the env has no generator {name!r} to restore")
        generator.bit_generator.state = state


class EpisodeTracker(gym.Wrapper):
    """Sums each episode, remembers the env generator before each reset, rejects NaN actions.

    At an episode's end the step's info gains ``runner_episode``: return,
    episode_length, success (the env's ``is_success``) and max_radial_force
    (max of the env's ``max_radial_force`` over the episode, NaN if it has none).
    ``rng_before_reset`` is the env generators' states (:func:`generator_states`)
    just before the last reset (what a checkpoint stores so that a resumed reset
    draws the same start).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.rng_before_reset = None
        self._begin()

    def reset(self, **kwargs):
        self.rng_before_reset = generator_states(self.env)
        obs, info = self.env.reset(**kwargs)
        self._begin()
        return obs, info

    def step(self, action):
        if not np.all(np.isfinite(action)):
            raise FloatingPointError(f"the learner produced a non-finite action {action!r}")
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        self._length += 1
        f = float(info.get("max_radial_force", math.nan))
        self._f_max = f if math.isnan(self._f_max) else max(self._f_max, f)
        if terminated or truncated:
            info = dict(info)
            info["runner_episode"] = {  # progress.csv's names (progress.COLUMNS)
                "return": self._return,
                "episode_length": self._length,
                "success": bool(info.get("is_success", False)),
                "max_radial_force": self._f_max,
            }
        return obs, reward, terminated, truncated, info

    def _begin(self) -> None:
        self._return, self._length, self._f_max = 0.0, 0, math.nan


def make_env_from_spec(env_spec: dict) -> gym.Env:
    """Build the env described by ``run.json``'s "env" entry."""
    env_id = env_spec["id"]
    if env_id.startswith("precise_insert/"):
        from precise_insert.envs import make_env

        return make_env(env_id, _load_env_config(env_spec))
    return gym.make(env_id, **env_spec.get("kwargs", {}))


def env_spec(env_id: str, env_config: Any) -> dict:
    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"env_id must be a gymnasium id, got {env_id!r}")
    if env_id.startswith("precise_insert/"):
        from precise_insert.envs import ENV_IDS

        if env_id not in ENV_IDS:
            raise ValueError(f"env_id must be one of {ENV_IDS} or a gymnasium id, got {env_id!r}")
        if env_config is None:
            return {"id": env_id}
        if not dataclasses.is_dataclass(env_config) or isinstance(env_config, type):
            raise TypeError(f"env_config must be an env config dataclass, got {env_config!r}")
        scenario = getattr(env_config, "scenario", "")
        if not isinstance(scenario, str):
            raise TypeError(
                "env_config.scenario must be a preset name or YAML path for a run folder "
                f"(run.json stores it), got a {type(scenario).__name__}"
            )
        cls = type(env_config)
        return {
            "id": env_id,
            "config_class": f"{cls.__module__}:{cls.__qualname__}",
            "config": dataclasses.asdict(env_config),
        }
    if env_config is not None and not isinstance(env_config, dict):
        raise TypeError(f"env_config of a gymnasium id must be a kwargs dict, got {env_config!r}")
    return {"id": env_id, "kwargs": dict(env_config or {})}


def _load_env_config(env_spec: dict):
    if "config_class" not in env_spec:
        return None
    module, name = env_spec["config_class"].split(":")
    if not module.startswith("precise_insert."):
        raise ValueError(f"env config class must live in precise_insert, got {module!r}")
    cls = getattr(importlib.import_module(module), name)
    return _from_plain(cls, env_spec["config"])


def _from_plain(cls, values: dict):
    """Rebuild ``cls`` from ``dataclasses.asdict``'s dict; unknown keys fail naming them."""
    import typing

    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ValueError(f"run.json env config has unknown {cls.__name__} keys {unknown}")
    kwargs = {}
    for key, value in values.items():
        kind = hints.get(key)
        if dataclasses.is_dataclass(kind) and isinstance(value, dict):
            value = _from_plain(kind, value)
        kwargs[key] = value
    return cls(**kwargs)
