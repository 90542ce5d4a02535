"""Learning-curve figures of the experiments (matplotlib ``Figure`` objects, no pyplot state).

Curves read the core's ``progress.csv`` (one row per finished episode).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from precise_insert.learning.progress import read_progress

__all__ = ["curves_figure", "finished_episodes", "moving_band", "progress_columns"]


def finished_episodes(path: str | Path) -> list[dict[str, str]]:
    """Rows of a ``progress.csv`` of finished episodes only.

    The core also writes a row for the episode cut off by the step budget;
    its ``episodes`` count equals the previous row's, and it is dropped here.
    """
    rows, last = [], 0
    for r in read_progress(path):
        if int(r["episodes"]) > last:
            rows.append(r)
            last = int(r["episodes"])
    return rows


def progress_columns(path: str | Path, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Columns of the finished episodes of a ``progress.csv`` (NaN where a cell is empty)."""
    rows = finished_episodes(path)
    out = {}
    for name in names:
        out[name] = np.array([float(r[name]) if r.get(name, "") != "" else np.nan for r in rows])
    return out


def moving_band(values, window: int, q: float = 0.90) -> tuple[np.ndarray, ...]:
    """Mean and the central ``q`` band of the trailing window of ``window`` values.

    Args:
        values: (N,) per-episode values.
        window: trailing window W (the first W − 1 points use the episodes so far).
        q: central fraction of the band (0.90: 5th to 95th percentile).

    Returns:
        (mean, low, high), each (N,).
    """
    v = np.asarray(values, dtype=float)
    if window < 1:
        raise ValueError(f"window must be >= 1, got {window!r}")
    if not 0.0 < q < 1.0:
        raise ValueError(f"q must lie in (0, 1), got {q!r}")
    lo_q, hi_q = 50.0 * (1.0 - q), 50.0 * (1.0 + q)
    mean, low, high = (np.empty_like(v) for _ in range(3))
    for i in range(v.size):
        w = v[max(0, i - window + 1): i + 1]
        mean[i], low[i], high[i] = w.mean(), np.percentile(w, lo_q), np.percentile(w, hi_q)
    return mean, low, high


def curves_figure(panels: list[tuple[str, str, dict[str, tuple]]], *, title: str,
                  band_window: int | list[int] = 0):
    """A column of panels, each with labelled curves.

    Args:
        panels: (x label, y label, {curve label: (x (N,), y (N,))}) per panel.
        title: figure title.
        band_window: > 0 draws each curve as the trailing-window mean with its
            90 % band (see :func:`moving_band`); 0 draws the raw values; a
            list gives one such value per panel.

    Returns:
        The ``matplotlib.figure.Figure``.
    """
    from matplotlib.figure import Figure

    windows = list(band_window) if isinstance(band_window, (list, tuple)) else (
        [band_window] * len(panels))
    if len(windows) != len(panels):
        raise ValueError(f"band_window must give one window per panel ({len(panels)}), "
                         f"got {band_window!r}")
    fig = Figure(figsize=(7.0, 2.6 * len(panels)))
    for k, ((xlabel, ylabel, curves), window) in enumerate(zip(panels, windows, strict=True)):
        ax = fig.add_subplot(len(panels), 1, k + 1)
        for label, (x, y) in curves.items():
            x, y = np.asarray(x, float), np.asarray(y, float)
            if window and y.size:
                mean, low, high = moving_band(y, window)
                line, = ax.plot(x, mean, marker="." if y.size < 3 else None,
                                label=f"{label} (mean of {window})")
                ax.fill_between(x, low, high, alpha=0.25, color=line.get_color())
            else:
                ax.plot(x, y, marker=".", label=label)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if curves:
            ax.legend(fontsize=7)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig
