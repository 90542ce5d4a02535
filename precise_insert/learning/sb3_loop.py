"""The runner's bookkeeping inside ``model.learn``: progress rows, evaluations, checkpoints.

:class:`RunState` holds what the SB3 callback updates (and what a checkpoint
stores); :func:`write_csv_rows` is the one place CSV files are written.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from precise_insert.atomic import write_text_atomically
from precise_insert.configs.seed_defaults import S003_RADIUS_BINS
from precise_insert.learning import sb3_checkpoint as ckpt
from precise_insert.learning.progress import COLUMNS, cells
from precise_insert.learning.sb3_config import check_algorithm
from precise_insert.learning.sb3_env import generator_states, make_env_from_spec
from precise_insert.learning.sb3_evaluate import rollout, summarize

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
    *(f"success_{name}" for name, _ in S003_RADIUS_BINS),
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
FILES = {
    "progress": "progress.csv",
    "evaluations": "evaluations.csv",
    "evaluation_episodes": "evaluation_episodes.csv",
}


@dataclass
class RunSettings:
    """How long, how often and where a run evaluates and checkpoints.

    Attributes:
        checkpoint_every: env steps between checkpoints. A due checkpoint waits
            for the first update boundary at an episode end (exact resume, see
            :mod:`precise_insert.learning.sb3_runner`); PPO's are taken between
            rollouts; one overdue by another ``checkpoint_every`` steps (possible
            with ``train_freq`` > 1) is taken anyway, marked inexact.
        keep_checkpoints: newest checkpoints kept on disk.
        eval_every: env steps between evaluations (seed 003: 200 skill
            executions); 0 disables evaluation.
        eval_episodes: rollouts per evaluation (seed 003: 5).
        eval_seed: reset seed of the first evaluation rollout; rollout i uses
            ``eval_seed + i``, the same for every evaluation of the run.
        torch_threads: ``torch.set_num_threads`` for the run (1 keeps runs on a
            shared machine reproducible and polite).
        success_window: episodes of ``progress.csv``'s running success rate
            (the core's ``LoopConfig.success_window``).
    """

    checkpoint_every: int = 1000
    keep_checkpoints: int = 2
    eval_every: int = 200
    eval_episodes: int = 5
    eval_seed: int = 1_000_000
    torch_threads: int = 1
    success_window: int = 20

    def validate(self) -> RunSettings:
        """Raise ValueError naming the field and quoting the value; returns self."""
        lows = {
            "checkpoint_every": 1,
            "keep_checkpoints": 1,
            "eval_every": 0,
            "eval_episodes": 1,
            "eval_seed": 0,
            "torch_threads": 1,
            "success_window": 1,
        }
        for name, low in lows.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"run.{name} must be an integer ≥ {low}, got {value!r}")
        return self


def progress_columns(algorithm: str) -> tuple[str, ...]:
    """Columns of ``progress.csv``: :data:`precise_insert.learning.progress.COLUMNS`, the
    one vocabulary of every learner; one row per finished training episode.

    The SB3 runs fill them so: steps = env steps (skill executions) at the
    episode's end; updates = SB3's ``n_updates``; max_radial_force = the max of
    the env's ``max_radial_force`` over the episode (empty if the env has none);
    max_contact_force empty; the losses as SB3 logs them (``train/<key>``),
    averaged over the update phases since the previous row (none before
    ``learning_starts`` or between PPO rollouts); updates_per_s = ``n_updates``
    since the previous row per second spent in ``model.train`` (gradient steps
    for SAC/TD3, epochs over the rollout for PPO).
    """
    check_algorithm(algorithm)
    return COLUMNS


def write_csv_rows(
    path: Path, columns: Sequence[str], rows: Sequence[dict], *, keep_rows: int | None = None
) -> None:
    """The one CSV writer of the runner: append ``rows`` to ``path`` (header if new).

    With ``keep_rows`` the file is first cut, atomically, to its header and
    first ``keep_rows`` rows (used on resume). Each append is flushed and
    fsynced. Floats are written with ``repr`` (round-trip exact), bools as 0/1,
    missing values (and NaN) as empty cells, as in ``progress.csv``.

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
        return "" if math.isnan(value) else repr(float(value))
    text = str(value)
    if "," in text or "\n" in text:
        raise ValueError(f"CSV cell must not contain ',' or a newline, got {text!r}")
    return text


def loss_logger(keys: Sequence[str]):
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
def callback_class():
    from stable_baselines3.common.callbacks import BaseCallback

    class RunCallback(BaseCallback):
        """Progress rows, evaluations and checkpoints at the points the module docstring names."""

        def __init__(self, run: RunState) -> None:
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


class RunState:
    """The runner's mutable state during ``model.learn`` (counters are checkpointed)."""

    def __init__(self, *, algorithm, out, settings, env_spec, tracker, logger, counters) -> None:
        self.algorithm, self.out, self.settings = algorithm, out, settings
        self.env_spec, self.tracker, self.logger = env_spec, tracker, logger
        self.c = counters  # episodes, next_eval, next_checkpoint, rows per file, evaluations
        self.t_start = time.perf_counter()
        self.on_policy = algorithm == "sb3-ppo"
        self.t_rollout_end: float | None = None
        self.train_seconds, self.updates_at_row, self.train_seconds_at_row = 0.0, None, 0.0
        self.last_done = False
        self.eval_env = None
        self.expected_obs = None
        self.resume_exact: bool | None = None
        self.last_checkpoint: Path | None = None

    def restore(self, state: dict) -> None:
        """Take up a checkpoint's partial-row accumulators and the expected reset observation."""
        since = state["since_last_row"]
        self.logger.restore(since["losses"])
        self.updates_at_row = since["updates_at_row"]
        self.train_seconds_at_row = -since["train_seconds"]
        if state["exact_resume"]:
            self.expected_obs = np.asarray(state["last_obs"], dtype=float)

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
        overdue = model.num_timesteps >= self.c["next_checkpoint"] + self.settings.checkpoint_every
        if final or overdue or (due and (self.last_done or self.on_policy)):
            self.checkpoint(model)
            every = self.settings.checkpoint_every
            self.c["next_checkpoint"] = (model.num_timesteps // every + 1) * every

    # work -------------------------------------------------------------------
    def _write_progress(self, model, summary: dict) -> None:
        updates = model._n_updates - self.updates_at_row
        seconds = self.train_seconds - self.train_seconds_at_row
        window = self.settings.success_window
        recent = (self.c.get("recent_success", []) + [int(summary["success"])])[-window:]
        self.c["recent_success"] = recent
        last_eval = self.c.get("last_eval", {})
        row = {
            "steps": model.num_timesteps,
            "episodes": self.c["episodes"],
            "updates": model._n_updates,
            **summary,
            "success": int(summary["success"]),
            "success_rate": float(np.mean(recent)),
            "eval_return": last_eval.get("mean_return", math.nan),
            "eval_success_rate": last_eval.get("success_rate", math.nan),
            "losses": {k: v for k, v in self.logger.take().items() if not math.isnan(v)},
            "wall_s": time.perf_counter() - self.t_start,
            "updates_per_s": updates / seconds if updates and seconds > 0 else math.nan,
        }
        self.updates_at_row, self.train_seconds_at_row = model._n_updates, self.train_seconds
        self._append_lines("progress", COLUMNS, [cells(row)])

    def evaluate(self, model) -> None:
        if self.eval_env is None:
            self.eval_env = make_env_from_spec(self.env_spec)
        s = self.settings
        rows = [rollout(model, self.eval_env, s.eval_seed + i) for i in range(s.eval_episodes)]
        self.c["evaluations"] += 1
        k, step = self.c["evaluations"], model.num_timesteps
        result = summarize(rows)
        self.c["last_eval"] = {"mean_return": result["mean_return"],
                               "success_rate": result["success_rate"]}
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
            else generator_states(self.tracker)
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
        write_csv_rows(self.out / FILES[name], columns, rows)
        self.c[f"rows_{name}"] += len(rows)

    def _append_lines(self, name: str, columns, lines: list[list[str]]) -> None:
        """Append pre-formatted rows (``progress.cells``) with the same fsync as
        :func:`write_csv_rows`."""
        path = self.out / FILES[name]
        if not path.exists():
            write_text_atomically(path, ",".join(columns) + "\n")
        with open(path, "a", encoding="utf-8") as f:
            for line in lines:
                f.write(",".join(line) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.c[f"rows_{name}"] += len(lines)
