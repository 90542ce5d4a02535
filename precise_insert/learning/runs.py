"""Training runs: a JSON-able :class:`RunSpec` → env, learner, replay buffer and loop settings.

Default env per algorithm: ``dqfd`` → ``precise_insert/DiscreteInsertion-v0``
on micro_peg (seed 000; network updates wait for E_threshold = 20 finished
episodes, Algorithm 3), ``naf`` → ``precise_insert/Insertion-v0`` with the
GMR base on pin_header and seed 001's hierarchical reward (its adaptive
exploration then gets r^in from
:func:`~precise_insert.learning.naf_exploration.fuzzy_baseline_for`; with
another ``reward`` Δr = 0 and the noise is fixed), ``td3`` → ``precise_insert/Insertion-v0``
residual over its default base policy, ``td3-recurrent`` → Insertion-v0 with
the decaying blend on frame_insert (seed 002), ``ddpg`` / ``qg-ddpg`` →
Insertion-v0 with the hybrid base on shaft_bearing, sparse −1/0 reward and a
300-transition memory (seed 004). Any gymnasium id (``Pendulum-v1``,
``CartPole-v1``) works for toy runs; NAF's actions are rescaled to [−1, 1].
The seed papers' scenarios and env settings come from
:mod:`precise_insert.configs.seed_defaults` (data below every layer).
On Insertion-v0 the learner's observation has ``info["base_action"]``
appended (the env adds the base; the learner and replay hold the residual).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from precise_insert.configs.seed_defaults import SEED_SCENARIO, seed_env_defaults
from precise_insert.learning.core import LoopConfig, OffPolicyTrainer, seed_everything
from precise_insert.learning.replay import PrioritySpec, ReplayBuffer

__all__ = ["ALGORITHMS", "Run", "RunSpec", "build_run", "read_spec", "write_spec"]

ALGORITHMS = ("dqfd", "naf", "td3", "td3-recurrent", "ddpg", "qg-ddpg")
INSERTION_ID = "precise_insert/Insertion-v0"
DISCRETE_ID = "precise_insert/DiscreteInsertion-v0"
_DEFAULT_ENV = {"dqfd": DISCRETE_ID, "naf": INSERTION_ID, "td3": INSERTION_ID,
                "td3-recurrent": INSERTION_ID, "ddpg": INSERTION_ID, "qg-ddpg": INSERTION_ID}


@dataclass
class RunSpec:
    """Everything that defines a run (written to ``OUT/run.json``).

    Attributes:
        algorithm: one of :data:`ALGORITHMS`.
        env_id: env id ("" = the algorithm's default).
        scenario: scenario preset of a precise_insert env ("" = the algorithm's default).
        overrides: ``dotted.key=value`` scenario overrides.
        seed: the run's seed.
        demos: demonstration file (dqfd: pretraining data; naf: GMR fit data).
        gmr_policy: GmrPolicy file of the naf base (else fitted to ``demos``).
        max_episode_steps: env time limit (0 = the env's default).
        reward: a precise_insert env's reward (``configs.envs.ENV_REWARDS``, e.g.
            "pose" for seed 004's dense pose reward; "" = the algorithm's seed
            default). A dense reward on ``qg-ddpg`` sets ``learner.dense``.
        loop: LoopConfig field overrides.
        buffer_size: agent replay capacity (0 = the algorithm's default).
        learner: the algorithm's config field overrides (e.g. ``{"hidden": [64, 64]}``).
        env: env config field overrides of a precise_insert env
            (``InsertionEnvConfig`` / ``DiscreteEnvConfig`` fields, e.g.
            ``{"failure_reward": -100.0}``; a nested config as a dict, e.g.
            ``{"termination": {"force_limit": 80.0}}``), applied over the
            algorithm's seed defaults. The fields above (scenario, overrides,
            max_episode_steps, reward) are set there, not here.
    """

    algorithm: str
    env_id: str = ""
    scenario: str = ""
    overrides: list[str] = field(default_factory=list)
    seed: int = 0
    demos: str = ""
    gmr_policy: str = ""
    max_episode_steps: int = 0
    reward: str = ""
    loop: dict = field(default_factory=dict)
    buffer_size: int = 0
    learner: dict = field(default_factory=dict)
    env: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ValueError(f"unknown algorithm {self.algorithm!r}; choose one of {ALGORITHMS}")
        self.env_id = self.env_id or _DEFAULT_ENV[self.algorithm]
        if self.env_id.startswith("precise_insert/"):
            self.scenario = self.scenario or SEED_SCENARIO[self.algorithm]
        names = {f.name for f in fields(LoopConfig)}
        unknown = sorted(set(self.loop) - names)
        if unknown:
            raise ValueError(f"unknown loop settings {unknown}")
        self._check_reward()
        self._check_env()

    def _check_env(self) -> None:
        if not self.env:
            return
        if not isinstance(self.env, dict):
            raise TypeError(f"env must be a dict of env config fields, got {self.env!r}")
        if self.env_id not in (INSERTION_ID, DISCRETE_ID):
            raise ValueError(f"env settings apply to {INSERTION_ID} and {DISCRETE_ID} only, "
                             f"not {self.env_id!r}")
        cls = _env_config_class(self.env_id)
        names = {f.name for f in fields(cls)} - set(_SPEC_ENV_FIELDS)
        given = sorted(set(self.env) & set(_SPEC_ENV_FIELDS))
        if given:
            raise ValueError(f"env settings {given} are RunSpec fields (scenario, overrides, "
                             f"max_episode_steps, reward): set them there")
        unknown = sorted(set(self.env) - names)
        if unknown:
            raise ValueError(f"unknown {cls.__name__} settings {unknown}; known: {sorted(names)}")
        if self.algorithm == "qg-ddpg" and self.reward in ("", "sparse"):
            # QG-DDPG's a-priori Q bounds take every sparse reward in [-1, 0]
            for name in ("success_reward", "step_reward", "failure_reward"):
                value = self.env.get(name)
                if value is not None and not -1.0 <= float(value) <= 0.0:
                    raise ValueError(f"qg-ddpg needs env.{name} in [-1, 0] (the Qgraph's "
                                     f"bounds), got {value!r}")

    def _check_reward(self) -> None:
        if not self.reward:
            return
        from precise_insert.configs.envs import ENV_REWARDS

        if not self.env_id.startswith("precise_insert/"):
            raise ValueError(f"reward applies to precise_insert envs only, not {self.env_id!r}")
        if self.reward not in ENV_REWARDS:
            raise ValueError(f"reward must be one of {ENV_REWARDS}, got {self.reward!r}")
        if self.algorithm == "qg-ddpg" and self.reward != "sparse":
            # The Qgraph's zero-action self-loops need the reward of staying: dense mode.
            if self.learner.get("dense") is False:
                raise ValueError(
                    f"qg-ddpg with the dense reward {self.reward!r} needs learner.dense=true"
                )
            self.learner = {**self.learner, "dense": True}


@dataclass
class Run:
    """A built run: env, learner, buffer, loop settings and seeds."""

    spec: RunSpec
    env: object
    learner: object
    buffer: ReplayBuffer | None
    loop: LoopConfig
    seeds: object
    radial_force: object

    def trainer(self, out_dir: str | Path | None, *, overwrite: bool = False) -> OffPolicyTrainer:
        """The trainer of this run writing to ``out_dir``.

        Args:
            out_dir: run folder (None = no files).
            overwrite: allow a folder that already holds a run (``progress.csv``,
                ``run.json``, ``checkpoints/`` or ``final/``): training starts its
                log over, or resumes it after ``checkpoint.load_checkpoint``.
                Without it such a folder is refused, as ``precise-insert train`` does.

        Raises:
            ValueError: ``out_dir`` holds a run and ``overwrite`` is False.
        """
        if out_dir is not None and not overwrite:
            held = [n for n in ("progress.csv", "run.json", "checkpoints", "final")
                    if (Path(out_dir) / n).exists()]
            if held:
                raise ValueError(
                    f"run folder {str(out_dir)!r} already holds a run ({', '.join(held)}); "
                    "choose another folder, or pass overwrite=True to start over or resume in it"
                )
        return OffPolicyTrainer(self.env, self.learner, self.buffer, self.loop, seeds=self.seeds,
                                out_dir=out_dir, radial_force=self.radial_force)


def write_spec(spec: RunSpec, out_dir: str | Path) -> None:
    """Write ``OUT/run.json`` atomically."""
    from precise_insert.atomic import write_text_atomically

    write_text_atomically(Path(out_dir) / "run.json", json.dumps(asdict(spec), indent=1))


def read_spec(out_dir: str | Path) -> RunSpec:
    """Read ``OUT/run.json``."""
    path = Path(out_dir) / "run.json"
    if not path.exists():
        raise ValueError(f"{str(out_dir)!r} holds no training run (no run.json)")
    return RunSpec(**json.loads(path.read_text()))


_SPEC_ENV_FIELDS = ("scenario", "scenario_overrides", "max_episode_steps", "reward")


def _env_config_class(env_id: str):
    from precise_insert.configs.envs import DiscreteEnvConfig, InsertionEnvConfig

    return DiscreteEnvConfig if env_id == DISCRETE_ID else InsertionEnvConfig


def _nested(cls, name: str, value, base):
    """A dict for a nested config field replaces those fields of ``base`` (the seed
    default, else the field's default config); unknown keys are named."""
    import dataclasses
    import typing

    hint = typing.get_type_hints(cls).get(name)
    if not isinstance(value, dict) or not hasattr(hint, "__dataclass_fields__"):
        return value
    known = {f.name for f in fields(hint)}
    unknown = sorted(set(value) - known)
    if unknown:
        raise ValueError(f"unknown env.{name} settings {unknown}; known: {sorted(known)}")
    return dataclasses.replace(base if base is not None else hint(), **value)


def env_config(spec: RunSpec):
    """The env config of a precise_insert run: seed defaults, then ``spec.env``."""
    cls = _env_config_class(spec.env_id)
    settings = dict(scenario=spec.scenario, scenario_overrides=list(spec.overrides))
    if spec.max_episode_steps:
        settings["max_episode_steps"] = spec.max_episode_steps
    if spec.env_id != DISCRETE_ID:
        settings.update(seed_env_defaults(spec.algorithm))
    if spec.reward:
        settings["reward"] = spec.reward
    settings.update({k: _nested(cls, k, v, settings.get(k)) for k, v in spec.env.items()})
    return cls(**settings)


def _make_env(spec: RunSpec, gmr):
    if spec.env_id in (INSERTION_ID, DISCRETE_ID):
        from precise_insert.envs import make_env

        extra = {"gmr_policy": gmr} if gmr is not None else {}
        return make_env(spec.env_id, env_config(spec), **extra)
    import gymnasium as gym

    try:
        kwargs = {"max_episode_steps": spec.max_episode_steps} if spec.max_episode_steps else {}
        env = gym.make(spec.env_id, **kwargs)
    except gym.error.Error as err:
        raise ValueError(f"unknown env {spec.env_id!r}: {err}") from None
    if spec.algorithm == "naf" and isinstance(env.action_space, gym.spaces.Box):
        env = gym.wrappers.RescaleAction(env, -1.0, 1.0)
    return env


def _gmr(spec: RunSpec, demos):
    from precise_insert.learning import demo_data

    if spec.algorithm != "naf" or spec.env_id != INSERTION_ID:
        return None
    if spec.gmr_policy:
        return demo_data.load_gmr_policy(spec.gmr_policy)
    if demos is None:
        raise ValueError("naf on Insertion-v0 needs --gmr-policy FILE or --demos FILE (GMR fit)")
    return demo_data.fit_gmr_policy(demos, seed=spec.seed)


def build_run(spec: RunSpec, *, with_buffer: bool = True) -> Run:
    """Seed everything, build the env, the learner and (optionally) the replay buffer."""
    import gymnasium as gym

    from precise_insert.learning import demo_data

    seeds = seed_everything(spec.seed)
    demos = demo_data.load_demos(spec.demos) if spec.demos else None
    env = _make_env(spec, _gmr(spec, demos))
    insertion = spec.env_id == INSERTION_ID
    obs_dim = int(np.prod(env.observation_space.shape))
    space = env.action_space
    discrete = isinstance(space, gym.spaces.Discrete)
    if (spec.algorithm == "dqfd") != discrete:
        raise ValueError(
            f"{spec.algorithm} needs a {'Discrete' if spec.algorithm == 'dqfd' else 'Box'} "
            f"action space; {spec.env_id!r} has {space}"
        )
    a_dim = 1 if discrete else int(np.prod(space.shape))
    if insertion:
        obs_dim += a_dim  # base action appended
    loop_kw, learner, capacity, priority = _algorithm(spec, obs_dim, space, a_dim, demos, env)
    loop_kw.update(base_in_obs=insertion)
    loop_kw.update(spec.loop)
    loop = LoopConfig(**loop_kw)
    buffer = None
    if with_buffer:
        n_demo = demos.num_transitions if demos is not None and spec.algorithm == "dqfd" else 0
        buffer = ReplayBuffer(
            spec.buffer_size or capacity, (obs_dim,), () if discrete else (a_dim,),
            rng=seeds.buffer_rng, action_dtype=np.int64 if discrete else np.float32,
            demo_capacity=n_demo, priority=priority,
            extras={"graph_edge": np.int64} if spec.algorithm == "qg-ddpg" else None,
        )
        if n_demo:
            demo_data.fill_demo_partition(buffer, demos)
    return Run(spec, env, learner, buffer, loop, seeds, demo_data.radial_force_fn(env))


def _overrides(cls, overrides: dict) -> dict:
    """``overrides`` of a learner config dataclass, checked: known fields, values of the
    default's kind (a number for a number, a list for a tuple, a string for a string)."""
    import dataclasses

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


def _config(cls, overrides: dict):
    return cls(**_overrides(cls, overrides))


def _algorithm(spec: RunSpec, obs_dim, space, a_dim, demos, env):
    if spec.algorithm == "dqfd":
        from precise_insert.learning.dqfd import DQfD, DQfDConfig

        learner = DQfD(obs_dim, int(space.n), _config(DQfDConfig, spec.learner))
        pre = 8000 if demos is not None else 0
        loop = dict(batch_size=64, learning_starts=1 if demos is not None else 64,
                    pretrain_updates=pre, learning_starts_episodes=20)  # E_threshold
        return loop, learner, 10000, PrioritySpec(alpha=0.4, eps=1e-3, demo_bonus=1.0)
    if spec.algorithm == "naf":
        from precise_insert.learning.naf import NAF, NAFConfig
        from precise_insert.learning.naf_exploration import fuzzy_baseline_for

        learner = NAF(obs_dim, a_dim, _config(NAFConfig, spec.learner),
                      baseline_reward=fuzzy_baseline_for(env))
        return dict(batch_size=64, learning_starts=64), learner, 1_000_000, PrioritySpec()
    from precise_insert.learning.td3 import TD3, TD3Config

    low, high = np.broadcast_to(space.low, (a_dim,)), np.broadcast_to(space.high, (a_dim,))
    if spec.algorithm != "td3":
        return _seed_algorithm(spec, obs_dim, low, high)
    learner = TD3(obs_dim, low, high, _config(TD3Config, spec.learner))
    starts = 100 if spec.env_id == INSERTION_ID else 1000
    rand = 0 if spec.env_id == INSERTION_ID else starts
    return dict(batch_size=256, learning_starts=starts, random_steps=rand), learner, 1_000_000, None


def _seed_algorithm(spec: RunSpec, obs_dim, low, high):
    """td3-recurrent (seed 002), ddpg and qg-ddpg (seed 004) with their seeds' settings."""
    if spec.algorithm == "td3-recurrent":
        from precise_insert.learning.recurrent_td3 import RecurrentTD3, RecurrentTD3Config

        learner = RecurrentTD3(obs_dim, low, high, _config(RecurrentTD3Config, spec.learner))
        b = 500  # Algorithm 1's b random-policy steps (the paper gives no number)
        return dict(batch_size=64, learning_starts=b, random_steps=b), learner, 1_000_000, None
    from precise_insert.learning.qg_ddpg import QGDDPG, QGDDPGConfig, seed004_ddpg_config
    from precise_insert.learning.td3 import TD3, TD3Config

    # seed 004: train after every cycle of 20 steps, 10 iterations; memory 300 transitions
    loop = dict(batch_size=64, learning_starts=64, train_freq=20, gradient_steps=10)
    if spec.algorithm == "ddpg":
        config = seed004_ddpg_config(**_overrides(TD3Config, spec.learner))
        learner = TD3(obs_dim, low, high, config)
        learner.name = "ddpg"
        return loop, learner, 300, None
    learner = QGDDPG(obs_dim, low, high, _config(QGDDPGConfig, spec.learner))
    return loop, learner, 300, None
