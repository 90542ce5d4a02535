"""SAC / TD3 / PPO from stable-baselines3 on seed 003's skill environment.

stable-baselines3 is used unchanged; this module builds the three learners
with seed 003's defaults (:mod:`precise_insert.learning.sb3_config`), runs
them for a number of env steps (skill executions on ``Skill-v0``) into an
output directory, and evaluates them.

Run directory::

    run.json                 algorithm, learner config, run settings, env, seed
    progress.csv             one row per finished training episode (PROGRESS columns)
    evaluations.csv          one row per evaluation (every ``eval_every`` steps)
    evaluation_episodes.csv  one row per evaluation rollout
    checkpoints/step_N/      model.zip, replay_buffer.pkl (SAC/TD3), state.json

Evaluation (seed 003 §IV-B): every ``eval_every`` = 200 env steps, five
deterministic-policy rollouts on the fixed reset seeds ``eval_seed + i`` (so
every evaluation of a run sees the same five hole positions) on a second env
instance; the training env and all RNGs are untouched by it.

Checkpoints and resume. A checkpoint falls due every ``checkpoint_every``
steps and is written at the next point where (a) SB3 has finished the
update of the last step and (b) the last step ended an episode: the replay
buffer then holds every transition, the env has just been reset for the next
episode, and the env's generator is stored as it was *before* that reset, so
that the reset SB3 makes on resume draws the same start (a Drake simulation
cannot be snapshotted mid-episode, but an episode start is a pure function of
the env's generator). Resuming from such a checkpoint reproduces the
uninterrupted run bitwise on CPU (same weights, same progress rows), which
the runner checks by comparing the reset observation with the stored one
(``resume_exact`` in the result). PPO is checkpointed between rollouts
instead (SB3 neither saves nor can resume a partial rollout); if the last
step did not end an episode the episode in progress is abandoned on resume
and the run differs from an uninterrupted one from there on
(``exact_resume: false`` in ``state.json``). The last checkpoint, at the end
of training, is exact only if the run ended on an episode boundary.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import os
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from precise_insert.atomic import write_text_atomically
from precise_insert.learning import sb3_checkpoint as ckpt
from precise_insert.learning.sb3_config import (
    ALGORITHMS,
    check_algorithm,
    config_from_dict,
    config_to_dict,
    make_learner_config,
)
from precise_insert.learning.sb3_evaluate import RADIUS_BUCKETS, rollout, summarize

__all__ = [
    "ALGORITHMS",
    "DEFAULT_ENV_ID",
    "RunSettings",
    "evaluate_run",
    "progress_columns",
    "train",
    "write_csv_rows",
]

DEFAULT_ENV_ID = "precise_insert/Skill-v0"
PROGRESS_BASE = (
    "step",
    "episode",
    "episode_return",
    "episode_length",
    "success",
    "max_radial_force_N",
)
LOSS_KEYS = {
    "sb3-sac": ("actor_loss", "critic_loss", "ent_coef", "ent_coef_loss"),
    "sb3-td3": ("actor_loss", "critic_loss"),
    "sb3-ppo": (
        "loss",
        "policy_gradient_loss",
        "value_loss",
        "entropy_loss",
        "approx_kl",
        "clip_fraction",
        "explained_variance",
    ),
}
EVAL_COLUMNS = (
    "step",
    "evaluation",
    "mean_return",
    "success_rate",
    "mean_skills_used",
    "mean_episode_length",
    *(f"success_{name}" for name, _ in RADIUS_BUCKETS),
)
EVAL_EPISODE_COLUMNS = (
    "step",
    "evaluation",
    "seed",
    "hole_offset_x_m",
    "hole_offset_y_m",
    "hole_radius_m",
    "episode_return",
    "episode_length",
    "success",
    "max_radial_force_N",
    "end_reason",
)
_FILES = {
    "progress": "progress.csv",
    "evaluations": "evaluations.csv",
    "evaluation_episodes": "evaluation_episodes.csv",
}


@dataclass
class RunSettings:
    """How long, how often and where a run evaluates and checkpoints.

    Attributes:
        checkpoint_every: env steps between checkpoints (see the module docstring).
        keep_checkpoints: newest checkpoints kept on disk.
        eval_every: env steps between evaluations (seed 003: 200 skill
            executions); 0 disables evaluation.
        eval_episodes: rollouts per evaluation (seed 003: 5).
        eval_seed: reset seed of the first evaluation rollout; rollout i uses
            ``eval_seed + i``, the same for every evaluation of the run.
        torch_threads: ``torch.set_num_threads`` for the run (1 keeps runs on a
            shared machine reproducible and polite).
    """

    checkpoint_every: int = 1000
    keep_checkpoints: int = 2
    eval_every: int = 200
    eval_episodes: int = 5
    eval_seed: int = 1_000_000
    torch_threads: int = 1

    def validate(self) -> RunSettings:
        """Raise ValueError naming the field and quoting the value; returns self."""
        lows = {
            "checkpoint_every": 1,
            "keep_checkpoints": 1,
            "eval_every": 0,
            "eval_episodes": 1,
            "eval_seed": 0,
            "torch_threads": 1,
        }
        for name, low in lows.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"run.{name} must be an integer ≥ {low}, got {value!r}")
        return self


def progress_columns(algorithm: str) -> tuple[str, ...]:
    """Columns of ``progress.csv`` for ``algorithm`` (losses as SB3 logs them)."""
    return (*PROGRESS_BASE, *LOSS_KEYS[check_algorithm(algorithm)], "updates_per_s")


def write_csv_rows(
    path: Path, columns: Sequence[str], rows: Sequence[dict], *, keep_rows: int | None = None
) -> None:
    """The one CSV writer of the runner: append ``rows`` to ``path`` (header if new).

    With ``keep_rows`` the file is first cut, atomically, to its header and
    first ``keep_rows`` rows (used on resume). Each append is flushed and
    fsynced. Floats are written with ``repr`` (round-trip exact), bools as 0/1,
    missing values as ``nan``.

    Raises:
        ValueError: a row has a key that is not a column.
    """
    path = Path(path)
    header = ",".join(columns)
    if keep_rows is not None and path.exists():
        lines = path.read_text().splitlines()
        write_text_atomically(path, "\n".join(lines[: 1 + keep_rows]) + "\n")
    if not path.exists():
        write_text_atomically(path, header + "\n")
    if not rows:
        return
    with open(path, "a", encoding="utf-8") as f:
        for row in rows:
            extra = sorted(set(row) - set(columns))
            if extra:
                raise ValueError(f"row has keys {extra} that are not columns of {path.name}")
            f.write(",".join(_cell(row.get(c, math.nan)) for c in columns) + "\n")
        f.flush()
        os.fsync(f.fileno())


def _cell(value) -> str:
    if isinstance(value, bool | np.bool_):
        return "1" if value else "0"
    if isinstance(value, float | np.floating):
        return repr(float(value))
    text = str(value)
    if "," in text or "\n" in text:
        raise ValueError(f"CSV cell must not contain ',' or a newline, got {text!r}")
    return text


# --------------------------------------------------------------------------- env
class _EpisodeTracker(gym.Wrapper):
    """Sums each episode, remembers the env generator before each reset, rejects NaN actions."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.rng_before_reset = None
        self._begin({})

    def reset(self, **kwargs):
        self.rng_before_reset = dict(self.env.unwrapped.np_random.bit_generator.state)
        obs, info = self.env.reset(**kwargs)
        self._begin(info)
        return obs, info

    def step(self, action):
        if not np.all(np.isfinite(action)):
            raise FloatingPointError(f"the learner produced a non-finite action {action!r}")
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(reward)
        self._length += 1
        f = float(info.get("max_radial_force", math.nan))
        self._f_max = f if math.isnan(self._f_max) else max(self._f_max, f)
        if terminated or truncated:
            info = dict(info)
            info["runner_episode"] = {
                "episode_return": self._return,
                "episode_length": self._length,
                "success": bool(info.get("is_success", False)),
                "max_radial_force_N": self._f_max,
            }
        return obs, reward, terminated, truncated, info

    def _begin(self, info: dict) -> None:
        self._return, self._length, self._f_max = 0.0, 0, math.nan


def _make_env(env_spec: dict) -> gym.Env:
    """Build the env described by ``run.json``'s "env" entry."""
    env_id = env_spec["id"]
    if env_id.startswith("precise_insert/"):
        from precise_insert.envs import make_env

        return make_env(env_id, _load_env_config(env_spec))
    return gym.make(env_id, **env_spec.get("kwargs", {}))


def _env_spec(env_id: str, env_config: Any) -> dict:
    if not isinstance(env_id, str) or not env_id:
        raise ValueError(f"env_id must be a gymnasium id, got {env_id!r}")
    if env_id.startswith("precise_insert/"):
        from precise_insert.envs import ENV_IDS

        if env_id not in ENV_IDS:
            raise ValueError(f"env_id must be one of {ENV_IDS} or a gymnasium id, got {env_id!r}")
        if env_config is None:
            return {"id": env_id}
        if not dataclasses.is_dataclass(env_config) or isinstance(env_config, type):
            raise TypeError(f"env_config must be an env config dataclass, got {env_config!r}")
        from pydrake.common.yaml import yaml_dump_typed

        cls = type(env_config)
        return {
            "id": env_id,
            "config_class": f"{cls.__module__}:{cls.__qualname__}",
            "config_yaml": yaml_dump_typed(env_config),
        }
    if env_config is not None and not isinstance(env_config, dict):
        raise TypeError(f"env_config of a gymnasium id must be a kwargs dict, got {env_config!r}")
    return {"id": env_id, "kwargs": dict(env_config or {})}


def _load_env_config(env_spec: dict):
    if "config_class" not in env_spec:
        return None
    module, name = env_spec["config_class"].split(":")
    if not module.startswith("precise_insert."):
        raise ValueError(f"env config class must live in precise_insert, got {module!r}")
    from pydrake.common.yaml import yaml_load_typed

    cls = getattr(importlib.import_module(module), name)
    return yaml_load_typed(schema=cls, data=env_spec["config_yaml"])


# ----------------------------------------------------------------------- learner
def _algorithm_class(algorithm: str):
    from stable_baselines3 import PPO, SAC, TD3

    return {"sb3-sac": SAC, "sb3-td3": TD3, "sb3-ppo": PPO}[algorithm]


def _build_model(algorithm: str, config, venv, seed: int):
    kwargs = config.sb3_kwargs()
    if algorithm == "sb3-td3" and config.action_noise_sigma > 0:
        from stable_baselines3.common.noise import NormalActionNoise

        n = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(
            np.zeros(n), np.full(n, config.action_noise_sigma)
        )
    return _algorithm_class(algorithm)("MlpPolicy", venv, seed=seed, verbose=0, **kwargs)


def _loss_logger(keys: Sequence[str]):
    from stable_baselines3.common.logger import Logger

    class LossRecorder(Logger):
        """SB3 logger that also averages the watched ``train/*`` values between reads."""

        def __init__(self) -> None:
            super().__init__(folder=None, output_formats=[])
            self._sums = dict.fromkeys(keys, 0.0)
            self._counts = dict.fromkeys(keys, 0)

        def record(self, key, value, exclude=None) -> None:
            super().record(key, value, exclude)
            name = key.removeprefix("train/")
            if key.startswith("train/") and name in self._sums:
                self._sums[name] += float(value)
                self._counts[name] += 1

        def pending(self) -> dict:
            """Sums and counts not yet taken (for checkpoints)."""
            return {"sums": dict(self._sums), "counts": dict(self._counts)}

        def restore(self, pending: dict) -> None:
            self._sums, self._counts = dict(pending["sums"]), dict(pending["counts"])

        def take(self) -> dict:
            out = {
                k: self._sums[k] / self._counts[k] if self._counts[k] else math.nan
                for k in self._sums
            }
            self._sums = dict.fromkeys(keys, 0.0)
            self._counts = dict.fromkeys(keys, 0)
            return out

    return LossRecorder()


# ---------------------------------------------------------------------- callback
def _callback_class():
    from stable_baselines3.common.callbacks import BaseCallback

    class RunCallback(BaseCallback):
        """Progress rows, evaluations and checkpoints at the points the module docstring names."""

        def __init__(self, run: _Run) -> None:
            super().__init__(verbose=0)
            self.run = run

        def _on_training_start(self) -> None:
            self.run.on_training_start(self.model)

        def _on_rollout_start(self) -> None:
            self.run.after_update(self.model, final=False)

        def _on_rollout_end(self) -> None:
            self.run.t_rollout_end = time.perf_counter()

        def _on_step(self) -> bool:
            self.run.on_step(self.model, self.locals["infos"], self.locals["dones"])
            return True

        def _on_training_end(self) -> None:
            self.run.after_update(self.model, final=True)

    return RunCallback


class _Run:
    """The runner's mutable state during ``model.learn`` (counters are checkpointed)."""

    def __init__(self, *, algorithm, out, settings, env_spec, tracker, logger, counters) -> None:
        self.algorithm, self.out, self.settings = algorithm, out, settings
        self.env_spec, self.tracker, self.logger = env_spec, tracker, logger
        self.c = counters  # episodes, next_eval, next_checkpoint, rows per file, evaluations
        self.columns = progress_columns(algorithm)
        self.on_policy = algorithm == "sb3-ppo"
        self.t_rollout_end: float | None = None
        self.train_seconds, self.updates_at_row, self.train_seconds_at_row = 0.0, None, 0.0
        self.last_done = False
        self.eval_env = None
        self.expected_obs = None
        self.resume_exact: bool | None = None
        self.last_checkpoint: Path | None = None

    # hooks ------------------------------------------------------------------
    def on_training_start(self, model) -> None:
        if self.updates_at_row is None:
            self.updates_at_row = model._n_updates
        if self.expected_obs is not None:
            obs = np.asarray(model._last_obs, dtype=float)
            self.resume_exact = bool(np.array_equal(obs, self.expected_obs))
            if not self.resume_exact:
                warnings.warn(
                    "resumed env reset differs from the checkpoint's; the resumed run "
                    "will not reproduce the uninterrupted one",
                    stacklevel=2,
                )

    def on_step(self, model, infos, dones) -> None:
        self.last_done = bool(dones[0])
        summary = infos[0].get("runner_episode")
        if summary is not None:
            self.c["episodes"] += 1
            self._write_progress(model, summary)
        every = self.settings.eval_every
        if every and model.num_timesteps >= self.c["next_eval"]:
            self.evaluate(model)
            self.c["next_eval"] = (model.num_timesteps // every + 1) * every

    def after_update(self, model, *, final: bool) -> None:
        if self.t_rollout_end is not None:
            self.train_seconds += time.perf_counter() - self.t_rollout_end
            self.t_rollout_end = None
        due = model.num_timesteps >= self.c["next_checkpoint"]
        if final or (due and (self.last_done or self.on_policy)):
            self.checkpoint(model)
            every = self.settings.checkpoint_every
            self.c["next_checkpoint"] = (model.num_timesteps // every + 1) * every

    # work -------------------------------------------------------------------
    def _write_progress(self, model, summary: dict) -> None:
        updates = model._n_updates - self.updates_at_row
        seconds = self.train_seconds - self.train_seconds_at_row
        row = {
            "step": model.num_timesteps,
            "episode": self.c["episodes"],
            **summary,
            **self.logger.take(),
            "updates_per_s": updates / seconds if updates and seconds > 0 else math.nan,
        }
        self.updates_at_row, self.train_seconds_at_row = model._n_updates, self.train_seconds
        self._append("progress", self.columns, [row])

    def evaluate(self, model) -> None:
        if self.eval_env is None:
            self.eval_env = _make_env(self.env_spec)
        s = self.settings
        rows = [rollout(model, self.eval_env, s.eval_seed + i) for i in range(s.eval_episodes)]
        self.c["evaluations"] += 1
        k, step = self.c["evaluations"], model.num_timesteps
        result = summarize(rows)
        table = {f"success_{n}": v["success_rate"] for n, v in result["success_by_radius"].items()}
        row = {"step": step, "evaluation": k, **{c: result[c] for c in EVAL_COLUMNS[2:6]}, **table}
        self._append("evaluations", EVAL_COLUMNS, [row])
        self._append(
            "evaluation_episodes",
            EVAL_EPISODE_COLUMNS,
            [{"step": step, "evaluation": k, **r} for r in rows],
        )

    def checkpoint(self, model) -> None:
        exact = self.last_done
        env_rng = (
            self.tracker.rng_before_reset
            if exact
            else dict(self.tracker.unwrapped.np_random.bit_generator.state)
        )
        state = {
            "num_timesteps": int(model.num_timesteps),
            "counters": dict(self.c),
            "exact_resume": exact,
            "last_obs": np.asarray(model._last_obs).tolist(),
            "since_last_row": {
                "losses": self.logger.pending(),
                "updates_at_row": int(self.updates_at_row),
                "train_seconds": self.train_seconds - self.train_seconds_at_row,
            },
            "rng": ckpt.capture_rng(model, env_rng),
        }
        self.last_checkpoint = ckpt.save_checkpoint(
            root=self.out / "checkpoints",
            model=model,
            state=state,
            with_replay=not self.on_policy,
            keep=self.settings.keep_checkpoints,
        )

    def _append(self, name: str, columns, rows) -> None:
        write_csv_rows(self.out / _FILES[name], columns, rows)
        self.c[f"rows_{name}"] += len(rows)


# --------------------------------------------------------------------------- API
def train(
    algorithm: str,
    *,
    out_dir: str | Path,
    total_steps: int,
    seed: int = 0,
    learner_overrides: Sequence[str] = (),
    env_id: str = DEFAULT_ENV_ID,
    env_config: Any = None,
    settings: RunSettings | None = None,
    resume: bool = False,
    env_factory: Callable[[], gym.Env] | None = None,
) -> dict:
    """Train an SB3 learner for ``total_steps`` env steps into ``out_dir`` (see module docstring).

    Args:
        algorithm: "sb3-sac", "sb3-td3" or "sb3-ppo".
        out_dir: run directory; must not hold a run unless ``resume``.
        total_steps: env steps (skill executions) the run ends at, counted
            from the run's start (a resumed run trains the remainder).
        seed: seeds SB3 (numpy, torch, Python, action space) and the first
            env reset.
        learner_overrides: ``learner.KEY=VALUE`` strings on seed 003's defaults.
        env_id: a ``precise_insert/…`` id or any gymnasium id.
        env_config: the env's config dataclass (precise_insert ids) or gymnasium
            ``make`` kwargs (other ids); stored in ``run.json``.
        settings: checkpoint/evaluation settings (defaults: :class:`RunSettings`).
        resume: continue from the newest checkpoint of ``out_dir``; algorithm,
            learner config, env and seed come from ``run.json`` and must not
            contradict the arguments (``total_steps`` and ``settings`` may change).
        env_factory: builds the training env instead of ``env_id`` (tests);
            evaluations still use ``env_id``.

    Returns:
        ``{"run_dir", "algorithm", "steps", "episodes", "evaluations",
        "checkpoint", "resumed_from", "resume_exact"}``.

    Raises:
        ValueError/TypeError: bad argument (named, value quoted).
    """
    check_algorithm(algorithm)
    _check_int("total_steps", total_steps, 1)
    _check_int("seed", seed, 0)
    settings = (settings or RunSettings()).validate()
    out = Path(out_dir)
    config = make_learner_config(algorithm, learner_overrides)
    spec = _env_spec(env_id, env_config)
    if resume:
        stored = _read_run(out)
        _check_same(
            stored,
            algorithm=algorithm,
            seed=seed,
            env=spec,
            learner=config_to_dict(config),
            overrides=learner_overrides,
        )
        config = config_from_dict(algorithm, stored["learner"])
        start = ckpt.latest_checkpoint(out / "checkpoints")
        if start is None:
            raise ValueError(f"out_dir {str(out)!r} holds no complete checkpoint to resume from")
    else:
        if (out / "run.json").exists():
            raise ValueError(
                f"out_dir {str(out)!r} already holds a run; pass resume=True or "
                "choose another directory"
            )
        out.mkdir(parents=True, exist_ok=True)
        write_text_atomically(
            out / "run.json",
            json.dumps(
                {
                    "algorithm": algorithm,
                    "seed": seed,
                    "env": spec,
                    "learner": config_to_dict(config),
                    "settings": dataclasses.asdict(settings),
                    "sb3_version": _sb3_version(),
                },
                indent=2,
            ),
        )
        start = None
    torch.set_num_threads(settings.torch_threads)
    from stable_baselines3.common.vec_env import DummyVecEnv

    tracker = _EpisodeTracker(env_factory() if env_factory else _make_env(spec))
    venv = DummyVecEnv([lambda: tracker])
    logger = _loss_logger(LOSS_KEYS[algorithm])
    if start is None:
        model = _build_model(algorithm, config, venv, seed)
        counters = {
            "episodes": 0,
            "evaluations": 0,
            "next_eval": settings.eval_every,
            "next_checkpoint": settings.checkpoint_every,
            **{f"rows_{n}": 0 for n in _FILES},
        }
        state = None
    else:
        model, state = _load_model(algorithm, config, start, venv, tracker, seed)
        counters = state["counters"]
        for name, file in _FILES.items():
            if (out / file).exists():
                write_csv_rows(out / file, (), [], keep_rows=counters[f"rows_{name}"])
    model.set_logger(logger)
    run = _Run(
        algorithm=algorithm,
        out=out,
        settings=settings,
        env_spec=spec,
        tracker=tracker,
        logger=logger,
        counters=counters,
    )
    if state is not None:
        since = state["since_last_row"]
        logger.restore(since["losses"])
        run.updates_at_row, run.train_seconds_at_row = (
            since["updates_at_row"],
            -since["train_seconds"],
        )
    if state is not None and state["exact_resume"]:
        run.expected_obs = np.asarray(state["last_obs"], dtype=float)
    remaining = total_steps - model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=_callback_class()(run), reset_num_timesteps=start is None)
    return {
        "run_dir": str(out),
        "algorithm": algorithm,
        "steps": int(model.num_timesteps),
        "episodes": counters["episodes"],
        "evaluations": counters["evaluations"],
        "checkpoint": str(run.last_checkpoint or start),
        "resumed_from": str(start) if start else None,
        "resume_exact": run.resume_exact,
    }


def _load_model(algorithm, config, start: Path, venv, tracker, seed: int):
    """Load a checkpoint without SB3 re-seeding anything, then restore every RNG."""
    cls = _algorithm_class(algorithm)
    model = cls.load(
        start / "model.zip", env=venv, device=config.device, custom_objects={"seed": None}
    )
    model.seed = seed
    if algorithm != "sb3-ppo":
        model.load_replay_buffer(start / "replay_buffer.pkl")
    state = ckpt.read_state(start)
    ckpt.restore_rng(state["rng"], model, tracker.unwrapped.np_random)
    return model, state


def evaluate_run(run_dir: str | Path, episodes: int, seed: int) -> dict:
    """Roll out the newest checkpoint's policy of a run (deterministic actions).

    Args:
        run_dir: a directory written by :func:`train`.
        episodes: rollouts, reset seeds ``seed, seed + 1, …``.
        seed: first reset seed (≥ 0).

    Returns:
        ``{"run_dir", "algorithm", "checkpoint", "step", "episodes",
        "success_rate", "mean_return", "mean_skills_used" (mean length of the
        successful episodes, NaN if none), "mean_episode_length",
        "success_by_radius" ({bucket: {episodes, successes, success_rate}}),
        "table" (one dict per episode: seed, hole_offset_x_m, hole_offset_y_m,
        hole_radius_m, episode_return, episode_length, success,
        max_radial_force_N, end_reason)}``.

    Raises:
        ValueError: bad ``episodes``/``seed``, or no run or checkpoint in ``run_dir``.
    """
    _check_int("episodes", episodes, 1)
    _check_int("seed", seed, 0)
    run = _read_run(Path(run_dir))
    algorithm = check_algorithm(run["algorithm"])
    config = config_from_dict(algorithm, run["learner"])
    start = ckpt.latest_checkpoint(Path(run_dir) / "checkpoints")
    if start is None:
        raise ValueError(f"run_dir {str(run_dir)!r} holds no complete checkpoint")
    env = _make_env(run["env"])
    model = _algorithm_class(algorithm).load(start / "model.zip", device=config.device)
    rows = [rollout(model, env, seed + i) for i in range(episodes)]
    return {
        "run_dir": str(run_dir),
        "algorithm": algorithm,
        "checkpoint": str(start),
        "step": int(model.num_timesteps),
        **summarize(rows),
        "table": rows,
    }


# ----------------------------------------------------------------------- helpers
def _check_int(name: str, value, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{name} must be an integer ≥ {low}, got {value!r}")


def _read_run(out: Path) -> dict:
    path = out / "run.json"
    if not path.is_file():
        raise ValueError(f"run_dir {str(out)!r} holds no run.json (not a run directory)")
    return json.loads(path.read_text())


def _check_same(stored: dict, *, algorithm, seed, env, learner, overrides) -> None:
    checks = {"algorithm": algorithm, "seed": seed, "env": env}
    if overrides:
        checks["learner"] = learner
    for key, value in checks.items():
        if stored[key] != value:
            raise ValueError(f"resume: {key} {value!r} contradicts the run's {stored[key]!r}")


def _sb3_version() -> str:
    import stable_baselines3

    return stable_baselines3.__version__
