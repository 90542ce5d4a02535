"""Seed 001's fuzzy reward cross-checked against scikit-fuzzy on a grid of inputs.

Two independent routes through scikit-fuzzy:

1. The control API (``skfuzzy.control``) builds the same Mamdani system
   (triangular terms, AND = min) and reports each rule's firing strength;
   these must equal ours.
2. The weighted-average defuzzifier of eq 23 must equal the centroid
   (``skfuzzy.defuzz``) of the sum of the rules' output triangles scaled by
   their firing strengths (equal-width triangles built with ``skfuzzy.trimf``):
   the centroid of Σ ζ_i·tri(c_i) is Σ ζ_i c_i / Σ ζ_i when every triangle has
   the same area and is symmetric about its centre c_i.
"""

import itertools

import numpy as np
import pytest

from precise_insert import rewards as R

skfuzzy = pytest.importorskip("skfuzzy")
ctrl = pytest.importorskip("skfuzzy.control")

PARAMS = R.FuzzyRewardParams()
F_GRID = np.linspace(0.0, 0.030, 7)  # N
D_GRID = np.linspace(0.0, 400e-6, 9)  # m


def _trimf_terms(universe, peaks):
    """skfuzzy triangles for a partition with the given peaks (shoulders at the ends)."""
    terms = []
    for j, c in enumerate(peaks):
        left = peaks[j - 1] if j > 0 else c
        right = peaks[j + 1] if j + 1 < len(peaks) else c
        terms.append(skfuzzy.trimf(universe, [left, c, right]))
    return terms


def _skfuzzy_system():
    f_univ = np.linspace(0.0, PARAMS.f_r_max, 301)
    d_univ = np.linspace(0.0, PARAMS.d_z_max, 401)
    out_univ = np.linspace(-1.25, 0.25, 1501)
    f_r = ctrl.Antecedent(f_univ, "f_r")
    d_z = ctrl.Antecedent(d_univ, "d_z")
    out = ctrl.Consequent(out_univ, "r2")
    for j, mf in enumerate(_trimf_terms(f_univ, PARAMS.f_r_peaks)):
        f_r[f"f{j}"] = mf
    for j, mf in enumerate(_trimf_terms(d_univ, PARAMS.d_z_peaks)):
        d_z[f"d{j}"] = mf
    centres = sorted({c for row in PARAMS.rule_table for c in row})
    for c in centres:
        out[f"c{c:+.2f}"] = skfuzzy.trimf(out_univ, [c - 0.25, c, c + 0.25])
    rules = {}
    for i, j in itertools.product(range(len(PARAMS.f_r_peaks)), range(len(PARAMS.d_z_peaks))):
        c = PARAMS.rule_table[i][j]
        rules[(i, j)] = ctrl.Rule(f_r[f"f{i}"] & d_z[f"d{j}"], out[f"c{c:+.2f}"])
    system = ctrl.ControlSystem(list(rules.values()))
    return system, rules, f_univ, d_univ


def test_memberships_match_skfuzzy_trimf():
    f_univ = np.linspace(0.0, PARAMS.f_r_max, 301)
    ours = R.fuzzy_memberships(f_univ, PARAMS.f_r_peaks)
    for j, mf in enumerate(_trimf_terms(f_univ, PARAMS.f_r_peaks)):
        np.testing.assert_allclose(ours[:, j], mf, atol=1e-12, err_msg=f"f_r term {j}")


# skfuzzy 0.5's own defuzzifier trips a numpy deprecation; not ours.
@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_firing_strengths_match_skfuzzy_control():
    system, rules, _, _ = _skfuzzy_system()
    sim = ctrl.ControlSystemSimulation(system, flush_after_run=10_000)
    worst = 0.0
    for f, d in itertools.product(F_GRID, D_GRID):
        sim.input["f_r"] = f
        sim.input["d_z"] = d
        sim.compute()
        ours = R.fuzzy_firing_strengths(f, d, PARAMS)
        for (i, j), rule in rules.items():
            diff = abs(float(rule.aggregate_firing[sim]) - ours[i, j])
            worst = max(worst, diff)
    assert worst < 1e-9, f"firing strengths differ from skfuzzy by up to {worst}"


def test_weighted_average_equals_skfuzzy_centroid_of_scaled_sum():
    out_univ = np.linspace(-1.25, 0.25, 1501)
    table = np.asarray(PARAMS.rule_table)
    worst = 0.0
    for f, d in itertools.product(F_GRID, D_GRID):
        zeta = R.fuzzy_firing_strengths(f, d, PARAMS)
        aggregate = np.zeros_like(out_univ)
        for (i, j), z in np.ndenumerate(zeta):
            c = table[i, j]
            aggregate += z * skfuzzy.trimf(out_univ, [c - 0.25, c, c + 0.25])
        expected = skfuzzy.defuzz(out_univ, aggregate, "centroid")
        got = float(R.fuzzy_reward(f, d, PARAMS))
        worst = max(worst, abs(got - expected))
    assert worst < 1e-6, f"weighted average differs from skfuzzy centroid by up to {worst}"
