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
from precise_insert.learning import registry
from precise_insert.learning.core import LoopConfig, OffPolicyTrainer, seed_everything
from precise_insert.learning.registry import DISCRETE_ID, INSERTION_ID
from precise_insert.learning.replay import ReplayBuffer

__all__ = ["ALGORITHMS", "RUN_FILES", "Run", "RunSpec", "Trained", "build_run", "load_trained",
           "read_spec", "write_spec"]

ALGORITHMS = registry.core_names()
"""The off-policy core's algorithms (:data:`~precise_insert.learning.registry.REGISTRY`)."""
RUN_FILES = ("run.json", "progress.csv", "checkpoints", "final")
"""What a run folder holds, for every learner."""
ZERO_GMR = "zero"
"""``RunSpec.gmr_policy`` of a run without an initial policy (the zero GMR base)."""


@dataclass
class RunSpec:
    """Everything that defines a run (written to ``OUT/run.json``).

    Attributes:
        algorithm: one of :data:`ALGORITHMS`.
        env_id: env id ("" = the algorithm's default).
        scenario: scenario preset of a precise_insert env ("" = the algorithm's default).
        overrides: ``dotted.key=value`` scenario overrides.
        seed: the run's seed.
        demos: demonstration file (dqfd: pretraining data; a GMR base: its fit data).
        gmr_policy: GmrPolicy file of a GMR base (else fitted to ``demos``);
            ``"zero"`` = the zero GMR (no initial policy; give the residual the
            GMR's step limit with ``env.residual_limit``).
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
        seed_env: start the env config from the algorithm's seed-paper settings
            (``configs.seed_defaults.seed_env_defaults``); False = the env
            config's own defaults (an experiment that states its env in ``env``).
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
    seed_env: bool = True

    def __post_init__(self) -> None:
        entry = registry.algorithm(self.algorithm)
        if entry.family != "core":
            raise ValueError(f"{self.algorithm!r} runs on stable-baselines3's loop, not the "
                             f"off-policy core's; choose one of {ALGORITHMS}")
        self.env_id = self.env_id or entry.env_id
        if self.env_id.startswith("precise_insert/") and self.seed_env:
            self.scenario = self.scenario or SEED_SCENARIO.get(self.algorithm, "")
        names = {f.name for f in fields(LoopConfig)}
        unknown = sorted(set(self.loop) - names)
        if unknown:
            raise ValueError(f"unknown loop settings {unknown}")
        self._check_reward()
        self._check_env()
        if entry.check is not None:
            entry.check(self)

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

    def _check_reward(self) -> None:
        if not self.reward:
            return
        from precise_insert.configs.envs import ENV_REWARDS

        if not self.env_id.startswith("precise_insert/"):
            raise ValueError(f"reward applies to precise_insert envs only, not {self.env_id!r}")
        if self.reward not in ENV_REWARDS:
            raise ValueError(f"reward must be one of {ENV_REWARDS}, got {self.reward!r}")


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

    def trainer(self, out_dir: str | Path | None, *, overwrite: bool = False,
                callbacks=()) -> OffPolicyTrainer:
        """The trainer of this run writing to ``out_dir``.

        Args:
            out_dir: run folder (None = no files).
            overwrite: allow a folder that already holds a run (``progress.csv``,
                ``run.json``, ``checkpoints/`` or ``final/``): training starts its
                log over, or resumes it after ``checkpoint.load_checkpoint``.
                Without it such a folder is refused, as ``precise-insert train`` does.
            callbacks: the trainer's callbacks (``f(trainer, event, data)``; see
                :class:`~precise_insert.learning.core.OffPolicyTrainer`), e.g. an
                experiment's test curve or an early stop.

        Raises:
            ValueError: ``out_dir`` holds a run and ``overwrite`` is False.
        """
        if out_dir is not None and not overwrite:
            held = [n for n in RUN_FILES if (Path(out_dir) / n).exists()]
            if held:
                raise ValueError(
                    f"run folder {str(out_dir)!r} already holds a run ({', '.join(held)}); "
                    "choose another folder, or pass overwrite=True to start over or resume in it"
                )
        return OffPolicyTrainer(self.env, self.learner, self.buffer, self.loop, seeds=self.seeds,
                                out_dir=out_dir, radial_force=self.radial_force,
                                callbacks=callbacks)


def write_spec(spec: RunSpec, out_dir: str | Path) -> None:
    """Write ``OUT/run.json`` atomically."""
    from precise_insert.atomic import write_text_atomically

    write_text_atomically(Path(out_dir) / "run.json", json.dumps(asdict(spec), indent=1))


def read_spec(out_dir: str | Path) -> RunSpec:
    """Read ``OUT/run.json``."""
    path = Path(out_dir) / "run.json"
    if not path.exists():
        raise ValueError(f"{str(out_dir)!r} holds no training run (no run.json)")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{str(path)!r} is not readable JSON ({err.msg}, line {err.lineno})"
                         ) from None
    return RunSpec(**data)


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
    if spec.env_id != DISCRETE_ID and spec.seed_env:
        settings.update(seed_env_defaults(spec.algorithm))
    if spec.reward:
        settings["reward"] = spec.reward
    settings.update({k: _nested(cls, k, v, settings.get(k)) for k, v in spec.env.items()})
    return cls(**settings)


def _make_env(spec: RunSpec, entry, demos):
    if spec.env_id in (INSERTION_ID, DISCRETE_ID):
        from precise_insert.envs import make_env

        config = env_config(spec)
        gmr = _gmr(spec, config, demos)
        extra = {"gmr_policy": gmr} if gmr is not None else {}
        return make_env(spec.env_id, config, **extra)
    import gymnasium as gym

    try:
        kwargs = {"max_episode_steps": spec.max_episode_steps} if spec.max_episode_steps else {}
        env = gym.make(spec.env_id, **kwargs)
    except gym.error.Error as err:
        raise ValueError(f"unknown env {spec.env_id!r}: {err}") from None
    if entry.rescale_actions and isinstance(env.action_space, gym.spaces.Box):
        env = gym.wrappers.RescaleAction(env, -1.0, 1.0)
    return env


def _gmr(spec: RunSpec, config, demos):
    """The GMR base of an Insertion-v0 run with ``base_policy="gmr"`` (None otherwise)."""
    from precise_insert.learning import demo_data

    if spec.env_id != INSERTION_ID or getattr(config, "base_policy", "") != "gmr":
        return None
    if spec.gmr_policy == ZERO_GMR:
        from precise_insert.demos import zero_gmr_policy

        return zero_gmr_policy()
    if spec.gmr_policy:
        return demo_data.load_gmr_policy(spec.gmr_policy)
    if demos is None:
        raise ValueError(f"{spec.algorithm} on Insertion-v0 with the GMR base needs "
                         "--gmr-policy FILE or --demos FILE (GMR fit)")
    return demo_data.fit_gmr_policy(demos, seed=spec.seed)


def build_run(spec: RunSpec, *, with_buffer: bool = True) -> Run:
    """Seed everything, build the env, the learner and (optionally) the replay buffer.

    Everything algorithm-specific comes from the spec's
    :class:`~precise_insert.learning.registry.Algorithm` entry.
    """
    import gymnasium as gym

    from precise_insert.learning import demo_data

    entry = registry.algorithm(spec.algorithm)
    seeds = seed_everything(spec.seed)
    demos = demo_data.load_demos(spec.demos) if spec.demos else None
    env = _make_env(spec, entry, demos)
    insertion = spec.env_id == INSERTION_ID
    obs_dim = int(np.prod(env.observation_space.shape))
    space = env.action_space
    discrete = isinstance(space, gym.spaces.Discrete)
    if entry.discrete != discrete:
        raise ValueError(
            f"{spec.algorithm} needs a {'Discrete' if entry.discrete else 'Box'} "
            f"action space; {spec.env_id!r} has {space}"
        )
    a_dim = 1 if discrete else int(np.prod(space.shape))
    if insertion:
        obs_dim += a_dim  # base action appended
    learner = entry.make(obs_dim, space, entry.make_config(spec.learner), env)
    loop = LoopConfig(**{**entry.loop(spec, demos), "base_in_obs": insertion, **spec.loop})
    buffer = None
    if with_buffer:
        n_demo = demos.num_transitions if demos is not None and entry.demo_partition else 0
        buffer = ReplayBuffer(
            spec.buffer_size or entry.buffer_size, (obs_dim,), () if discrete else (a_dim,),
            rng=seeds.buffer_rng, action_dtype=np.int64 if discrete else np.float32,
            demo_capacity=n_demo, priority=entry.priority, extras=entry.replay_extras,
        )
        if n_demo:
            demo_data.fill_demo_partition(buffer, demos)
    return Run(spec, env, learner, buffer, loop, seeds, demo_data.radial_force_fn(env))


@dataclass
class Trained:
    """A trained run folder ready to evaluate (any learner, :func:`load_trained`).

    Attributes:
        env: the run's env, rebuilt.
        policy: the trained policy (``reset(info)``, ``act(obs, info)``;
            :mod:`precise_insert.learning.rollout`).
        seeds: ``seeds(n)`` → the reset seeds of the run's own evaluations.
        radial_force: ``f(obs, info) -> N`` of the logs (None = the default).
        info: algorithm, env_id, scenario, weights (the folder loaded) and
            what else describes the weights (obs_shape, step).
    """

    env: object
    policy: object
    seeds: object
    radial_force: object
    info: dict


def load_trained(out_dir: str | Path) -> Trained:
    """The trained policy of a run folder and its env, for every registered learner.

    Off-policy core runs load ``final/`` (else the newest checkpoint) into the
    learner of ``run.json``'s spec; an entry with a ``load`` (stable-baselines3)
    loads its own way. Either way the seeds are the run's evaluation seeds.

    Raises:
        ValueError: no run.json, an unknown algorithm, or no weights.
        CheckpointError: the weights are damaged (the file named).
    """
    from precise_insert.learning.checkpoint import latest_checkpoint, load_learner
    from precise_insert.learning.core import eval_seeds
    from precise_insert.learning.rollout import LearnerPolicy

    out = Path(out_dir)
    path = out / "run.json"
    if not path.exists():
        raise ValueError(f"{str(out)!r} holds no training run (no run.json)")
    try:
        name = str(json.loads(path.read_text()).get("algorithm", ""))
    except (json.JSONDecodeError, AttributeError) as err:
        raise ValueError(f"{str(path)!r} is not a run's JSON object ({err})") from None
    entry = registry.algorithm(name)
    if entry.load is not None:
        return entry.load(out)
    spec = read_spec(out)
    folder = out / "final" if (out / "final").is_dir() else latest_checkpoint(out)
    if folder is None:
        raise ValueError(f"{str(out)!r} holds no weights (no final/ and no checkpoint)")
    built = build_run(spec, with_buffer=False)
    state = load_learner(built.learner, folder)
    policy = LearnerPolicy(built.learner, base_in_obs=built.loop.base_in_obs,
                           residual_add=built.loop.residual_add)
    return Trained(built.env, policy, lambda n: eval_seeds(spec.seed, n), built.radial_force,
                   {"algorithm": spec.algorithm, "env_id": spec.env_id, "scenario": spec.scenario,
                    "weights": str(folder), "obs_shape": list(state["obs_shape"])})
