"""s003's claim code against hand-computed tables (exact McNemar, Clopper–Pearson, pairing)."""

import math
import re

import pytest

from precise_insert.experiments.s003_claims import (
    clopper_pearson,
    mcnemar_greater,
    pair_outcomes,
    paired_claim,
    rate_claim,
)


def _binom_tail(k: int, n: int) -> float:
    """P(X >= k), X ~ Binomial(n, 1/2), by counting."""
    return sum(math.comb(n, j) for j in range(k, n + 1)) / 2**n


def _rows(successes, radius_mm=(1.0,), first_seed=2_000_000):
    """Episode rows with reset seeds first_seed + i and offsets (r, 0) cycling radius_mm."""
    rows = []
    for i, ok in enumerate(successes):
        r = radius_mm[i % len(radius_mm)] * 1e-3
        rows.append({"seed": first_seed + i, "hole_offset_x_m": r, "hole_offset_y_m": 0.0,
                     "hole_radius_m": r, "success": bool(ok)})
    return rows


@pytest.mark.parametrize(("a_only", "b_only"), [(17, 4), (5, 0), (3, 3), (0, 6), (12, 30)])
def test_mcnemar_is_the_binomial_tail_of_the_discordant_pairs(a_only, b_only):
    want = _binom_tail(a_only, a_only + b_only)
    got = mcnemar_greater(a_only, b_only)
    assert got == pytest.approx(want, rel=1e-9), f"{a_only} vs {b_only}: p {got}, want {want}"


def test_mcnemar_known_values():
    # 17 vs 4 discordant pairs (s003's TD3 T̂1 vs slide, session 7): two-sided 0.0072
    assert mcnemar_greater(17, 4) == pytest.approx(7547 / 2**21, rel=1e-9)
    assert mcnemar_greater(5, 0) == pytest.approx(1 / 32), "5 of 5 discordant: p = 2^-5"
    assert mcnemar_greater(0, 0) == 1.0, "no discordant pair: no evidence"
    with pytest.raises(ValueError, match="a_only"):
        mcnemar_greater(-1, 2)
    with pytest.raises(ValueError, match="b_only"):
        mcnemar_greater(1, 2.0)


def test_clopper_pearson_known_values():
    low, high = clopper_pearson(20, 20)
    assert low == pytest.approx(0.025 ** (1 / 20), rel=1e-9), "all successes: low = (α/2)^(1/n)"
    assert high == 1.0
    low, high = clopper_pearson(0, 10)
    assert low == 0.0 and high == pytest.approx(1 - 0.025 ** (1 / 10), rel=1e-9)
    with pytest.raises(ValueError, match="successes"):
        clopper_pearson(11, 10)
    with pytest.raises(ValueError, match="trials"):
        clopper_pearson(0, 0)


def test_pairs_by_reset_seed_and_checks_the_offsets():
    a = {0: _rows([1, 1, 0, 1]), 1: _rows([0, 1, 1, 1])}
    control = list(reversed(_rows([1, 0, 0, 0])))  # order must not matter
    pairs = pair_outcomes(a, control)
    assert pairs == [(True, True), (True, False), (False, False), (True, False),
                     (False, True), (True, False), (True, False), (True, False)]
    moved = _rows([1, 0, 0, 0])
    moved[2]["hole_offset_x_m"] += 1e-3
    with pytest.raises(ValueError, match="hole offsets differ"):
        pair_outcomes(a, moved)
    with pytest.raises(ValueError, match="missing"):
        pair_outcomes(a, _rows([1, 0, 0]))
    with pytest.raises(ValueError, match="seed 1"):
        pair_outcomes(a, {0: _rows([1, 1, 1, 1])})


def test_paired_claim_counts_and_holds():
    # learner inserts 10 of 12, its untrained policy 2 of 12, per seed pairs
    learner = {0: _rows([1] * 5 + [0]), 1: _rows([1] * 5 + [0])}
    untrained = {0: _rows([1, 0, 0, 0, 0, 0]), 1: _rows([0, 0, 0, 0, 0, 1])}
    c = paired_claim("c", "p", learner, untrained, name_a="L", name_b="U")
    # discordant: seed 0: 4 only L; seed 1: 5 only L, 1 only U
    assert "9 only L, 1 only U" in c["ours"], c["ours"]
    assert c["p_value"] == pytest.approx(_binom_tail(9, 10))
    assert c["holds"] is True
    c = paired_claim("c", "p", untrained, learner, name_a="U", name_b="L")
    assert c["holds"] is False and c["p_value"] == pytest.approx(_binom_tail(1, 10))
    none = paired_claim("c", "p", {}, untrained, name_a="L", name_b="U")
    assert none["holds"] is False and none["p_value"] is None


def test_rate_claim_within_5mm():
    # strata r <= 2.5 mm and 2.5 < r <= 5 mm; the 8 mm episodes are outside the bin
    rows = {0: _rows([1, 1, 0, 1, 1, 0], radius_mm=(1.0, 4.0, 8.0)),
            1: _rows([1, 1, 1, 1, 1, 1], radius_mm=(1.0, 4.0, 8.0))}
    c = rate_claim("c", "p", rows, name="L")
    assert "8/8 inserted" in c["ours"], c["ours"]
    assert c["holds"] is True and c["p_value"] == pytest.approx(1.0)
    rows[1][1]["success"] = False  # one 4 mm miss: stratum 2 at 3/4
    c = rate_claim("c", "p", rows, name="L")
    # area weights 4.9 % and 14.7 % (pi 2.5² : pi (5² - 2.5²)): 1 and 0.75 -> 0.8125
    got = float(re.search(r"area-weighted ([0-9.]+) %", c["ours"]).group(1))
    assert got == pytest.approx(81.25, abs=0.051), c["ours"]
    assert c["holds"] is False
    assert c["p_value"] == pytest.approx(1 - 0.95**8, rel=1e-9), "P(X <= 7 | n 8, 0.95)"
