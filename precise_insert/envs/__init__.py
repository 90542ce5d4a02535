"""Gymnasium environments over the Drake insertion station.

Nothing is registered at import: call :func:`register_envs` (idempotent) to
add the ids of :data:`ENV_IDS` to gymnasium's registry, then
``gymnasium.make("precise_insert/Insertion-v0", config=...)``. Importing this
package is cheap; the env classes load on first attribute access.

- :class:`InsertionEnv` (``precise_insert/Insertion-v0``): continuous
  residual over a base policy (seed 002 blend, seed 001 GMR, seed 004 hybrid).
- :class:`DiscreteInsertionEnv` (``precise_insert/DiscreteInsertion-v0``):
  seed 000's five stage actions.
- :class:`SkillEnv` (``precise_insert/Skill-v0``): seed 003's slide-skill parameters.
- :func:`load_env_scenario`: the scenario an env config names, with its
  overrides applied and validated (what the envs build their station from).

:func:`env_factory` returns a picklable zero-argument factory (a
``functools.partial`` of a module-level function) for
``gymnasium.vector.AsyncVectorEnv``.
"""

from __future__ import annotations

import functools
import importlib
from typing import Any

ENV_IDS = (
    "precise_insert/Insertion-v0",
    "precise_insert/DiscreteInsertion-v0",
    "precise_insert/Skill-v0",
)
_ENTRY_POINTS = {
    ENV_IDS[0]: "precise_insert.envs.insertion:InsertionEnv",
    ENV_IDS[1]: "precise_insert.envs.discrete:DiscreteInsertionEnv",
    ENV_IDS[2]: "precise_insert.envs.skill:SkillEnv",
}
_LAZY = {
    "InsertionEnv": "precise_insert.envs.insertion",
    "DiscreteInsertionEnv": "precise_insert.envs.discrete",
    "SkillEnv": "precise_insert.envs.skill",
    "load_env_scenario": "precise_insert.envs._core",
}

__all__ = [
    "ENV_IDS",
    "DiscreteInsertionEnv",
    "InsertionEnv",
    "SkillEnv",
    "env_factory",
    "load_env_scenario",
    "make_env",
    "register_envs",
]


def register_envs() -> tuple[str, ...]:
    """Register :data:`ENV_IDS` with gymnasium (skips ids already registered).

    Returns:
        The registered ids.
    """
    import gymnasium

    for env_id, entry in _ENTRY_POINTS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry, disable_env_checker=True)
    return ENV_IDS


def make_env(env_id: str, config: Any = None, **kwargs: Any):
    """Construct the env of ``env_id`` directly (no registry needed).

    Raises:
        ValueError: unknown id.
    """
    if env_id not in _ENTRY_POINTS:
        raise ValueError(f"env_id must be one of {ENV_IDS}, got {env_id!r}")
    module, name = _ENTRY_POINTS[env_id].split(":")
    cls = getattr(importlib.import_module(module), name)
    return cls(config, **kwargs)


def env_factory(env_id: str, config: Any = None, **kwargs: Any) -> functools.partial:
    """A picklable factory ``f() -> env`` for ``AsyncVectorEnv`` (validates the id now)."""
    if env_id not in _ENTRY_POINTS:
        raise ValueError(f"env_id must be one of {ENV_IDS}, got {env_id!r}")
    return functools.partial(make_env, env_id, config, **kwargs)


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
