"""``env.spec`` that carries the config's episode limit, however the env was made."""

import dataclasses

from gymnasium.envs.registration import EnvSpec


class EpisodeLimitSpec:
    """Mixin for the envs: ``spec.max_episode_steps`` is the config's episode limit.

    ``gymnasium.make`` replaces ``env.unwrapped.spec`` with one whose
    ``max_episode_steps`` is None (the envs truncate themselves, so no
    TimeLimit wrapper is registered); the setter fills in the limit.
    Constructing the env directly (``make_env``) sets a spec too.
    """

    env_id = ""

    def episode_limit(self) -> int:  # pragma: no cover - every env overrides it
        """Policy steps before the "time_limit" truncation."""
        raise NotImplementedError

    @property
    def spec(self) -> EnvSpec | None:
        """The EnvSpec, with ``max_episode_steps`` = :meth:`episode_limit`."""
        return self.__dict__.get("_episode_spec")

    @spec.setter
    def spec(self, value: EnvSpec | None) -> None:
        if value is not None and value.max_episode_steps is None:
            value = dataclasses.replace(value, max_episode_steps=self.episode_limit())
        self.__dict__["_episode_spec"] = value

    def _set_default_spec(self, **kwargs) -> None:
        """A spec that remakes this env: ``kwargs`` are the constructor's arguments."""
        cls = type(self)
        self.spec = EnvSpec(
            id=self.env_id,
            entry_point=f"{cls.__module__}:{cls.__name__}",
            max_episode_steps=self.episode_limit(),
            disable_env_checker=True,
            kwargs=kwargs,
        )
