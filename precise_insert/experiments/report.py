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
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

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


@dataclass
class ClaimsReport(ExperimentReport):
    """A report with the computed ``claims``, the ``machine`` and the sweep's ``progress``
    (left out of the JSON while empty: s000's and s001's full runs do not count trials)."""

    claims: list[dict] = field(default_factory=list)
    machine: dict = field(default_factory=dict)
    progress: dict = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        out = {**super().to_json(), "claims": list(self.claims), "machine": dict(self.machine)}
        return {**out, "progress": dict(self.progress)} if self.progress else out


def end_reason_counts(episodes: list[dict]) -> dict[str, int]:
    """How many episodes ended for each ``end_reason``, keyed by reason in name order."""
    return dict(sorted(Counter(str(e["end_reason"]) for e in episodes).items()))


def success_interval(successes: int, trials: int, *,
                     confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success rate, in percent: ``(low, high)``.

    How far a measured rate out of few episodes can be from the true one; the
    tables quote it so that 20 % of 20 episodes is not read against a paper's 24 %.
    """
    from scipy.stats import binomtest

    for name, value in (("successes", successes), ("trials", trials)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise TypeError(f"{name} must be an int, got {value!r}")
    if trials < 1:
        raise ValueError(f"trials must be >= 1, got {trials}")
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must be in [0, trials={trials}], got {successes}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    ci = binomtest(int(successes), int(trials)).proportion_ci(confidence, method="wilson")
    return 100.0 * float(ci.low), 100.0 * float(ci.high)


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``; ``platform.processor()`` elsewhere).

    ``table.json``'s ``machine`` records it: a claim must survive a rerun on another CPU.
    """
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            return next((ln.split(":", 1)[1].strip() for ln in f
                         if ln.startswith("model name")), platform.processor())
    except OSError:
        return platform.processor()


def relative_figures(figures: list[str], out_dir: str | Path) -> list[str]:
    """Figure paths inside ``out_dir`` relative to it (others as given).

    ``table.json`` names its figures relative to its own folder, so that the
    folder copied into ``docs/experiments/`` still points at its figures.
    """
    out = Path(out_dir).resolve()
    rel = []
    for f in figures:
        path = Path(f).resolve()
        rel.append(str(path.relative_to(out)) if path.is_relative_to(out) else str(f))
    return rel


def write_report(report: ExperimentReport, out_dir: str | Path) -> None:
    """Write ``table.csv`` and ``table.json`` into ``out_dir`` (figures relative to it)."""
    out = Path(out_dir)
    buffer = io.StringIO()
    columns = ["method", "task", "metric", "ours", "paper", "note"]
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    for row in report.rows:
        writer.writerow(asdict(row))
    write_text_atomically(out / "table.csv", buffer.getvalue())
    data = report.to_json()
    data["figures"] = relative_figures(data["figures"], out)
    text = json.dumps(data, indent=1, allow_nan=False)
    write_text_atomically(out / "table.json", text)


def save_figure(figure, path: str | Path) -> str:
    """Save a ``matplotlib.figure.Figure`` as PNG atomically; returns the path."""
    write_atomically(path, lambda f: figure.savefig(f, format="png", dpi=110))
    return str(path)
