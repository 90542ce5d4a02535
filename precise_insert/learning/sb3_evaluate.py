"""Policy rollouts on fixed seeds and seed 003's success-by-radius table (Table I).

Seed 003 randomises the true hole uniformly in [−10, 10] mm per axis x, y and
reports the success rate by "maximum randomization radius r_rnd" ≤ 2.5 /
≤ 5 / ≤ 10 mm / total. We read r_rnd as the Euclidean norm of the drawn xy
offset (``info["hole_offset"]`` of the env's reset) and the buckets as
cumulative: ≤ 10 mm holds every episode of ≤ 5 mm, and "total" holds all
episodes, including the corners of the square draw (r up to 10·√2 mm), the
hardest ones, which is why Table I's "total" column is the lowest. An episode
whose env exposes no hole offset (a stand-in env) counts in "total" only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import gymnasium as gym
import numpy as np

from precise_insert.configs.seed_defaults import S003_RADIUS_BINS


def success_by_radius(radius: Sequence[float], success: Sequence[bool]) -> dict[str, dict]:
    """Seed 003 Table I: success rate of the episodes with hole radius ≤ each bound.

    Args:
        radius: (n,) hole offset radius of each episode, m (NaN: unknown, counts
            in "total" only).
        success: (n,) whether each episode succeeded.

    Returns:
        ``{bucket: {"episodes": int, "successes": int, "success_rate": float}}``
        for the bins of
        :data:`~precise_insert.configs.seed_defaults.S003_RADIUS_BINS`; the rate is NaN for an
        empty bucket.

    Raises:
        ValueError: lengths differ or a radius is negative.
    """
    r = np.asarray(radius, dtype=float).reshape(-1)
    s = np.asarray(success, dtype=bool).reshape(-1)
    if r.shape != s.shape:
        raise ValueError(
            f"radius and success must have one entry per episode, got {r.shape} and {s.shape}"
        )
    if np.any(r < 0):
        raise ValueError(f"radius must be ≥ 0 m, got {r[r < 0]!r}")
    out = {}
    for name, bound in S003_RADIUS_BINS:
        inside = np.ones_like(s) if math.isinf(bound) else (r <= bound)  # NaN <= x is False
        n, k = int(inside.sum()), int((inside & s).sum())
        out[name] = {"episodes": n, "successes": k, "success_rate": k / n if n else math.nan}
    return out


SB3_ROW_NAMES = {"return": "episode_return", "steps": "episode_length",
                 "max_radial_force": "max_radial_force_N"}
"""The one rollout's row names → the names of ``evaluation_episodes.csv`` and
seed 003's tables (:mod:`precise_insert.experiments.s003_table`)."""
SB3_ROW_KEYS = ("seed", "hole_offset_x_m", "hole_offset_y_m", "hole_radius_m",
                "episode_return", "episode_length", "success", "max_radial_force_N",
                "end_reason")


def sb3_row(row: dict) -> dict:
    """A :func:`precise_insert.learning.rollout.rollout` row in the SB3 tables' names
    (:data:`SB3_ROW_KEYS`; NaN hole offsets where the env has none)."""
    named = {SB3_ROW_NAMES.get(k, k): v for k, v in row.items()}
    named["end_reason"] = named.get("end_reason") or "ended"
    return {k: named.get(k, math.nan) for k in SB3_ROW_KEYS}


def rollout(model, env: gym.Env, seed: int, options: dict | None = None) -> dict:
    """One deterministic-policy episode of ``model`` on ``env`` reset with ``seed``.

    The one rollout (:func:`precise_insert.learning.rollout.rollout` with
    :class:`~precise_insert.learning.rollout.SB3Policy`), its row in the SB3
    tables' names (:func:`sb3_row`).

    Args:
        model: a stable-baselines3 algorithm (``predict``), or any object
            with ``predict(obs, deterministic=True) -> (action, state)``.
        env: an un-vectorised env.
        seed: reset seed.
        options: reset options (Skill-v0: ``{"hole_offset": (dx, dy)}``).

    Raises:
        FloatingPointError: the policy produced a non-finite action.
    """
    from precise_insert.learning.rollout import SB3Policy
    from precise_insert.learning.rollout import rollout as one_rollout

    return sb3_row(one_rollout(env, SB3Policy(model), seed=seed, options=options))


def summarize(rows: Sequence[dict]) -> dict:
    """Success rate, mean return, skills used and the radius table of rollout rows.

    ``mean_skills_used`` is seed 003's "number of skill executions until
    successful task completion": the mean episode length of the successful
    episodes (NaN if none); ``mean_episode_length`` averages all episodes.
    """
    if not rows:
        raise ValueError("summarize needs at least one rollout row, got none")
    success = np.array([bool(r["success"]) for r in rows])
    length = np.array([r["episode_length"] for r in rows], dtype=float)
    return {
        "episodes": len(rows),
        "success_rate": float(success.mean()),
        "mean_return": float(np.mean([r["episode_return"] for r in rows])),
        "mean_skills_used": float(length[success].mean()) if success.any() else math.nan,
        "mean_episode_length": float(length.mean()),
        "success_by_radius": success_by_radius([r["hole_radius_m"] for r in rows], success),
    }
