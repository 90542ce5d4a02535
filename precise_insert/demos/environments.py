"""Environments set up for recording demonstrations (seed 001 continuous, seed 000 discrete).

For InsertionEnv the recorded action is the residual over the env's base
policy, in units of the residual limit: :func:`make_demo_env` uses a zero GMR
base (a mixture whose conditional mean is identically 0) so that the residual
is the whole stage step.
"""

from __future__ import annotations

import numpy as np

from precise_insert.policies.gmr import GmrPolicy

__all__ = [
    "CONTINUOUS_ENV_ID",
    "DISCRETE_ENV_ID",
    "is_discrete",
    "make_demo_env",
    "zero_gmr_policy",
]

CONTINUOUS_ENV_ID = "precise_insert/Insertion-v0"
DISCRETE_ENV_ID = "precise_insert/DiscreteInsertion-v0"


def zero_gmr_policy():
    """A GmrPolicy whose action is identically zero (3 actions over 3 forces).

    One Gaussian with zero mean and identity covariance: the cross-covariance
    of a and s is zero, so the GMR gain is zero and E[a | s] = 0 for every s.
    """
    return GmrPolicy.from_mixture(
        weights=[1.0], means=[np.zeros(6)], covariances=[np.eye(6)], dim_a=3
    )


def make_demo_env(
    env_id: str,
    *,
    scenario: str,
    scenario_overrides: list[str] | tuple[str, ...] = (),
    max_episode_steps: int | None = None,
):
    """An environment set up for recording demonstrations on a stage scenario.

    ``CONTINUOUS_ENV_ID``: InsertionEnv with base policy "gmr" over
    :func:`zero_gmr_policy` and ``residual_limit = gmr_step_limit``, so the
    action is the whole stage step in units of the GMR step bound.
    ``DISCRETE_ENV_ID``: DiscreteInsertionEnv. Other ids raise ValueError.

    Args:
        env_id: one of the two ids above.
        scenario: scenario preset name (a stage task, e.g. pin_header, micro_peg).
        scenario_overrides: ``dotted.key=value`` assignments.
        max_episode_steps: policy steps before truncation; None = env default.
    """
    from precise_insert.configs.envs import DiscreteEnvConfig, InsertionEnvConfig
    from precise_insert.envs import make_env

    overrides = list(scenario_overrides)
    extra = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    if env_id == CONTINUOUS_ENV_ID:
        cfg = InsertionEnvConfig(
            base_policy="gmr", scenario=scenario, scenario_overrides=overrides, **extra
        )
        cfg.residual_limit = list(cfg.gmr_step_limit)
        return make_env(env_id, cfg, gmr_policy=zero_gmr_policy())
    if env_id == DISCRETE_ENV_ID:
        return make_env(
            env_id, DiscreteEnvConfig(scenario=scenario, scenario_overrides=overrides, **extra)
        )
    raise ValueError(
        f"env_id must be {CONTINUOUS_ENV_ID!r} or {DISCRETE_ENV_ID!r} for demonstrations, "
        f"got {env_id!r}"
    )


def is_discrete(env) -> bool:
    """Whether ``env`` takes an action index (DiscreteInsertionEnv)."""
    import gymnasium as gym

    return isinstance(env.action_space, gym.spaces.Discrete)
