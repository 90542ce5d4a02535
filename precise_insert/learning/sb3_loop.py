"""What the runner adds inside ``model.learn``: one SB3 callback for progress rows,
evaluations and checkpoints, and a logger that keeps the losses for the rows.

SB3's own hooks (``BaseCallback``: ``on_step``, ``on_rollout_start`` — after
an update phase — and ``on_training_end``) drive everything; the numbers are
SB3's (``num_timesteps``, ``_n_updates``, ``train/*`` logger values).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.logger import Logger

from precise_insert.atomic import write_text_atomically
from precise_insert.configs.seed_defaults import S003_RADIUS_BINS
from precise_insert.learning import sb3_checkpoint as ckpt
from precise_insert.learning.progress import ProgressLog
from precise_insert.learning.sb3_env import generator_states, make_env_from_spec
from precise_insert.learning.sb3_evaluate import SB3_ROW_KEYS, rollout, summarize

LOSS_KEYS = {  # the train/* values progress.csv's losses column carries, in this order
    "sb3-sac": ("actor_loss", "critic_loss", "ent_coef", "ent_coef_loss"),
    "sb3-td3": ("actor_loss", "critic_loss"),
    "sb3-ppo": ("loss", "policy_gradient_loss", "value_loss", "entropy_loss", "approx_kl",
                "clip_fraction", "explained_variance"),
}
EVAL_COLUMNS = ("step", "evaluation", "mean_return", "success_rate", "mean_skills_used",
                "mean_episode_length", *(f"success_{name}" for name, _ in S003_RADIUS_BINS))
EVAL_EPISODE_COLUMNS = ("step", "evaluation", *SB3_ROW_KEYS)
FILES = {"progress": "progress.csv", "evaluations": "evaluations.csv",
         "evaluation_episodes": "evaluation_episodes.csv"}


@dataclass
class RunSettings:
    """How often and where a run evaluates and checkpoints.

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
        torch_threads: ``torch.set_num_threads`` for the run.
        success_window: episodes of ``progress.csv``'s running success rate.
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
        lows = {"checkpoint_every": 1, "keep_checkpoints": 1, "eval_every": 0,
                "eval_episodes": 1, "eval_seed": 0, "torch_threads": 1, "success_window": 1}
        for name, low in lows.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"run.{name} must be an integer ≥ {low}, got {value!r}")
        return self


def write_csv_rows(path: Path, columns: Sequence[str], rows: Sequence[dict]) -> None:
    """Append ``rows`` to ``path`` (header if new), cells as ``progress.csv``'s
    (floats round-trip, bools 0/1, NaN and missing values empty)."""
    if not path.exists():
        write_text_atomically(path, ",".join(columns) + "\n")
    with open(path, "a", encoding="utf-8") as f:
        for row in rows:
            f.write(",".join(_cell(row.get(c, math.nan)) for c in columns) + "\n")


def cut_rows(path: Path, keep: int) -> None:
    """Cut a CSV file to its header and first ``keep`` rows, atomically (resume)."""
    if path.exists():
        lines = path.read_text().splitlines()
        write_text_atomically(path, "\n".join(lines[: 1 + keep]) + "\n")


def _cell(value) -> str:
    value = value.item() if isinstance(value, np.generic) else value
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


class LossLogger(Logger):
    """SB3's logger, silent, averaging the watched ``train/*`` values between rows."""

    def __init__(self, keys: Sequence[str]) -> None:
        super().__init__(folder=None, output_formats=[])
        self.keys = tuple(keys)
        self.restore({"sums": dict.fromkeys(keys, 0.0), "counts": dict.fromkeys(keys, 0)})

    def record(self, key, value, exclude=None) -> None:
        super().record(key, value, exclude)
        name = key.removeprefix("train/")
        if key.startswith("train/") and name in self._sums:
            self._sums[name] += float(value)
            self._counts[name] += 1

    def pending(self) -> dict:
        """Sums and counts not yet taken (what a checkpoint stores)."""
        return {"sums": dict(self._sums), "counts": dict(self._counts)}

    def restore(self, pending: dict) -> None:
        self._sums, self._counts = dict(pending["sums"]), dict(pending["counts"])

    def take(self) -> dict:
        """The means since the last take (NaN where none), then start over."""
        out = {k: self._sums[k] / self._counts[k] if self._counts[k] else math.nan
               for k in self.keys}
        self.restore({"sums": dict.fromkeys(self.keys, 0.0),
                      "counts": dict.fromkeys(self.keys, 0)})
        return out


class RunCallback(BaseCallback):
    """Progress rows at episode ends, evaluations every ``eval_every`` steps and
    checkpoints at the points :mod:`~precise_insert.learning.sb3_runner` names.

    ``counters`` (episodes, evaluations, next due steps, rows per file) are
    checkpointed; :meth:`restore` takes up a checkpoint's partial row.
    """

    def __init__(self, *, algorithm, out, settings, env_spec, tracker, logger, counters,
                 progress: ProgressLog) -> None:
        super().__init__(verbose=0)
        self.algorithm, self.out, self.settings = algorithm, out, settings
        self.env_spec, self.tracker, self.loss_log = env_spec, tracker, logger
        self.c, self.progress = counters, progress
        self.t_start, self.on_policy = time.perf_counter(), algorithm == "sb3-ppo"
        self.t_rollout_end: float | None = None
        self.train_seconds, self.updates_at_row, self.train_seconds_at_row = 0.0, None, 0.0
        self.last_done, self.eval_env, self.expected_obs = False, None, None
        self.resume_exact: bool | None = None
        self.last_checkpoint: Path | None = None

    def restore(self, state: dict) -> None:
        since = state["since_last_row"]
        self.loss_log.restore(since["losses"])
        self.updates_at_row = since["updates_at_row"]
        self.train_seconds_at_row = -since["train_seconds"]
        if state["exact_resume"]:
            self.expected_obs = np.asarray(state["last_obs"], dtype=float)

    # SB3's hooks --------------------------------------------------------------
    def _on_training_start(self) -> None:
        if self.updates_at_row is None:
            self.updates_at_row = self.model._n_updates
        if self.expected_obs is not None:
            obs = np.asarray(self.model._last_obs, dtype=float)
            self.resume_exact = bool(np.array_equal(obs, self.expected_obs))
            if not self.resume_exact:
                warnings.warn("resumed env reset differs from the checkpoint's; the resumed run "
                              "will not reproduce the uninterrupted one", stacklevel=2)

    def _on_rollout_start(self) -> None:  # SB3 has just updated (or not: the first rollout)
        self._after_update(final=False)

    def _on_rollout_end(self) -> None:
        self.t_rollout_end = time.perf_counter()

    def _on_step(self) -> bool:
        model = self.model
        self.last_done = bool(self.locals["dones"][0])
        summary = self.locals["infos"][0].get("runner_episode")
        if summary is not None:
            self.c["episodes"] += 1
            self._write_progress(summary)
        every = self.settings.eval_every
        if every and model.num_timesteps >= self.c["next_eval"]:
            self.evaluate()
            self.c["next_eval"] = (model.num_timesteps // every + 1) * every
        return True

    def _on_training_end(self) -> None:
        self._after_update(final=True)

    # work ---------------------------------------------------------------------
    def _after_update(self, *, final: bool) -> None:
        if self.t_rollout_end is not None:
            self.train_seconds += time.perf_counter() - self.t_rollout_end
            self.t_rollout_end = None
        n, every = self.model.num_timesteps, self.settings.checkpoint_every
        due, overdue = n >= self.c["next_checkpoint"], n >= self.c["next_checkpoint"] + every
        if final or overdue or (due and (self.last_done or self.on_policy)):
            self.checkpoint()
            self.c["next_checkpoint"] = (n // every + 1) * every

    def _write_progress(self, summary: dict) -> None:
        model = self.model
        updates = model._n_updates - self.updates_at_row
        seconds = self.train_seconds - self.train_seconds_at_row
        recent = (self.c.get("recent_success", []) + [int(summary["success"])])
        self.c["recent_success"] = recent = recent[-self.settings.success_window:]
        last_eval = self.c.get("last_eval", {})
        self.progress.write({
            "steps": model.num_timesteps, "episodes": self.c["episodes"],
            "updates": model._n_updates, **summary, "success": int(summary["success"]),
            "success_rate": float(np.mean(recent)),
            "eval_return": last_eval.get("mean_return", math.nan),
            "eval_success_rate": last_eval.get("success_rate", math.nan),
            "losses": {k: v for k, v in self.loss_log.take().items() if not math.isnan(v)},
            "wall_s": time.perf_counter() - self.t_start,
            "updates_per_s": updates / seconds if updates and seconds > 0 else math.nan,
        })
        self.updates_at_row, self.train_seconds_at_row = model._n_updates, self.train_seconds
        self.c["rows_progress"] += 1

    def evaluate(self) -> None:
        """``eval_episodes`` rollouts on the one rollout (a second env; training RNGs untouched)."""
        if self.eval_env is None:
            self.eval_env = make_env_from_spec(self.env_spec)
        s, step = self.settings, self.model.num_timesteps
        rows = [rollout(self.model, self.eval_env, s.eval_seed + i) for i in range(s.eval_episodes)]
        self.c["evaluations"] += 1
        k, result = self.c["evaluations"], summarize(rows)
        self.c["last_eval"] = {key: result[key] for key in ("mean_return", "success_rate")}
        table = {f"success_{n}": v["success_rate"] for n, v in result["success_by_radius"].items()}
        self._append("evaluations", EVAL_COLUMNS, [
            {"step": step, "evaluation": k, **{c: result[c] for c in EVAL_COLUMNS[2:6]}, **table}])
        self._append("evaluation_episodes", EVAL_EPISODE_COLUMNS,
                     [{"step": step, "evaluation": k, **r} for r in rows])

    def checkpoint(self) -> None:
        model, exact = self.model, self.last_done
        env_rng = self.tracker.rng_before_reset if exact else generator_states(self.tracker)
        state = {
            "num_timesteps": int(model.num_timesteps), "counters": dict(self.c),
            "exact_resume": exact, "last_obs": np.asarray(model._last_obs).tolist(),
            "since_last_row": {"losses": self.loss_log.pending(),
                               "updates_at_row": int(self.updates_at_row),
                               "train_seconds": self.train_seconds - self.train_seconds_at_row},
            "rng": ckpt.capture_rng(model, env_rng),
        }
        self.last_checkpoint = ckpt.save_checkpoint(
            root=self.out / "checkpoints", model=model, state=state,
            with_replay=not self.on_policy, keep=self.settings.keep_checkpoints)

    def _append(self, name: str, columns, rows) -> None:
        write_csv_rows(self.out / FILES[name], columns, rows)
        self.c[f"rows_{name}"] += len(rows)
