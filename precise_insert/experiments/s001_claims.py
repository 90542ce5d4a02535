"""Seed 001's headline claims, computed from s001's stored episodes (``table.json`` ``claims``).

Each claim is ``{"claim", "paper", "ours", "test", "p_value", "holds"}``;
``holds`` is computed, never typed. Every claim runs with the paper's 30 mN
radial-force failure stop on (:data:`~precise_insert.experiments.s001.RADIAL_STOP`):

- steps: NAF on GMR vs GMR alone, one-sided Mann–Whitney over the evaluation
  trials pooled over seeds, a trial that did not insert ranked last
  (:func:`~precise_insert.experiments.s000_claims.steps_claim`); holds at
  p < 0.05 with >= 20 trials each (issue 29).
- f_m: the mean over trials of each trial's peak radial force, NAF at or
  below GMR's (point estimates; the p-value is the one-sided Mann–Whitney
  test that NAF's peaks are higher, for the reader), *while inserting*: it
  holds only if NAF's success rate is not below GMR alone's (one-sided Fisher
  exact, p >= 0.05), since a residual that never touches the part keeps f_m
  at zero (the 2026-12-23 priced-failure run: 0/30 inserted at 9.8 mN).
- episodes to a stable policy (the paper's reward-variation criterion, per
  seed): NAF < DDPG < ANAF holds only where the 95 % t-intervals over seeds
  separate; a seed that never got there is censored at its episode count and
  makes its method's upper end infinite.
- the triode: NAF on GMR inserts with the stop on, the 95 % Wilson interval's
  lower end above 50 %.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from precise_insert.experiments.s000_claims import episodes_of, steps_claim

__all__ = ["MIN_TRIALS", "claims", "stable_interval"]

MIN_TRIALS = 20


def stable_interval(values: list[int | None], episodes: list[int]) -> tuple[float, float, float]:
    """(mean, low, high) of episodes-until-stable over seeds, 95 % t-interval.

    Args:
        values: per seed, the episode count, or None where the seed never got there.
        episodes: per seed, the episodes it ran (a None counts as this, censored).
    """
    from scipy.stats import t

    if len(values) != len(episodes) or not values:
        raise ValueError(f"values and episodes must be equal-length and non-empty, got "
                         f"{len(values)} and {len(episodes)}")
    x = np.array([float(e if v is None else v) for v, e in zip(values, episodes, strict=True)])
    mean = float(x.mean())
    half = (float(t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
            if x.size > 1 else math.inf)
    high = math.inf if any(v is None for v in values) else mean + half
    return mean, mean - half, high


def _episodes(runs: Path, task: str, kind: str, seeds: int, name: str) -> list[dict]:
    paths = [runs / task / kind / f"seed{s}" / f"eval_{name}.json" for s in range(seeds)]
    return episodes_of([p for p in paths if p.exists()])


def claims(runs: Path, grouped: dict, b: dict) -> list[dict]:
    """Seed 001's claims (module docstring) from the run folders under ``runs``."""
    seeds = b["seeds"]
    gmr = _episodes(runs, "pin_header", "gmr_alone", seeds, "gmr_alone")
    naf = _episodes(runs, "pin_header", "naf_gmr", seeds, "final")
    out = [steps_claim(
        "NAF on GMR needs fewer steps than GMR alone, with the 30 mN failure stop on",
        "25 vs 41 steps (Fig. 10, Table II)", naf, gmr, name_a="NAF on GMR",
        name_b="GMR alone", max_steps=b["max_steps"], min_trials=MIN_TRIALS)]
    out.append(_force_claim(naf, gmr))
    out.append(_stability_claim(grouped))
    out.append(_triode_claim(_episodes(runs, "triode", "naf_gmr", 1, "final")))
    return out


def _force_claim(naf: list[dict], gmr: list[dict]) -> dict:
    from scipy.stats import fisher_exact, mannwhitneyu

    claim = "NAF on GMR keeps f_m at or below GMR alone's (30 mN stop on)"
    paper = "NAF 12.24 mN (Table II); GMR alone not given"
    f = {k: np.array([e["max_radial_force"] for e in v if e["max_radial_force"] is not None],
                     dtype=float) for k, v in (("naf", naf), ("gmr", gmr))}
    test = ("f_m = mean over trials of the peak radial force; holds if NAF's <= GMR's and NAF "
            "inserts as often (one-sided Fisher exact that NAF inserts less, p >= 0.05); "
            "p_value: one-sided Mann-Whitney U that NAF's peaks are higher")
    if not f["naf"].size or not f["gmr"].size:
        return {"claim": claim, "paper": paper, "ours": "not measured", "test": test,
                "p_value": None, "holds": None}
    p = float(mannwhitneyu(f["naf"], f["gmr"], alternative="greater").pvalue)
    inserted = {k: sum(bool(e["success"]) for e in v) for k, v in (("naf", naf), ("gmr", gmr))}
    p_fewer = float(fisher_exact([[inserted["naf"], len(naf) - inserted["naf"]],
                                  [inserted["gmr"], len(gmr) - inserted["gmr"]]],
                                 alternative="less").pvalue)
    ours = (f"NAF {1e3 * f['naf'].mean():.1f} mN vs GMR alone {1e3 * f['gmr'].mean():.1f} mN "
            f"({f['naf'].size} vs {f['gmr'].size} trials); inserted {inserted['naf']}/{len(naf)} "
            f"vs {inserted['gmr']}/{len(gmr)} (Fisher p = {p_fewer:.2g} that NAF inserts less)")
    return {"claim": claim, "paper": paper, "ours": ours, "test": test, "p_value": p,
            "holds": bool(f["naf"].mean() <= f["gmr"].mean() and p_fewer >= 0.05)}


def _stability_claim(grouped: dict) -> dict:
    claim = "episodes to a stable policy: NAF < DDPG < ANAF"
    paper = "~160 < ~200 < ~250 episodes (Fig. 9, 5 seeds)"
    test = ("the paper's criterion per seed (episode return varies < 1 over a trailing window "
            "of 10); 95 % t-intervals over seeds, a seed never stable censored at its episode "
            "count (upper end infinite); holds only if the intervals separate in that order")
    order = ("naf_gmr", "ddpg_gmr", "naf_no_initial")
    runs = {k: grouped.get(("pin_header", k), []) for k in order}
    if not all(runs.values()):
        return {"claim": claim, "paper": paper, "ours": "not measured", "test": test,
                "p_value": None, "holds": None}
    iv = {k: stable_interval([r["episodes_until_reward_stable"] for r in rs],
                             [r["episodes"] for r in rs]) for k, rs in runs.items()}
    ours = "; ".join(f"{k} {m:.0f} [{lo:.0f}, {hi:.0f}] ({len(runs[k])} seeds, "
                     f"{sum(r['episodes_until_reward_stable'] is None for r in runs[k])} never)"
                     for k, (m, lo, hi) in iv.items())
    holds = iv["naf_gmr"][2] < iv["ddpg_gmr"][1] and iv["ddpg_gmr"][2] < iv["naf_no_initial"][1]
    return {"claim": claim, "paper": paper, "ours": ours, "test": test, "p_value": None,
            "holds": bool(holds)}


def _triode_claim(episodes: list[dict]) -> dict:
    from precise_insert.experiments.report import success_interval

    claim = "the triode inserts within the 30 mN stop (NAF on GMR)"
    paper = "inserts in 42 steps (Fig. 12)"
    test = "95 % Wilson interval of the success rate; holds if its lower end is above 50 %"
    if not episodes:
        return {"claim": claim, "paper": paper, "ours": "not measured (no triode run)",
                "test": test, "p_value": None, "holds": None}
    k, n = sum(bool(e["success"]) for e in episodes), len(episodes)
    low, high = success_interval(k, n)
    ends: dict[str, int] = {}
    for e in episodes:
        ends[str(e["end_reason"])] = ends.get(str(e["end_reason"]), 0) + 1
    return {"claim": claim, "paper": paper,
            "ours": f"{k}/{n} inserted (Wilson {low:.0f}-{high:.0f} %), ends {ends}",
            "test": test, "p_value": None, "holds": bool(low > 50.0)}
