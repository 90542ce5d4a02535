"""The one evaluation rollout: any policy with ``act()`` on fixed reset seeds.

A policy is anything with ``reset(info)`` (called with each reset's info)
and ``act(obs, info) -> action`` (the env's action). The adapters here cover
every policy the package evaluates:

- :class:`LearnerPolicy`: an off-policy core learner, deterministic, with the
  run's ``base_in_obs`` / ``residual_add`` / recurrent window handling;
- :class:`SB3Policy`: a stable-baselines3 model (``predict(obs, deterministic=True)``);
- :class:`ConstantPolicy`: one fixed action (a zero residual = the nominal
  controller alone);
- :class:`FunctionPolicy`: ``fn(obs, info) -> action`` (scripted demonstrators);
- :class:`SequencePolicy`: a per-episode action sequence drawn from a seeded
  generator (seed 004's random residual baselines).

:func:`rollout` runs one episode and returns its row, :func:`evaluate` runs
one per reset seed and summarises them. Row: ``seed``, ``return``, ``steps``,
``success``, ``max_radial_force`` (N, NaN when unknown), ``max_contact_force``
(N, from ``info["contact_force"]``, NaN when the env reports none),
``end_reason``; and, when the env's reset info has a ``hole_offset`` (Skill-v0),
``hole_offset_x_m``, ``hole_offset_y_m``, ``hole_radius_m``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from precise_insert.envs.episode import end_reason

__all__ = ["ConstantPolicy", "FunctionPolicy", "LearnerPolicy", "SB3Policy", "SequencePolicy",
           "evaluate", "radial_force_default", "rollout", "summarize"]

RadialForce = Callable[[np.ndarray, dict], float]


def radial_force_default(obs: np.ndarray, info: dict) -> float:
    """Radial contact force, N, of a step: |(F_x, F_y)| from ``info["state"]``, else
    ``info["max_radial_force"]`` (a skill's peak), else NaN.

    DiscreteInsertionEnv's state is [F_x, F_y, F_z, M_x, M_y, M_z, P_z] (SI);
    toy envs carry an int state and give NaN.
    """
    state = info.get("state")
    if state is not None and np.ndim(state) == 1 and len(state) >= 2:  # toy envs: an int
        return float(math.hypot(state[0], state[1]))
    return float(info.get("max_radial_force", math.nan))


class LearnerPolicy:
    """An off-policy learner's deterministic policy as the core's loop feeds it.

    Args:
        learner: an :class:`~precise_insert.learning.core.OffPolicyLearner`.
        base_in_obs: append ``info["base_action"]`` to the observation.
        residual_add: send ``info["base_action"]`` + action to the env.
    """

    def __init__(self, learner, *, base_in_obs: bool = False, residual_add: bool = False):
        self.learner, self.base_in_obs, self.residual_add = learner, base_in_obs, residual_add
        self._history: deque = deque(maxlen=learner.seq_len or 1)
        self._rng = np.random.default_rng(0)  # unused by deterministic acts

    def reset(self, info: dict) -> None:
        self._history = deque(maxlen=self.learner.seq_len or 1)

    def act(self, obs, info: dict) -> np.ndarray:
        lobs = np.asarray(obs, np.float32).reshape(-1)
        if self.base_in_obs:
            lobs = np.concatenate([lobs, np.asarray(info["base_action"], np.float32).reshape(-1)])
        self._history.append(lobs)
        window = np.stack(self._history) if self.learner.seq_len else lobs
        action = self.learner.act(window, explore=False, step=0, rng=self._rng)
        if self.residual_add:
            action = action + np.asarray(info["base_action"], np.float32)
        return action


class SB3Policy:
    """A stable-baselines3 model's deterministic policy (any ``predict`` like SB3's).

    Raises (from :meth:`act`):
        FloatingPointError: the policy produced a non-finite action.
    """

    def __init__(self, model) -> None:
        self.model = model

    def reset(self, info: dict) -> None:
        pass

    def act(self, obs, info: dict) -> np.ndarray:
        action, _ = self.model.predict(obs, deterministic=True)
        if not np.all(np.isfinite(action)):
            raise FloatingPointError(f"policy action is not finite: {action!r}")
        return action


class ConstantPolicy:
    """Always ``action`` (a zero residual: the nominal controller alone)."""

    def __init__(self, action) -> None:
        self.action = np.asarray(action)

    def reset(self, info: dict) -> None:
        pass

    def act(self, obs, info: dict) -> np.ndarray:
        return self.action.copy()


class FunctionPolicy:
    """``fn(obs, info) -> action`` (a scripted strategy)."""

    def __init__(self, fn: Callable[[np.ndarray, dict], np.ndarray]) -> None:
        self.fn = fn

    def reset(self, info: dict) -> None:
        pass

    def act(self, obs, info: dict) -> np.ndarray:
        return self.fn(obs, info)


class SequencePolicy:
    """Episode ``j``'s actions are ``draw(j)``'s rows, in order ((T, A) array).

    ``draw`` gets the episode index and must seed its own generator from it
    (e.g. ``np.random.default_rng([seed, j])``), so each episode's sequence is
    reproducible on its own.
    """

    def __init__(self, draw: Callable[[int], np.ndarray]) -> None:
        self.draw, self.episode, self._actions, self._t = draw, -1, None, 0

    def reset(self, info: dict) -> None:
        self.episode += 1
        self._actions, self._t = np.asarray(self.draw(self.episode)), 0

    def act(self, obs, info: dict) -> np.ndarray:
        if self._t >= len(self._actions):
            raise ValueError(f"episode {self.episode} ran past its {len(self._actions)} drawn "
                             "actions")
        action = self._actions[self._t]
        self._t += 1
        return action


def rollout(env, policy, *, seed: int, options: dict | None = None,
            radial_force: RadialForce | None = None) -> dict:
    """One episode of ``policy`` on ``env`` reset with ``seed`` (row: module docstring)."""
    radial = radial_force or radial_force_default
    obs, info = env.reset(seed=int(seed), options=options)
    offset = info.get("hole_offset")
    policy.reset(info)
    ret, steps, f_max, f_contact = 0.0, 0, math.nan, math.nan
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs, info))
        ret += float(reward)
        steps += 1
        f_max = float(np.fmax(f_max, radial(obs, info)))
        f_contact = float(np.fmax(f_contact, float(info.get("contact_force", math.nan))))
        if terminated or truncated:
            break
    row = {"seed": int(seed), "return": ret, "steps": steps,
           "success": bool(info.get("is_success", False)), "max_radial_force": f_max,
           "max_contact_force": f_contact, "end_reason": end_reason(info)}
    if offset is not None:
        dx, dy = (float(v) for v in np.asarray(offset, dtype=float)[:2])
        row.update(hole_offset_x_m=dx, hole_offset_y_m=dy, hole_radius_m=math.hypot(dx, dy))
    return row


def summarize(rows: Sequence[dict]) -> dict:
    """success_rate, mean_return, mean_steps and max_radial_force (N, NaN when unknown)."""
    if not rows:
        raise ValueError("summarize needs at least one episode row, got none")
    return {
        "episodes": list(rows),
        "success_rate": float(np.mean([r["success"] for r in rows])),
        "mean_return": float(np.mean([r["return"] for r in rows])),
        "mean_steps": float(np.mean([r["steps"] for r in rows])),
        "max_radial_force": float(np.fmax.reduce([r["max_radial_force"] for r in rows])),
    }


def evaluate(env, policy, *, seeds: Sequence[int], options: Sequence[dict | None] | None = None,
             radial_force: RadialForce | None = None,
             progress: Callable[[Iterable[int]], Iterable[int]] | None = None) -> dict:
    """One :func:`rollout` per reset seed, summarised (:func:`summarize`).

    Args:
        seeds: reset seeds, one per episode.
        options: reset options, one per episode (Skill-v0: ``{"hole_offset": (dx, dy)}``).
        progress: wraps the episode indices (e.g. a tqdm bar); None = plain.
    """
    if not len(seeds):
        raise ValueError("seeds must hold at least one reset seed, got none")
    if options is not None and len(options) != len(seeds):
        raise ValueError(f"options must hold one entry per episode ({len(seeds)}), "
                         f"got {len(options)}")
    rows = [rollout(env, policy, seed=seeds[j], options=None if options is None else options[j],
                    radial_force=radial_force) for j in (progress or iter)(range(len(seeds)))]
    return summarize(rows)
