"""Training logs: ``progress.csv`` (one row per finished episode), TensorBoard, tqdm.

``progress.csv`` columns are :data:`COLUMNS`, for every learner (the off-policy
core's and the stable-baselines3 ones): ``steps`` (env steps at the row),
``episodes``, ``updates``, ``return``, ``success`` (0/1), ``success_rate``
(running, last ``success_window`` episodes), ``episode_length``,
``max_radial_force`` and ``max_contact_force`` (N), ``eval_return`` and
``eval_success_rate`` (the last evaluation), the losses and learner values
as ``;``-joined names and values, ``wall_s`` and ``updates_per_s``. A missing
value (NaN) is an empty cell, everywhere; :func:`cells` is the one formatter
and :func:`named_values` reads the ``;``-joined pairs back. Every column but ``wall_s`` and
``updates_per_s`` (wall-clock timings) is a deterministic function of the
seed, so two runs with the same seed write the same values there. Rows are
appended and flushed as they come; on resume the file is cut back to the rows
the checkpoint had (rewritten atomically), so a resumed run's file equals an
uninterrupted one's in the deterministic columns.

TensorBoard scalars are written when ``tensorboard`` is installed and asked
for; the tqdm bar shows the last return and the success rate.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from precise_insert.atomic import write_text_atomically

__all__ = ["COLUMNS", "TIMING_COLUMNS", "ProgressLog", "cells", "named_values", "read_progress"]

COLUMNS = (
    "steps",
    "episodes",
    "updates",
    "return",
    "success",
    "success_rate",
    "episode_length",
    "max_radial_force",
    "max_contact_force",
    "eval_return",
    "eval_success_rate",
    "loss_names",
    "losses",
    "learner_value_names",
    "learner_values",
    "wall_s",
    "updates_per_s",
)
TIMING_COLUMNS = ("wall_s", "updates_per_s")


def _fmt(value) -> str:
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    return str(value)


def cells(row: dict) -> list[str]:
    """One progress row as its :data:`COLUMNS` cells (``losses`` and ``learner_values``:
    name → float dicts, written as ``;``-joined names and values; NaN and a missing
    key are empty cells; floats round-trip (``repr``))."""
    values = dict(row)
    for names, key in (("loss_names", "losses"), ("learner_value_names", "learner_values")):
        pairs = row.get(key, {})
        values[names] = ";".join(pairs)
        values[key] = ";".join(_fmt(float(v)) for v in pairs.values())
    return [_fmt(values.get(c, float("nan"))) for c in COLUMNS]


def named_values(row: dict[str, str], key: str = "losses") -> dict[str, float]:
    """The ``;``-joined pairs of a read row: ``losses`` or ``learner_values`` (name → float,
    NaN for an empty value)."""
    names = row.get("loss_names" if key == "losses" else "learner_value_names", "")
    if not names:
        return {}
    values = row.get(key, "").split(";")
    return {n: float(v) if v else float("nan") for n, v in zip(names.split(";"), values,
                                                              strict=True)}


class ProgressLog:
    """Appends rows to ``<out>/progress.csv``; optional TensorBoard and tqdm.

    Args:
        out_dir: run folder (exists).
        keep_rows: rows of an existing file to keep (resume), None = start a new file.
        tensorboard: write TensorBoard scalars to ``<out>/tb`` when installed.
        progress_bar_total: total steps of a tqdm bar, None = no bar.
    """

    def __init__(
        self,
        out_dir: str | Path,
        *,
        keep_rows: int | None = None,
        tensorboard: bool = False,
        progress_bar_total: int | None = None,
        initial_steps: int = 0,
    ) -> None:
        self.path = Path(out_dir) / "progress.csv"
        rows = read_progress(self.path)[:keep_rows] if keep_rows is not None else []
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([row.get(c, "") for c in COLUMNS])  # older files lack new columns
        write_text_atomically(self.path, buf.getvalue())
        self.rows = len(rows)
        self._file = open(self.path, "a", newline="")  # noqa: SIM115 - closed in close()
        self._csv = csv.writer(self._file, lineterminator="\n")
        self._tb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:  # tensorboard not installed: the CSV is the log
                SummaryWriter = None
            if SummaryWriter is not None:
                self._tb = SummaryWriter(str(Path(out_dir) / "tb"))
        self._bar = None
        if progress_bar_total is not None:
            from tqdm import tqdm

            self._bar = tqdm(total=progress_bar_total, initial=initial_steps, unit="step")

    def write(self, row: dict) -> None:
        """Append one row (keys of :data:`COLUMNS`; ``losses`` and ``learner_values``
        name → float dicts, written as ``;``-joined names and values)."""
        losses = row.get("losses", {})
        self._csv.writerow(cells(row))
        self._file.flush()
        self.rows += 1
        if self._tb is not None:
            step = int(row["steps"])
            for key in ("return", "success_rate", "episode_length", "max_radial_force"):
                v = row.get(key)
                if isinstance(v, (int, float)) and math.isfinite(v):
                    self._tb.add_scalar(f"rollout/{key}", v, step)
            for name, v in losses.items():
                self._tb.add_scalar(f"train/{name}", float(v), step)
            for name, v in row.get("learner_values", {}).items():
                self._tb.add_scalar(f"learner/{name}", float(v), step)
        if self._bar is not None:
            self._bar.set_postfix(ret=f"{row['return']:.3g}", success=f"{row['success_rate']:.2f}")

    def advance(self, steps: int = 1) -> None:
        """Move the progress bar by ``steps``."""
        if self._bar is not None:
            self._bar.update(steps)

    def close(self) -> None:
        """Close the file, the TensorBoard writer and the bar."""
        self._file.close()
        if self._tb is not None:
            self._tb.close()
        if self._bar is not None:
            self._bar.close()


def read_progress(path: str | Path) -> list[dict[str, str]]:
    """Rows of a ``progress.csv`` as dicts of strings (empty list when absent)."""
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))
