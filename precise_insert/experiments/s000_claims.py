"""Seed 000's headline claims, computed from s000's stored episodes (``table.json`` ``claims``).

Each claim is ``{"claim", "paper", "ours", "test", "p_value", "holds"}``
(DESIGN.md, "Claims"); ``holds`` comes from the test, never by hand:

- steps per insertion, method A < method B: one-sided Mann–Whitney U over the
  evaluation trials pooled over seeds (``eval_*.json``); a trial that did not
  insert ranks behind every inserted one (its steps count as ``max_steps + 1``),
  so a method cannot win by failing. Holds when p < 0.05 with >= 30 trials per
  method (issue 29).
- pretraining: per seed, the env step from which the training score (episode
  return, seed 000 Fig. 6) stays positive (:func:`steps_until_score_positive`),
  with vs without pretraining on the same seed. Holds when it is smaller with
  pretraining on every one of >= 3 seeds (a run that never gets there counts
  as later than any that does); the p-value is the one-sided sign test over
  the seeds (0.125 is its floor at 3 seeds, so p < 0.05 needs >= 5).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

ALPHA = 0.05
MIN_TRIALS = 30
MIN_SEEDS = 3
SCORE_WINDOW = 10

__all__ = [
    "episodes_of",
    "pretraining_claim",
    "steps_claim",
    "steps_for_test",
    "steps_until_score_positive",
]


def episodes_of(paths: list[Path]) -> list[dict]:
    """The episode rows of ``eval_<name>.json`` files, concatenated in order."""
    rows: list[dict] = []
    for p in paths:
        rows += json.loads(Path(p).read_text())["episodes"]
    return rows


def steps_for_test(episodes: list[dict], max_steps: int) -> np.ndarray:
    """Steps of each trial, ``max_steps + 1`` for a trial that did not insert."""
    return np.array([float(e["steps"]) if e["success"] else float(max_steps + 1)
                     for e in episodes])


def _summary(episodes: list[dict]) -> str:
    ok = [e["steps"] for e in episodes if e["success"]]
    mean = f"{np.mean(ok):.1f}" if ok else "–"
    return f"{mean} steps ({len(ok)}/{len(episodes)} inserted)"


def steps_claim(claim: str, paper: str, a: list[dict], b: list[dict], *, name_a: str,
                name_b: str, max_steps: int, min_trials: int = MIN_TRIALS) -> dict:
    """"``name_a`` needs fewer steps than ``name_b``": one-sided Mann–Whitney on the trials.

    Args:
        claim, paper: the claim and the paper's figures, as text.
        a, b: evaluation episodes (``steps``, ``success``) of the two methods.
        max_steps: the episodes' step limit (a failure counts as one more).
        min_trials: trials each method needs for the claim to hold (seed 000: 30).

    Returns:
        The claim row; ``ours`` gives both means, inserted counts and the ratio
        of the means over all trials (failures at ``max_steps + 1``).
    """
    from scipy.stats import mannwhitneyu

    xa, xb = steps_for_test(a, max_steps), steps_for_test(b, max_steps)
    p = float(mannwhitneyu(xa, xb, alternative="less").pvalue) if xa.size and xb.size else None
    ratio = float(xa.mean() / xb.mean()) if xa.size and xb.size else float("nan")
    enough = min(xa.size, xb.size) >= min_trials
    ours = (f"{name_a} {_summary(a)} vs {name_b} {_summary(b)}; ratio of means {ratio:.2f}"
            f" ({'fewer' if ratio < 1 else 'not fewer'} by {abs(1 - ratio) * 100:.0f} %)")
    return {"claim": claim, "paper": paper, "ours": ours,
            "test": (f"Mann-Whitney U one-sided ({name_a} < {name_b}), {xa.size} vs {xb.size}"
                     f" trials, failures ranked last; holds if p < {ALPHA} and >= "
                     f"{min_trials} trials each"),
            "p_value": p, "holds": bool(p is not None and p < ALPHA and enough)}


def steps_until_score_positive(steps: np.ndarray, returns: np.ndarray, *,
                               window: int = SCORE_WINDOW) -> int | None:
    """Env step from which the training score stays positive (seed 000 Fig. 6).

    Args:
        steps: (E,) cumulative env steps at the end of each finished episode.
        returns: (E,) the episodes' returns (the "score" at episode end).
        window: trailing episodes W of the mean.

    Returns:
        The env step at the end of the first episode k such that the mean
        return over the trailing ``window`` episodes (fewer at the start) is
        > 0 at k and at every later episode; None when the last one is <= 0
        or there are no episodes.
    """
    r = np.asarray(returns, dtype=float)
    s = np.asarray(steps, dtype=float)
    if r.shape != s.shape or r.ndim != 1:
        raise ValueError(f"steps and returns must be equal-length vectors, got {s.shape} "
                         f"and {r.shape}")
    if r.size == 0:
        return None
    c = np.concatenate([[0.0], np.cumsum(r)])
    idx = np.arange(1, r.size + 1)
    lo = np.maximum(idx - window, 0)
    mean = (c[idx] - c[lo]) / (idx - lo)
    bad = np.flatnonzero(~(mean > 0))
    if bad.size and bad[-1] == r.size - 1:
        return None
    first = 0 if not bad.size else bad[-1] + 1
    return int(s[first])


def pretraining_claim(with_pre: list[int | None], without: list[int | None], *,
                      budget: int) -> dict:
    """"With pretraining the score turns positive in fewer steps", per seed (sign test).

    Args:
        with_pre, without: :func:`steps_until_score_positive` per seed (same seeds,
            same order); None = never within the run.
        budget: env steps of each run (None counts as ``budget + 1``).
    """
    from scipy.stats import binomtest

    if len(with_pre) != len(without):
        raise ValueError(f"need one value per seed in both, got {with_pre} and {without}")
    n = len(with_pre)
    a = [budget + 1 if v is None else v for v in with_pre]
    b = [budget + 1 if v is None else v for v in without]
    wins = sum(x < y for x, y in zip(a, b, strict=True))
    p = float(binomtest(wins, n, 0.5, alternative="greater").pvalue) if n else None
    return {"claim": "with pretraining the training score turns positive in fewer env steps "
                     "than without (Fig. 6)",
            "paper": "positive after ~500 steps with pretraining, ~1000 without (Fig. 6)",
            "ours": (f"env step from which the trailing-{SCORE_WINDOW}-episode mean score stays"
                     f" > 0, per seed (None = not within {budget} steps): with pretraining "
                     f"{with_pre}, without {without}; fewer with pretraining on {wins} of "
                     f"{n} seeds"),
            "test": (f"sign test one-sided over seeds; holds if fewer on every seed and >= "
                     f"{MIN_SEEDS} seeds (issue 29; p >= 0.125 at 3 seeds)"),
            "p_value": p, "holds": bool(n >= MIN_SEEDS and wins == n)}
