"""Seed 004's headline claims, computed from the stored test episodes (``table.json`` ``claims``).

Each claim is ``{"claim", "paper", "ours", "test", "p_value", "holds"}``;
``holds`` is computed here, never typed. :func:`grid_summary` pools what the
finished trials hold: for each baseline and grid setting the test times of
every finished seed (8 episodes each), so a partial sweep gives partial
figures and says how many seeds stand behind them.

The paper's rule for "beats random" (Fig. 4) compares means only; with 3 seeds
× 8 episodes a mean can fall below the best bar by chance, so a setting
counts here when its mean is below every bar's *and* a one-sided
Mann–Whitney U test over the pooled episode times puts it below the best
(lowest-mean) bar at p < 0.05. Both counts are reported.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ALPHA", "DIVERGENCE_MARGIN", "claims", "diverged", "faster_than", "grid_summary",
           "transfer_summary"]

ALPHA = 0.05
#: A mean Q counts as diverged when it leaves the a-priori bounds
#: [r_min/(1−γ), r_max/(1−γ)] by more than this fraction of their width.
DIVERGENCE_MARGIN = 0.1


def faster_than(times: list[float], bar_times: list[float]) -> float:
    """One-sided Mann–Whitney U p-value that ``times`` are stochastically below ``bar_times``."""
    from scipy.stats import mannwhitneyu

    if not times or not bar_times:
        raise ValueError("times and bar_times must both hold episodes")
    if len(set(times) | set(bar_times)) == 1:
        return 1.0  # every episode the same: no evidence either way
    return float(mannwhitneyu(times, bar_times, alternative="less").pvalue)


def diverged(mean_q: float, *, gamma: float, r_min: float = -1.0, r_max: float = 0.0) -> bool:
    """Whether a mean Q lies outside [r_min/(1−γ), r_max/(1−γ)] by more than the margin."""
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must lie in [0, 1), got {gamma!r}")
    if not math.isfinite(mean_q):
        return True
    low, high = r_min / (1.0 - gamma), r_max / (1.0 - gamma)
    margin = DIVERGENCE_MARGIN * (high - low)
    return mean_q < low - margin or mean_q > high + margin


def _complete_seeds(results: dict, names) -> int:
    """How many leading seeds 0, 1, … have every trial of ``names`` (formatted by seed) finished."""
    k = 0
    while all(n.format(s=k) in results for n in names):
        k += 1
    return k


def grid_summary(results: dict, cfg: dict, n_seeds: int) -> dict:
    """Pooled test times of the baselines, the grid settings and the variants (module docstring)."""
    from precise_insert.experiments import s004

    bars = {}
    for name in s004.bar_names(cfg):
        runs = [results[f"random/{name}/seed{s}"] for s in range(n_seeds)
                if f"random/{name}/seed{s}" in results]
        if not runs:
            continue
        times = [t for r in runs for t in r["test_times"]]
        ends: dict[str, int] = {}
        for r in runs:
            for k, v in r["end_reasons"].items():
                ends[k] = ends.get(k, 0) + v
        bars[name] = {"label": runs[0]["label"], "mean": float(np.mean(times)), "times": times,
                      "episodes": len(times), "seeds": len(runs), "ends": ends,
                      "successes": int(sum(t < cfg["test_max_steps"] for t in times))}
    random = {k: v for k, v in bars.items() if k != s004.PRIOR}
    best_bar = min(random, key=lambda k: random[k]["mean"]) if random else None
    names = [f"{s004._name(a, lr, it)}/seed{{s}}" for a in s004.ALGOS for lr, it in cfg["grid"]]
    k = min(_complete_seeds(results, names), n_seeds)
    algos = {}
    for algo in s004.ALGOS:
        per = {g: [results[f"{s004._name(algo, *g)}/seed{s}"] for s in range(k)]
               for g in cfg["grid"]} if k else {}
        times = {g: float(np.mean([r["test_time"] for r in rs])) for g, rs in per.items()}
        pooled = {g: [t for r in rs for t in r["test_times"]] for g, rs in per.items()}
        p = {g: faster_than(pooled[g], random[best_bar]["times"]) if best_bar else None
             for g in per}
        below = {g: bool(random) and times[g] < min(b["mean"] for b in random.values())
                 for g in per}
        algos[algo] = {
            "seeds": k, "times": times, "pooled": pooled, "p_vs_best_bar": p,
            "mean_q_final": {g: [r["mean_q"][-1] if r["mean_q"] else float("nan") for r in rs]
                             for g, rs in per.items()},
            "wins_paper_rule": sum(below.values()) if random and per else None,
            "wins_significant": (sum(below[g] and p[g] < ALPHA for g in per)
                                 if random and per else None),
            "best": min(times, key=times.get) if times else None,
            "worst": max(times, key=times.get) if times else None,
        }
    variants = {}
    for algo, g in algos.items():
        if g["best"] is None:
            continue
        for variant in s004.VARIANTS:
            name = f"{algo}/{variant}_{s004._setting(*g['best'])}/seed{{s}}"
            kv = min(_complete_seeds(results, [name]), n_seeds)
            if kv:
                rs = [results[name.format(s=s)] for s in range(kv)]
                times = [t for r in rs for t in r["test_times"]]
                variants[(algo, variant)] = {"mean": float(np.mean(times)), "times": times,
                                             "seeds": kv}
    return {"bars": bars, "best_bar": best_bar, "algos": algos, "variants": variants,
            "seeds_finished": k, "transfer": transfer_summary(results)}


def transfer_summary(results: dict) -> dict:
    """Per algorithm, the tier-to-faithful transfer over every finished trial that has one.

    A learner trained on the train tier is tested on the faithful task and on
    the tier, on the same evaluation seeds (``train_tier_test``); pooled here
    over whatever grid settings and variants have finished. ``drop_points`` is
    the tier's success rate minus the faithful one, in percentage points (the
    speed issue's target: at most 10).
    """
    from precise_insert.experiments import s004

    out = {}
    for algo in s004.ALGOS:
        rs = [r for name, r in results.items()
              if name.startswith(f"{algo}/") and "train_tier_test" in r]
        if not rs:
            continue
        faithful = float(np.mean([r["success_rate"] for r in rs]))
        tier = float(np.mean([r["train_tier_test"]["success_rate"] for r in rs]))
        out[algo] = {"trials": len(rs), "faithful_success": faithful, "tier_success": tier,
                     "drop_points": 100.0 * (tier - faithful),
                     "faithful_time": float(np.mean([r["test_time"] for r in rs])),
                     "tier_time": float(np.mean([r["train_tier_test"]["test_time"] for r in rs]))}
    return out


def claims(results: dict, cfg: dict, n_seeds: int, grid: dict) -> list[dict]:
    """Seed 004's claims (module docstring); a claim without its trials says so in ``ours``."""
    out = [_grid_claim(grid, cfg), _count_claim(grid, cfg)]
    out += [_variant_claim(grid, v) for v in ("sparse", "memory300")]
    out.append(_divergence_claim(grid))
    return out


def _missing(claim: str, paper: str, test: str, what: str) -> dict:
    return {"claim": claim, "paper": paper, "ours": f"not measured yet: {what}",
            "test": test, "p_value": None, "holds": None}


_RULE = ("a setting counts when its mean test time (seeds pooled) is below every random bar's "
         f"and a one-sided Mann-Whitney U over the episode times puts it below the best bar "
         f"at p < {ALPHA}")


def _grid_claim(grid: dict, cfg: dict) -> dict:
    from scipy.stats import binomtest

    claim = "QG-DDPG beats every random bar in more grid settings than DDPG"
    paper = "6 of 8 vs 1 of 8 (Fig. 4)"
    test = _RULE + "; p_value: sign test over the settings, QG-DDPG faster than DDPG"
    a, q = grid["algos"]["ddpg"], grid["algos"]["qg-ddpg"]
    if not grid["seeds_finished"] or a["wins_significant"] is None:
        return _missing(claim, paper, test, "no complete seed of the grid or no random bar")
    faster = sum(q["times"][g] < a["times"][g] for g in cfg["grid"])
    ties = sum(q["times"][g] == a["times"][g] for g in cfg["grid"])
    n = len(cfg["grid"]) - ties
    p = float(binomtest(faster, n, 0.5, alternative="greater").pvalue) if n else 1.0
    ours = (f"QG-DDPG {q['wins_significant']}, DDPG {a['wins_significant']} of "
            f"{len(cfg['grid'])} (paper's mean-only rule: {q['wins_paper_rule']} vs "
            f"{a['wins_paper_rule']}); QG-DDPG faster in {faster} of {n} untied settings; "
            f"{grid['seeds_finished']} seed(s)")
    return {"claim": claim, "paper": paper, "ours": ours, "test": test, "p_value": p,
            "holds": bool(q["wins_significant"] > a["wins_significant"])}


def _count_claim(grid: dict, cfg: dict) -> dict:
    claim = "QG-DDPG beats every random bar in at least 6 of 8 settings, DDPG in at most 1"
    paper = "QG-DDPG 6, DDPG 1 (Fig. 4)"
    a, q = grid["algos"]["ddpg"], grid["algos"]["qg-ddpg"]
    if not grid["seeds_finished"] or a["wins_significant"] is None:
        return _missing(claim, paper, _RULE, "no complete seed of the grid or no random bar")
    n = len(cfg["grid"])
    need = math.ceil(6 * n / 8)
    return {"claim": claim, "paper": paper,
            "ours": f"QG-DDPG {q['wins_significant']} of {n}, DDPG {a['wins_significant']} of {n}",
            "test": _RULE, "p_value": None,
            "holds": bool(q["wins_significant"] >= need
                          and a["wins_significant"] <= max(1, n // 8))}


def _variant_claim(grid: dict, variant: str) -> dict:
    what = {"sparse": "the sparse -1/0 reward", "memory300": "a 300-transition memory"}[variant]
    claim = f"under {what} QG-DDPG beats random and DDPG does not (each at its best setting)"
    paper = "Fig. 7: QG better than random on average, DDPG not"
    test = (f"mean below every random bar's and one-sided Mann-Whitney U against the best bar, "
            f"p < {ALPHA}; p_value: QG-DDPG's")
    v = {a: grid["variants"].get((a, variant)) for a in ("ddpg", "qg-ddpg")}
    best = grid["best_bar"]
    if best is None or None in v.values():
        return _missing(claim, paper, test, "the variant's trials or the random bars")
    bar_means = [b["mean"] for k, b in grid["bars"].items() if k != "prior"]
    bar = grid["bars"][best]
    p = {a: faster_than(x["times"], bar["times"]) for a, x in v.items()}
    beats = {a: v[a]["mean"] < min(bar_means) and p[a] < ALPHA for a in v}
    ours = (f"QG-DDPG {v['qg-ddpg']['mean']:.1f} steps (p = {p['qg-ddpg']:.3g}), DDPG "
            f"{v['ddpg']['mean']:.1f} (p = {p['ddpg']:.3g}); best bar {best} "
            f"{bar['mean']:.1f}; {v['qg-ddpg']['seeds']} / {v['ddpg']['seeds']} seed(s)")
    return {"claim": claim, "paper": paper, "ours": ours, "test": test,
            "p_value": p["qg-ddpg"], "holds": bool(beats["qg-ddpg"] and not beats["ddpg"])}


def _divergence_claim(grid: dict) -> dict:
    from precise_insert.learning.td3 import DDPGConfig

    claim = ("the mean Q diverges for DDPG under its worst grid setting and not for QG-DDPG "
             "under its worst")
    paper = "Fig. 6: only DDPG under bad hyperparameters diverges"
    gamma = DDPGConfig().gamma
    test = (f"the seed-mean of the last training episode's mean Q (newest 1000 transitions) "
            f"outside the a-priori bounds [-1/(1-gamma), 0] = [{-1 / (1 - gamma):.0f}, 0] by "
            f"more than {DIVERGENCE_MARGIN:.0%} of their width")
    a, q = grid["algos"]["ddpg"], grid["algos"]["qg-ddpg"]
    if a["worst"] is None or q["worst"] is None:
        return _missing(claim, paper, test, "no complete seed of the grid")
    final = {name: float(np.mean(g["mean_q_final"][g["worst"]])) for name, g in
             (("ddpg", a), ("qg-ddpg", q))}
    div = {k: diverged(v, gamma=gamma) for k, v in final.items()}
    ours = (f"DDPG {final['ddpg']:.3g} at {a['worst'][0]:.0e}/{a['worst'][1]} "
            f"({'diverged' if div['ddpg'] else 'inside'}), QG-DDPG {final['qg-ddpg']:.3g} at "
            f"{q['worst'][0]:.0e}/{q['worst'][1]} ({'diverged' if div['qg-ddpg'] else 'inside'})")
    return {"claim": claim, "paper": paper, "ours": ours, "test": test, "p_value": None,
            "holds": bool(div["ddpg"] and not div["qg-ddpg"])}
