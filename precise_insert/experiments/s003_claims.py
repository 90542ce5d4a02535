"""Seed 003's headline claims, computed from s003's stored per-episode outcomes.

Each claim is ``{"claim", "paper", "ours", "test", "p_value", "holds"}``
(DESIGN.md, "Claims"); ``holds`` is computed here, never typed.

Episodes are the rows of each trial's ``final_episodes.json``
(:func:`precise_insert.learning.sb3_evaluate.rollout`'s row: ``seed`` = the
reset seed, ``hole_offset_x_m``/``_y_m``, ``hole_radius_m``, ``success``).
Every method and control of one design is evaluated on the same stratified
hole offsets with the same reset seeds, so episodes pair by reset seed:

- learner vs its own untrained policy: pairs (training seed s, reset seed),
  the learner of seed s against the untrained model of seed s;
- learner vs a deterministic control (zero action, scripted slide): pairs
  (s, reset seed), the learner of seed s against the control's episode on
  that reset seed (the control is evaluated once; its outcome on a reset
  seed is a pure function of that seed, so it is the same for every s).

"A inserts more often than B" is the one-sided exact McNemar test: among the
discordant pairs (one inserted, the other not), the number where A inserted
is Binomial(n_discordant, 1/2) under "no difference"; p =
P(X >= n_A_only) (``scipy.stats.binomtest(..., alternative="greater")``,
half the two-sided p when that is below 1). Holds when p < :data:`ALPHA`.
Caveat: pairs that share a hole offset across training seeds are not
independent draws of the offset (the offsets are the same for every seed),
so the test is about these offsets; the design uses many offsets per stratum
to make that a small restriction.

"Reaches >= 95 % within r <= 5 mm": the episodes with hole radius <= 5 mm,
pooled over seeds (the two inner strata); the rate is area-weighted over the
two strata (:func:`~precise_insert.experiments.s003_table.table_i`), the
interval is the 95 % Clopper–Pearson interval of the raw count, the p-value
the exact binomial test of "rate >= 95 %" (one-sided, alternative "less":
small p = the data reject 95 %). Holds when the area-weighted rate is >= 95 %
(then the test cannot reject it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from precise_insert.experiments.s003_table import table_i

ALPHA = 0.05
TARGET_LE_5MM = 0.95

__all__ = [
    "ALPHA",
    "TARGET_LE_5MM",
    "clopper_pearson",
    "mcnemar_greater",
    "pair_outcomes",
    "paired_claim",
    "rate_claim",
]


def mcnemar_greater(a_only: int, b_only: int) -> float:
    """One-sided exact McNemar p-value of "A succeeds more often than B".

    Args:
        a_only: discordant pairs where only A succeeded.
        b_only: discordant pairs where only B succeeded.

    Returns:
        P(X >= a_only) for X ~ Binomial(a_only + b_only, 1/2); 1.0 when there
        are no discordant pairs.
    """
    from scipy.stats import binomtest

    for name, v in (("a_only", a_only), ("b_only", b_only)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
    n = int(a_only) + int(b_only)
    if n == 0:
        return 1.0
    return float(binomtest(int(a_only), n, 0.5, alternative="greater").pvalue)


def clopper_pearson(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper–Pearson) interval of a binomial rate, as fractions ``(low, high)``."""
    from scipy.stats import binomtest

    if isinstance(trials, bool) or not isinstance(trials, (int, np.integer)) or trials < 1:
        raise ValueError(f"trials must be an integer >= 1, got {trials!r}")
    if (isinstance(successes, bool) or not isinstance(successes, (int, np.integer))
            or not 0 <= successes <= trials):
        raise ValueError(f"successes must be an integer in [0, {trials}], got {successes!r}")
    ci = binomtest(int(successes), int(trials)).proportion_ci(confidence, method="exact")
    return float(ci.low), float(ci.high)


def _key(row: dict) -> int:
    return int(row["seed"])


def _offset(row: dict) -> tuple[float, float]:
    return float(row["hole_offset_x_m"]), float(row["hole_offset_y_m"])


def pair_outcomes(a: dict[int, Sequence[dict]], b: dict[int, Sequence[dict]] | Sequence[dict]
                  ) -> list[tuple[bool, bool]]:
    """(A inserted, B inserted) for every pair (training seed, reset seed).

    Args:
        a: episodes of A per training seed.
        b: episodes of B per training seed (same seeds as ``a``), or one list of
            a deterministic control's episodes used for every seed.

    Raises:
        ValueError: a reset seed of A has no episode in B, or the paired
            episodes' hole offsets differ (not the same evaluation set).
    """
    pairs = []
    for s, rows_a in sorted(a.items()):
        rows_b = b if not isinstance(b, dict) else b.get(s)
        if rows_b is None:
            raise ValueError(f"seed {s} of A has no episodes in B")
        by_seed = {_key(r): r for r in rows_b}
        for r in rows_a:
            other = by_seed.get(_key(r))
            if other is None:
                raise ValueError(f"reset seed {_key(r)} (training seed {s}) is missing in B")
            if not np.allclose(_offset(r), _offset(other), rtol=0, atol=1e-12):
                raise ValueError(f"reset seed {_key(r)}: hole offsets differ, {_offset(r)} vs "
                                 f"{_offset(other)}")
            pairs.append((bool(r["success"]), bool(other["success"])))
    return pairs


def paired_claim(claim: str, paper: str, a: dict[int, Sequence[dict]], b, *, name_a: str,
                 name_b: str) -> dict:
    """"``name_a`` inserts more often than ``name_b`` on the same offsets" (one-sided McNemar).

    ``a``/``b`` as for :func:`pair_outcomes`; a method with no finished seed
    gives a claim that does not hold (``p_value`` None).
    """
    test = (f"exact McNemar one-sided ({name_a} > {name_b}) on episodes paired by training "
            f"seed and reset seed (same hole offsets): binomtest(only-{name_a}, discordant, "
            f"0.5, 'greater'); holds if p < {ALPHA}")
    if not a:
        return {"claim": claim, "paper": paper, "ours": f"{name_a}: no finished seed",
                "test": test, "p_value": None, "holds": False}
    pairs = pair_outcomes(a, b)
    n = len(pairs)
    ka = sum(x for x, _ in pairs)
    kb = sum(y for _, y in pairs)
    a_only = sum(x and not y for x, y in pairs)
    b_only = sum(y and not x for x, y in pairs)
    p = mcnemar_greater(a_only, b_only)
    ours = (f"{name_a} {ka}/{n} vs {name_b} {kb}/{n} inserted ({len(a)} seed(s)); discordant "
            f"pairs: {a_only} only {name_a}, {b_only} only {name_b}")
    return {"claim": claim, "paper": paper, "ours": ours, "test": test, "p_value": p,
            "holds": bool(p < ALPHA)}


def rate_claim(claim: str, paper: str, rows_by_seed: dict[int, Sequence[dict]], *, name: str,
               radius: float = 5e-3, target: float = TARGET_LE_5MM) -> dict:
    """"``name`` reaches >= ``target`` success within r <= ``radius``" (module docstring)."""
    from scipy.stats import binomtest

    rows = [r for s in sorted(rows_by_seed) for r in rows_by_seed[s]
            if float(r["hole_radius_m"]) <= radius]
    test = (f"episodes with r <= {radius * 1e3:g} mm pooled over seeds; area-weighted rate; "
            f"95 % Clopper-Pearson interval of the raw count; p = exact binomial test of rate "
            f">= {100 * target:g} % (one-sided, 'less'); holds if the area-weighted rate >= "
            f"{100 * target:g} %")
    if not rows:
        return {"claim": claim, "paper": paper, "ours": f"{name}: no episode with r <= "
                f"{radius * 1e3:g} mm yet", "test": test, "p_value": None, "holds": False}
    k = int(sum(bool(r["success"]) for r in rows))
    n = len(rows)
    weighted = table_i([float(r["hole_radius_m"]) for r in rows],
                       [bool(r["success"]) for r in rows])
    rate = weighted["le_5mm"]["success_rate"] if radius == 5e-3 else k / n
    low, high = clopper_pearson(k, n)
    p = float(binomtest(k, n, target, alternative="less").pvalue)
    ours = (f"{name}: {k}/{n} inserted with r <= {radius * 1e3:g} mm ({len(rows_by_seed)} "
            f"seed(s)), area-weighted {100 * rate:.1f} % (raw 95 % CI {100 * low:.1f}–"
            f"{100 * high:.1f} %)")
    holds = bool(not math.isnan(rate) and rate >= target)
    return {"claim": claim, "paper": paper, "ours": ours, "test": test, "p_value": p,
            "holds": holds}


# ------------------------------------------------------------------ s003's claims
_PAPER_VS_UNTRAINED = ("Table I: short runs insert 67.62–92.83 % in total (long runs up to "
                       "97.32 %), learning up from a low start (Fig. 4)")
_PAPER_LE_5MM = {"sac_t1": "Table I: SAC T̂1 100 % (short) / 99.75 % (long) within r <= 5 mm",
                 "td3_t1": "Table I: TD3 T̂1 96.30 % (short) / 99.75 % (long) within r <= 5 mm"}
_PAPER_PPO = "§IV-B: 'the training with PPO did not yield any significant success'"


def s003_claims(episodes: dict, cfg: dict) -> list[dict]:
    """The claims of seed 003 from the stored episodes of every reading of a design.

    Args:
        episodes: ``{noise: {key: {seed: [rows]}}}`` with ``key`` a method of
            :data:`~precise_insert.experiments.s003.METHODS`, its ``<key>_untrained``
            policy, or a control of :data:`~precise_insert.experiments.s003.CONTROLS`
            (one seed, 0).
        cfg: the design (its ``readings``: methods and controls per noise reading).

    Returns:
        Per reading (main first): each SAC/TD3 configuration vs its untrained
        policy; each learner vs the zero action of its action set and vs the
        straight slide; SAC T̂1 and TD3 T̂1 >= 95 % within r <= 5 mm; PPO T̂1 below
        SAC T̂1 and below TD3 T̂1. A claim on a method outside the design is left out.
    """
    from precise_insert.experiments.s003 import CONTROLS, METHODS, NOISE_LABELS, UNTRAINED

    out = []
    for noise, part in cfg["readings"].items():
        eps, tag = episodes.get(noise, {}), NOISE_LABELS[noise]
        methods = list(part["methods"])

        def seeds_of(key, _eps=eps):
            return _eps.get(key, {})

        def label(key):
            return METHODS[key][0]

        for key in methods:
            if not key.startswith(("sac", "td3")):
                continue
            a, b = seeds_of(key), seeds_of(key + UNTRAINED)
            common = sorted(set(a) & set(b))
            out.append(paired_claim(
                f"{label(key)} inserts more often than its own untrained policy on the same "
                f"offsets{tag}", _PAPER_VS_UNTRAINED, {s: a[s] for s in common},
                {s: b[s] for s in common}, name_a=label(key), name_b="untrained"))
        for key in methods:
            zero = "zero_t1" if METHODS[key][2] == "slide2" else "zero_t2"
            for control in (zero, "straight"):
                if control not in part["controls"]:
                    continue
                rows = seeds_of(control).get(0)
                a = seeds_of(key) if rows is not None else {}
                out.append(paired_claim(
                    f"{label(key)} inserts more often than the {CONTROLS[control][0]} on the "
                    f"same offsets{tag}", "no such control in the paper", a, rows or [],
                    name_a=label(key), name_b=control))
        for key in ("sac_t1", "td3_t1"):
            if key in methods:
                out.append(rate_claim(
                    f"{label(key)} reaches >= 95 % success within r <= 5 mm{tag}",
                    _PAPER_LE_5MM[key], seeds_of(key), name=label(key)))
        if "ppo_t1" in methods:
            for key in ("sac_t1", "td3_t1"):
                if key not in methods:
                    continue
                a, b = seeds_of(key), seeds_of("ppo_t1")
                common = sorted(set(a) & set(b))
                out.append(paired_claim(
                    f"PPO T̂1 inserts less often than {label(key)} on the same offsets{tag}",
                    _PAPER_PPO, {s: a[s] for s in common}, {s: b[s] for s in common},
                    name_a=label(key), name_b="PPO T̂1"))
    return out
