"""Recording: run a demonstrator on an env for seeded episodes.

:func:`record_demonstrations` returns :class:`~precise_insert.demos.npz_format.Demonstrations`:
the transitions (s, a, r, s', terminated, truncated) exactly as the
environment produced and consumed them (for the discrete env the action is
the index), plus the force states and stage steps in SI units that seed 001's
GMM/GMR fits (s = [f_x, f_y, f_z] in N, a = [d_x, d_y, d_z] in m), and metadata.
"""

from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np

from precise_insert.demos.demonstrators import DiscreteDemonstrator, StageStepDemonstrator
from precise_insert.demos.environments import CONTINUOUS_ENV_ID, DISCRETE_ENV_ID, is_discrete
from precise_insert.demos.npz_format import (
    EPISODE_FIELDS,
    FORMAT_VERSION,
    TRANSITION_FIELDS,
    Demonstrations,
    validated,
)
from precise_insert.envs.episode import end_reason
from precise_insert.envs.observation import depth_from_observation, forces_from_observation

__all__ = ["record_demonstrations"]


class _Adapter:
    """Reads forces from one env's observation/info and maps a demonstrator's choice."""

    def __init__(self, env, demonstrator) -> None:
        self.env = env.unwrapped
        self.discrete = is_discrete(env)
        wanted = DiscreteDemonstrator if self.discrete else StageStepDemonstrator
        if not isinstance(demonstrator, wanted):
            raise TypeError(
                f"demonstrator for {'a discrete' if self.discrete else 'a continuous'} env must "
                f"be a {wanted.__name__}, got {type(demonstrator).__name__}"
            )
        if not self.discrete:
            cfg = self.env.config
            if cfg.base_policy != "gmr":
                raise ValueError(
                    f"env.base_policy must be 'gmr' (stage steps) for demonstrations, "
                    f"got {cfg.base_policy!r}"
                )
            forces_from_observation(np.zeros(env.observation_space.shape), cfg.observation)
            self.scale = np.asarray(cfg.residual_limit or cfg.gmr_step_limit, dtype=float)
        self.demonstrator = demonstrator

    def force(self, obs: np.ndarray, info: dict) -> np.ndarray:
        if self.discrete:
            return np.asarray(info["state"][:3], dtype=float)
        return forces_from_observation(obs, self.env.config.observation)

    def depth(self, obs: np.ndarray, info: dict) -> float | None:
        if self.discrete:
            return float(info["state"][6])
        return depth_from_observation(obs, self.env.config.observation)

    def action(self, force: np.ndarray, depth: float | None, info: dict):
        """(env action, stage step (3,) m that it commands; None for the discrete env)."""
        if self.discrete:
            moment = np.asarray(info["state"][3:5], dtype=float)
            return self.demonstrator.act(force, depth, moment=moment), None
        base = np.asarray(info["base_action_si"], dtype=float)
        step = self.demonstrator.act(force, depth)
        action = np.clip((step - base) / self.scale, -1.0, 1.0).astype(np.float32)
        return action, base + action.astype(float) * self.scale

    def discrete_step(self, index: int, info: dict) -> np.ndarray:
        """Translation [d_x, d_y, d_z] (m) the discrete env applied, with its K."""
        a = self.env.actions.action_vector(index)
        return np.array([a[0], a[1], a[2] * float(info["modulation"])])


def _package_version() -> str:
    import precise_insert

    return str(precise_insert.__version__)


def record_demonstrations(
    env, demonstrator, *, episodes: int, seed: int, progress=None
) -> Demonstrations:
    """Run ``demonstrator`` on ``env`` for ``episodes`` episodes seeded ``seed + i``.

    Args:
        env: InsertionEnv with base policy "gmr" (see :func:`make_demo_env`)
            with a :class:`StageStepDemonstrator`, or DiscreteInsertionEnv with
            a :class:`DiscreteDemonstrator`.
        demonstrator: the matching demonstrator.
        episodes: number of episodes, >= 1.
        seed: seed of the first episode's ``reset``; same seed, same arrays, bitwise.
        progress: wraps the episode indices, e.g. a tqdm bar (None = plain).

    Returns:
        The validated Demonstrations.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    adapter = _Adapter(env, demonstrator)
    rows: dict[str, list] = {name: [] for name in TRANSITION_FIELDS}
    ep: dict[str, list] = {name: [] for name in EPISODE_FIELDS}
    for i in (progress or iter)(range(episodes)):
        length, info = _record_episode(env, adapter, seed + i, i, rows)
        ep["episode_seeds"].append(seed + i)
        ep["episode_lengths"].append(length)
        ep["episode_success"].append(bool(info.get("is_success", False)))
        ep["episode_end_reason"].append(end_reason(info))
    arrays = _stack(rows, ep, adapter.discrete)
    arrays.update(_metadata(env, demonstrator, adapter.discrete, seed))
    return validated(arrays, "record_demonstrations")


def _record_episode(env, adapter: _Adapter, seed: int, index: int, rows: dict):
    obs, info = env.reset(seed=seed)
    force = adapter.force(obs, info)
    length = 0
    while True:
        action, step = adapter.action(force, adapter.depth(obs, info), info)
        next_obs, reward, terminated, truncated, info = env.step(action)
        if adapter.discrete:
            step = adapter.discrete_step(action, info)
        next_force = adapter.force(next_obs, info) if "error" not in info else force
        for name, value in (
            ("observations", obs),
            ("actions", action),
            ("rewards", reward),
            ("next_observations", next_obs),
            ("terminated", terminated),
            ("truncated", truncated),
            ("episode_index", index),
            ("forces", force),
            ("next_forces", next_force),
            ("stage_steps", step),
        ):
            rows[name].append(value)
        length += 1
        if terminated or truncated:
            return length, info
        obs, force = next_obs, next_force


def _stack(rows: dict, ep: dict, discrete: bool) -> dict[str, np.ndarray]:
    out = {
        "observations": np.asarray(rows["observations"], dtype=np.float32),
        "actions": np.asarray(rows["actions"], dtype=np.int64 if discrete else np.float32),
        "rewards": np.asarray(rows["rewards"], dtype=np.float64),
        "next_observations": np.asarray(rows["next_observations"], dtype=np.float32),
        "terminated": np.asarray(rows["terminated"], dtype=bool),
        "truncated": np.asarray(rows["truncated"], dtype=bool),
        "episode_index": np.asarray(rows["episode_index"], dtype=np.int64),
    }
    for name in ("forces", "next_forces", "stage_steps"):
        out[name] = np.asarray(rows[name], dtype=np.float64).reshape(-1, 3)
    out["episode_seeds"] = np.asarray(ep["episode_seeds"], dtype=np.int64)
    out["episode_lengths"] = np.asarray(ep["episode_lengths"], dtype=np.int64)
    out["episode_success"] = np.asarray(ep["episode_success"], dtype=bool)
    out["episode_end_reason"] = np.asarray(ep["episode_end_reason"], dtype=str)
    return out


def _metadata(env, demonstrator, discrete: bool, seed: int) -> dict[str, np.ndarray]:
    cfg = env.unwrapped.config
    env_id = DISCRETE_ENV_ID if discrete else CONTINUOUS_ENV_ID
    actions = ["action_index"] if discrete else ["d_x", "d_y", "d_z"]
    meta = {
        "env_id": np.array(env_id),
        "scenario": np.array(env.unwrapped.scenario.name),
        "package_version": np.array(_package_version()),
        "action_kind": np.array("discrete" if discrete else "continuous"),
        "demonstrator": np.array(demonstrator.name),
        "demonstrator_params": np.array(json.dumps(asdict(demonstrator.params), sort_keys=True)),
        "env_config": np.array(json.dumps(asdict(cfg), sort_keys=True, default=str)),
        "scenario_overrides": np.array(list(cfg.scenario_overrides), dtype=str),
        "observation_names": np.array(list(env.unwrapped.observation_names), dtype=str),
        "action_names": np.array(actions, dtype=str),
        "format_version": np.array(FORMAT_VERSION, dtype=np.int64),
        "seed": np.array(seed, dtype=np.int64),
    }
    return meta
