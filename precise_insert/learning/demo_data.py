"""The one place the learners import the demonstration and GMR modules from.

Demonstrations live in :mod:`precise_insert.demos`, the GMR policy in
:mod:`precise_insert.policies`, the observation decoding in
:mod:`precise_insert.envs.observation`.
"""

from __future__ import annotations

import os

import numpy as np

from precise_insert.learning.replay import ReplayBuffer

__all__ = [
    "fill_demo_partition",
    "fit_gmr_policy",
    "load_demos",
    "load_gmr_policy",
    "radial_force_fn",
]


def load_demos(path: str | os.PathLike):
    """Validated :class:`Demonstrations` from a ``demos record`` file."""
    from precise_insert.demos import load_demonstrations

    return load_demonstrations(path)


def fill_demo_partition(buffer: ReplayBuffer, demos) -> int:
    """Copy every demonstration transition into ``buffer``'s demo partition; returns N.

    Episode ids are −1 − e (e the demo episode), steps counted within each episode.

    Raises:
        ValueError: observation or action shapes differ from the buffer's.
    """
    obs = np.asarray(demos.observations, np.float32)
    if obs.shape[1:] != buffer.obs_shape:
        raise ValueError(
            f"demonstration observation size {obs.shape[1:]} differs from the env's "
            f"{buffer.obs_shape} (record them on the same env and scenario)"
        )
    action = np.asarray(demos.actions).astype(buffer.action_dtype).reshape(
        (-1, *buffer.action_shape)
    )
    ep = np.asarray(demos.episode_index, np.int64)
    starts = np.r_[0, np.cumsum(demos.episode_lengths)[:-1]]
    step = np.arange(ep.shape[0]) - starts[ep]
    buffer.add_demonstrations(
        obs, action, np.asarray(demos.rewards, np.float64),
        np.asarray(demos.next_observations, np.float32), np.asarray(demos.terminated, bool),
        np.asarray(demos.truncated, bool), episode_id=-1 - ep, step_in_episode=step,
    )
    return int(ep.shape[0])


def load_gmr_policy(path: str | os.PathLike):
    """A GmrPolicy saved with ``GmrPolicy.save``."""
    from precise_insert.policies import GmrPolicy

    return GmrPolicy.load(path)


def fit_gmr_policy(demos, *, seed: int):
    """Seed 001's GMR initial policy fitted to the demonstrations' (force, stage step) pairs."""
    from precise_insert.policies import GmrPolicy

    states, actions = demos.gmr_data()
    return GmrPolicy.fit(states, actions, seed=seed)


def radial_force_fn(env):
    """``f(obs, info) -> N`` radial contact force for the logs, or None (the core's default)."""
    from precise_insert.envs.observation import forces_from_observation

    cfg = getattr(getattr(env, "unwrapped", env), "config", None)
    obs_cfg = getattr(cfg, "observation", None)
    if obs_cfg is None or not getattr(obs_cfg, "wrench", False) or obs_cfg.wrench_axes == "xy":
        return None

    def radial(obs, info):
        f = forces_from_observation(obs, obs_cfg)
        return float(np.hypot(f[0], f[1]))

    return radial
