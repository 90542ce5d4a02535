"""Experiment outputs: the comparison table beside the paper's numbers, files, figures.

Every experiment returns an :class:`ExperimentReport`; :func:`write_report`
writes ``table.csv`` and ``table.json`` into its folder (atomically) and
:meth:`ExperimentReport.to_json` gives the CLI's one JSON object
``{"experiment", "quick", "wall_time_s", "seeds", "rows", "figures"}``.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from precise_insert.atomic import write_atomically, write_text_atomically


@dataclass(frozen=True)
class Row:
    """One compared figure.

    Attributes:
        method: e.g. ``"DQfD, K = e^r"``.
        task: the scenario / env, e.g. ``"micro_peg"``.
        metric: name with unit, e.g. ``"steps per insertion"``.
        ours: our measured value (None where the run produced none).
        paper: the paper's value (None where the paper gives none).
        note: how ours was measured or why it differs (optional).
    """

    method: str
    task: str
    metric: str
    ours: float | None
    paper: float | None = None
    note: str = ""

    def __post_init__(self) -> None:
        for name in ("ours", "paper"):
            value = getattr(self, name)
            if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"row.{name} must be a finite number or None, got {value!r}")


@dataclass
class ExperimentReport:
    """What one experiment measured."""

    experiment: str
    quick: bool
    seeds: list[int]
    wall_time_s: float = 0.0
    rows: list[Row] = field(default_factory=list)
    figures: list[str] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {
            "experiment": self.experiment,
            "quick": self.quick,
            "wall_time_s": round(self.wall_time_s, 1),
            "seeds": list(self.seeds),
            "rows": [asdict(r) for r in self.rows],
            "figures": list(self.figures),
        }


def write_report(report: ExperimentReport, out_dir: str | Path) -> None:
    """Write ``table.csv`` and ``table.json`` into ``out_dir``."""
    out = Path(out_dir)
    buffer = io.StringIO()
    columns = ["method", "task", "metric", "ours", "paper", "note"]
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    for row in report.rows:
        writer.writerow(asdict(row))
    write_text_atomically(out / "table.csv", buffer.getvalue())
    text = json.dumps(report.to_json(), indent=1, allow_nan=False)
    write_text_atomically(out / "table.json", text)


def save_figure(figure, path: str | Path) -> str:
    """Save a ``matplotlib.figure.Figure`` as PNG atomically; returns the path."""
    write_atomically(path, lambda f: figure.savefig(f, format="png", dpi=110))
    return str(path)
