"""The algorithm registry: name → learner class, its config class, its env and its run defaults.

Every learner ``precise-insert train`` knows is one :class:`Algorithm` entry
in :data:`REGISTRY`; :func:`precise_insert.learning.runs.build_run` reads the
entry and has no per-algorithm code. To add an algorithm, write its module
(a frozen config dataclass and an
:class:`~precise_insert.learning.core.OffPolicyLearner` subclass with ``act``,
``update``, ``modules``, ``target_pairs``, ``config``) and add one entry
here (docs/ARCHITECTURE.md, "learning", shows the ~50 lines).

The off-policy core's entries (``family="core"``) build a learner with
``make(obs_dim, action_space, config, env)``; the stable-baselines3 entries
(``family="sb3"``) are run by :mod:`precise_insert.learning.sb3_runner` on
SB3's own loop, with the same run folder and ``evaluate``.

Run defaults (``loop``, ``buffer_size``, ``priority``) are the seed papers'
where an entry's default env is a seed task: seed 000's E_threshold = 20 and
8000 pretraining updates, seed 004's 20-step training cycles of 10 iterations
and 300-transition memory, seed 002's b = 500 random steps.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from precise_insert.learning.replay import PrioritySpec

__all__ = ["DISCRETE_ID", "INSERTION_ID", "REGISTRY", "SKILL_ID", "Algorithm", "algorithm",
           "core_names", "names"]

INSERTION_ID = "precise_insert/Insertion-v0"
DISCRETE_ID = "precise_insert/DiscreteInsertion-v0"
SKILL_ID = "precise_insert/Skill-v0"


@dataclass(frozen=True)
class Algorithm:
    """One registered algorithm.

    Attributes:
        name: the ``precise-insert train`` name (also the learner's ``name``,
            which checkpoints carry).
        config: the config dataclass (the SB3 family: an
            :class:`~precise_insert.learning.sb3_config.Sb3Config` over SB3's own
            defaults); ``--set learner.KEY=VALUE`` sets its fields.
        make: ``make(obs_dim, action_space, config, env) -> learner`` (core family).
        env_id: default env id.
        family: "core" (the off-policy core) or "sb3" (stable-baselines3's loop).
        discrete: needs a Discrete action space (else a Box).
        loop: ``loop(spec, demos) -> dict`` of LoopConfig defaults (the spec's
            ``loop`` goes over them).
        buffer_size: default replay capacity, transitions.
        priority: prioritized replay settings, None = uniform.
        replay_extras: named scalar replay fields (name → dtype).
        demo_partition: demonstrations go into the replay's demo partition.
        rescale_actions: on a gymnasium Box env, rescale actions to [−1, 1].
        fixed: config fields the algorithm fixes (an override is refused, named).
        check: ``check(spec)`` algorithm-specific spec checks (may set
            ``spec.learner`` entries, e.g. qg-ddpg's dense mode).
        learner_defaults: config field values over the config's own defaults.
        load: ``load(out_dir) -> runs.Trained`` for a family with its own
            weights format (stable-baselines3); None = the core's checkpoints.
    """

    name: str
    config: type
    make: Callable[..., Any] | None = None
    env_id: str = INSERTION_ID
    family: str = "core"
    discrete: bool = False
    loop: Callable[[Any, Any], dict] = field(default=lambda spec, demos: {})
    buffer_size: int = 1_000_000
    priority: PrioritySpec | None = None
    replay_extras: dict | None = None
    demo_partition: bool = False
    rescale_actions: bool = False
    fixed: tuple[str, ...] = ()
    check: Callable[[Any], None] | None = None
    learner_defaults: dict = field(default_factory=dict)
    load: Callable[[Any], Any] | None = None

    def make_config(self, overrides: dict):
        """The config with :attr:`learner_defaults` and then ``overrides`` (checked)."""
        given = sorted(set(self.fixed) & set(overrides))
        if given:
            raise ValueError(f"{self.name} fixes {given} (one critic, no smoothing, no delay); "
                             "use td3")
        return self.config(**{**self.learner_defaults, **checked_overrides(self.config,
                                                                            overrides)})


def checked_overrides(cls, overrides: dict) -> dict:
    """``overrides`` of a config dataclass, checked: known fields, values of the
    default's kind (a number for a number, a list for a tuple, a string for a string)."""
    by_name = {f.name: f for f in fields(cls)}
    unknown = sorted(set(overrides) - set(by_name))
    if unknown:
        raise ValueError(f"unknown {cls.__name__} settings {unknown}; known: {sorted(by_name)}")
    out = {}
    for key, value in overrides.items():
        value = tuple(value) if isinstance(value, list) else value
        f = by_name[key]
        default = (f.default if f.default is not dataclasses.MISSING
                   else f.default_factory() if f.default_factory is not dataclasses.MISSING
                   else None)
        if not _same_kind(default, value):
            raise ValueError(f"learner setting {key!r} must be {_kind(default)} like its "
                             f"default {default!r}, got {value!r}")
        out[key] = value
    return out


def _kind(default) -> str:
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, int | float):
        return "a number"
    return "a list" if isinstance(default, tuple) else f"a {type(default).__name__}"


def _same_kind(default, value) -> bool:
    if default is None:
        return True
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, int | float):
        return isinstance(value, int | float) and not isinstance(value, bool)
    if isinstance(default, tuple | str):
        return isinstance(value, type(default))
    return True


def _box(cls):
    """``make`` of an actor-critic on a Box: ``cls(obs_dim, low, high, config)``."""

    def make(obs_dim, space, config, env):
        a_dim = int(np.prod(space.shape))
        low = np.broadcast_to(space.low, (a_dim,))
        high = np.broadcast_to(space.high, (a_dim,))
        return cls(obs_dim, low, high, config)

    return make


def _make_dqfd(obs_dim, space, config, env):
    from precise_insert.learning.dqfd import DQfD

    return DQfD(obs_dim, int(space.n), config)


def _make_naf(obs_dim, space, config, env):
    from precise_insert.learning.naf import NAF
    from precise_insert.learning.naf_exploration import fuzzy_baseline_for

    return NAF(obs_dim, int(np.prod(space.shape)), config, baseline_reward=fuzzy_baseline_for(env))


def _dqfd_loop(spec, demos) -> dict:
    # seed 000: 8000 pretraining updates on the demonstrations; E_threshold = 20 episodes
    return dict(batch_size=64, learning_starts=1 if demos is not None else 64,
                pretrain_updates=8000 if demos is not None else 0, learning_starts_episodes=20)


def _td3_loop(spec, demos) -> dict:
    starts = 100 if spec.env_id == INSERTION_ID else 1000
    return dict(batch_size=256, learning_starts=starts,
                random_steps=0 if spec.env_id == INSERTION_ID else starts)


def _seed004_loop(spec, demos) -> dict:
    # seed 004: train after every cycle of 20 steps, 10 iterations
    return dict(batch_size=64, learning_starts=64, train_freq=20, gradient_steps=10)


def _check_qg_ddpg(spec) -> None:
    """The Qgraph's a-priori bounds take every sparse reward in [−1, 0]; its zero-action
    self-loops under a dense reward need the reward of staying (dense mode)."""
    if spec.reward and spec.reward != "sparse":
        if spec.learner.get("dense") is False:
            raise ValueError(
                f"qg-ddpg with the dense reward {spec.reward!r} needs learner.dense=true")
        spec.learner = {**spec.learner, "dense": True}
    if spec.reward in ("", "sparse"):
        for name in ("success_reward", "step_reward", "failure_reward"):
            value = spec.env.get(name)
            if value is not None and not -1.0 <= float(value) <= 0.0:
                raise ValueError(f"qg-ddpg needs env.{name} in [-1, 0] (the Qgraph's "
                                 f"bounds), got {value!r}")


def _load_sb3(out_dir):
    from precise_insert.learning.sb3_runner import load_trained

    return load_trained(out_dir)


def _registry() -> dict[str, Algorithm]:
    from precise_insert.learning.dqfd import DQfDConfig
    from precise_insert.learning.naf import NAFConfig
    from precise_insert.learning.qg_ddpg import QGDDPG, QGDDPGConfig
    from precise_insert.learning.recurrent_td3 import RecurrentTD3, RecurrentTD3Config
    from precise_insert.learning.sb3_config import PpoConfig, SacConfig, Td3Config
    from precise_insert.learning.td3 import DDPG, TD3, DDPGConfig, TD3Config

    ddpg_fixed = ("twin", "policy_delay", "target_noise", "target_noise_clip")
    entries = [
        Algorithm("dqfd", DQfDConfig, _make_dqfd, env_id=DISCRETE_ID, discrete=True,
                  loop=_dqfd_loop, buffer_size=10_000, demo_partition=True,
                  priority=PrioritySpec(alpha=0.4, eps=1e-3, demo_bonus=1.0)),
        Algorithm("naf", NAFConfig, _make_naf, loop=lambda s, d: dict(batch_size=64,
                  learning_starts=64), priority=PrioritySpec(), rescale_actions=True),
        Algorithm("td3", TD3Config, _box(TD3), loop=_td3_loop),
        Algorithm("td3-recurrent", RecurrentTD3Config, _box(RecurrentTD3),
                  # Algorithm 1's b random-policy steps (the paper gives no number)
                  loop=lambda s, d: dict(batch_size=64, learning_starts=500, random_steps=500)),
        Algorithm("ddpg", DDPGConfig, _box(DDPG), loop=_seed004_loop, buffer_size=300,
                  fixed=ddpg_fixed),
        Algorithm("qg-ddpg", QGDDPGConfig, _box(QGDDPG), loop=_seed004_loop, buffer_size=300,
                  replay_extras={"graph_edge": np.int64}, check=_check_qg_ddpg),
        Algorithm("sb3-sac", SacConfig, env_id=SKILL_ID, family="sb3", load=_load_sb3),
        Algorithm("sb3-td3", Td3Config, env_id=SKILL_ID, family="sb3", load=_load_sb3),
        Algorithm("sb3-ppo", PpoConfig, env_id=SKILL_ID, family="sb3", load=_load_sb3),
    ]
    return {a.name: a for a in entries}


REGISTRY: dict[str, Algorithm] = _registry()
"""Every algorithm by name, the off-policy core's first."""


def names() -> tuple[str, ...]:
    """Every registered algorithm name."""
    return tuple(REGISTRY)


def core_names() -> tuple[str, ...]:
    """The names of the off-policy core's algorithms."""
    return tuple(n for n, a in REGISTRY.items() if a.family == "core")


def algorithm(name: str) -> Algorithm:
    """The entry of ``name``.

    Raises:
        ValueError: an unknown name (every known one listed).
    """
    if name not in REGISTRY:
        raise ValueError(f"unknown algorithm {name!r}; choose one of {names()}")
    return REGISTRY[name]
