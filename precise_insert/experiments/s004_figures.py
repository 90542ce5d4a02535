"""Seed 004's figures from the finished trials: Fig. 4 grid, Fig. 5 curves, Fig. 6 mean Q, Fig. 7.

Each function takes the pooled :func:`~precise_insert.experiments.s004_claims.grid_summary`
(and the trials' results) and returns a matplotlib ``Figure``; a figure whose
trials have not finished yet is left out of :func:`figures`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["fig4", "fig5", "fig6", "fig7", "figures"]


def figures(results: dict, cfg: dict, n_seeds: int, grid: dict) -> dict:
    """File name → Figure of every figure the finished trials allow."""
    out = {}
    if grid["seeds_finished"]:
        out["fig4_grid.png"] = fig4(grid, cfg)
        out["fig5_test_time.png"] = fig5(results, grid, cfg)
        out["fig6_mean_q.png"] = fig6(results, grid)
    if grid["variants"]:
        out["fig7_variants.png"] = fig7(grid, cfg)
    return out


def _picks(g: dict) -> dict:
    """{"best": setting, "worst": setting}, or one entry when every setting ties."""
    if g["times"][g["best"]] < g["times"][g["worst"]]:
        return {"best": g["best"], "worst": g["worst"]}
    return {"every setting tied, first": g["best"]}


def fig4(grid: dict, cfg: dict):
    """Fig. 4: mean test time per setting (rows: critic lr; columns: algorithm × iterations)."""
    from matplotlib.figure import Figure

    from precise_insert.experiments import s004

    lrs = sorted({lr for lr, _ in cfg["grid"]})
    its = sorted({it for _, it in cfg["grid"]})
    cols = [(a, it) for a in s004.ALGOS for it in its]
    table = np.full((len(lrs), len(cols)), np.nan)
    marks = np.zeros_like(table, dtype=bool)
    for j, (algo, it) in enumerate(cols):
        g = grid["algos"][algo]
        for i, lr in enumerate(lrs):
            if (lr, it) in g["times"]:
                table[i, j] = g["times"][(lr, it)]
                p = g["p_vs_best_bar"][(lr, it)]
                bars = [b["mean"] for k, b in grid["bars"].items() if k != s004.PRIOR]
                marks[i, j] = bool(bars) and table[i, j] < min(bars) and p is not None and p < 0.05
    fig = Figure(figsize=(6, 3.2))
    ax = fig.subplots()
    im = ax.imshow(table, cmap="viridis_r", vmin=0, vmax=cfg["test_max_steps"])
    for i in range(len(lrs)):
        for j in range(len(cols)):
            if np.isfinite(table[i, j]):
                ax.text(j, i, f"{table[i, j]:.1f}{'*' if marks[i, j] else ''}", ha="center",
                        va="center", color="w" if table[i, j] > 0.5 * cfg["test_max_steps"]
                        else "k", fontsize=8)
    ax.set_xticks(range(len(cols)), [f"{s004.ALGOS[a][0]}\nit {it}" for a, it in cols],
                  fontsize=7)
    ax.set_yticks(range(len(lrs)), [f"Q {lr:.0e}\nA {lr / 10:.0e}" for lr in lrs], fontsize=7)
    fig.colorbar(im, ax=ax, label="mean test time, steps")
    ax.set_title(f"s004 Fig. 4: * beats every random bar (p < 0.05), "
                 f"{grid['seeds_finished']} seed(s)", fontsize=8)
    fig.tight_layout()
    return fig


def fig5(results: dict, grid: dict, cfg: dict):
    """Fig. 5: time per training episode (lines) and the final test (markers, ±1 s.e.m.)."""
    from matplotlib.figure import Figure

    from precise_insert.experiments import s004

    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    k = grid["seeds_finished"]
    for algo, (label, _) in s004.ALGOS.items():
        g = grid["algos"][algo]
        for which, (lr, it) in _picks(g).items():
            runs = [results[f"{s004._name(algo, lr, it)}/seed{s}"] for s in range(k)]
            train = [r["train_times"] for r in runs]
            n = min(len(t) for t in train)
            style = "-" if algo == "qg-ddpg" else "--"
            line = ax.plot(np.arange(1, n + 1), np.mean([t[:n] for t in train], axis=0), style,
                           marker=".", label=f"{label} {which} ({lr:.0e}, {it}): training")[0]
            pooled = g["pooled"][(lr, it)]
            sem = np.std(pooled, ddof=1) / np.sqrt(len(pooled)) if len(pooled) > 1 else 0.0
            ax.errorbar([n + 1.5], [np.mean(pooled)], yerr=[sem], fmt="o", capsize=3,
                        color=line.get_color(), label=f"{label} {which}: test")
    bars = [b["mean"] for name, b in grid["bars"].items() if name != s004.PRIOR]
    if bars:
        ax.axhline(min(bars), color="grey", lw=0.8, label="best random bar")
    if s004.PRIOR in grid["bars"]:
        ax.axhline(grid["bars"][s004.PRIOR]["mean"], color="k", ls=":", lw=0.8,
                   label="prior alone")
    ax.set(xlabel="training episodes", ylabel="steps per episode",
           ylim=(0, cfg["train_max_steps"] * 1.05), title="s004 shaft_bearing (Fig. 5)")
    ax.legend(fontsize=6)
    fig.tight_layout()
    return fig


def fig6(results: dict, grid: dict):
    """Fig. 6: the critic's mean Q per training episode, best and worst setting (mean, min–max)."""
    from matplotlib.figure import Figure

    from precise_insert.experiments import s004

    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    k = grid["seeds_finished"]
    for algo, (label, _) in s004.ALGOS.items():
        g = grid["algos"][algo]
        for which, (lr, it) in _picks(g).items():
            curves = [results[f"{s004._name(algo, lr, it)}/seed{s}"]["mean_q"] for s in range(k)]
            n = min(len(c) for c in curves)
            if n == 0:
                continue
            q = np.array([c[:n] for c in curves], dtype=float)
            x = np.arange(1, n + 1)
            line = ax.plot(x, q.mean(axis=0), "-" if algo == "qg-ddpg" else "--",
                           label=f"{label} {which} ({lr:.0e}, {it})")[0]
            ax.fill_between(x, q.min(axis=0), q.max(axis=0), color=line.get_color(), alpha=0.2)
    ax.axhline(0.0, color="grey", lw=0.6)
    ax.axhline(-100.0, color="grey", lw=0.6, ls=":", label="a-priori bounds [-100, 0]")
    ax.set(xlabel="training episodes", ylabel="mean Q (newest 1000 transitions)",
           title="s004 Fig. 6: mean Q over training")
    ax.legend(fontsize=6)
    fig.tight_layout()
    return fig


def fig7(grid: dict, cfg: dict):
    """Fig. 7: mean test time (±1 s.e.m.) of the variants at each algorithm's best setting."""
    from matplotlib.figure import Figure

    from precise_insert.experiments import s004

    fig = Figure(figsize=(5, 3.5))
    ax = fig.subplots()
    labels, means, sems = [], [], []
    for (algo, variant), v in sorted(grid["variants"].items()):
        t = v["times"]
        labels.append(f"{s004.ALGOS[algo][0]}\n{variant}")
        means.append(np.mean(t))
        sems.append(np.std(t, ddof=1) / np.sqrt(len(t)) if len(t) > 1 else 0.0)
    ax.bar(range(len(labels)), means, yerr=sems, capsize=3, color="tab:blue")
    bars = [b["mean"] for name, b in grid["bars"].items() if name != s004.PRIOR]
    if bars:
        ax.axhline(min(bars), color="grey", lw=0.8, label="best random bar")
    ax.set_xticks(range(len(labels)), labels, fontsize=7)
    ax.set(ylabel="mean test time, steps", ylim=(0, cfg["test_max_steps"] * 1.05),
           title="s004 Fig. 7: sparse reward and 300-transition memory")
    ax.legend(fontsize=6)
    fig.tight_layout()
    return fig
