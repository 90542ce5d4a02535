"""Seed 004 Fig. 2 on the core's DDPG critic (frozen chain policy a = −1).

What the measurement shows here, and what the training test asserts (seeded,
torch single-threaded, so the numbers below are reproduced bitwise):
n = 100 states, γ = 0.99, 2000 updates (batch 64, Adam 1e-3, no target
network), snapshots every 100 updates after the first 500, seeds 0 and 1.

| condition | spread k<=10 | spread k>50 | mean bias | below LB |
|---|---|---|---|---|
| chain | 3.6 | 1.1 | −0.2 | 42 % |
| ZA | 10.9 | 16.0 | +1.9 | 49 % |
| ZA+QG | 2.7 | 6.9 | +6.1 | 18 % |

Discrepancy with seed 004: the paper states that the spread of the
predicted Q falls with zero actions and that with QG bounds every prediction
lies inside the bounds. Here (as in helper E's independent prototype, 6000
updates, 3 seeds) zero actions INCREASE the spread several-fold; the QG
bounds cut ZA's spread and the share of predictions outside the bounds, but
predictions still fall below the lower bound (the clip acts on targets, not
on predictions) and QG over-estimates (the lower bound pushes up, nothing
pulls down to Q* as fast). The training test asserts exactly these findings,
with margins; nothing was tuned to pass.
"""

import numpy as np
import pytest
import torch
from matplotlib.figure import Figure

from precise_insert.experiments.s004_fig2 import CONDITIONS, figure, measure, run_condition
from precise_insert.testing import chain_q_star


@pytest.mark.parametrize("condition", ["chain", "ZA+QG"])
def test_the_chain_edges_lower_bound_equals_q_star(condition):
    """The chain graph is complete for the chain policy: LB = Q*(k) exactly (analytic)."""
    torch.set_num_threads(1)
    r = run_condition(condition, 0, updates=20, n_states=10, snapshot_every=5)
    q_star = chain_q_star(10, 0.99)["toward"]
    assert np.allclose(r["lower"], q_star, atol=1e-12), (r["lower"], q_star)
    assert np.all(r["upper"] >= q_star)
    assert r["snapshots"].shape == (3, 10) and np.isfinite(r["snapshots"]).all()


def test_measure_and_figure_shapes():
    torch.set_num_threads(1)
    result = measure(seeds=(0,), updates=12, n_states=6, snapshot_every=3)
    assert set(result) == set(CONDITIONS)
    assert result["ZA"]["spread"].shape == (6,)
    fig = figure(result)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    with pytest.raises(ValueError, match="condition"):
        run_condition("nope", 0, updates=1)


@pytest.mark.training
def test_fig2_qg_bounds_cut_the_zero_action_spread_but_zero_actions_raise_it():
    torch.set_num_threads(1)
    r = measure(seeds=(0, 1), updates=2000, n_states=100)
    chain, za, qg = r["chain"], r["ZA"], r["ZA+QG"]
    # QG against ZA alone: less spread at both ends of the chain, fewer predictions outside
    assert qg["spread_k_le_10"] < 0.5 * za["spread_k_le_10"], (qg, za)
    assert qg["spread_k_gt_50"] < 0.75 * za["spread_k_gt_50"], (qg, za)
    assert qg["frac_below_lower"] < za["frac_below_lower"] - 0.15, (qg, za)
    # ... but not all inside, and biased upwards
    assert qg["frac_below_lower"] > 0.05 and qg["bias_mean"] > 2.0, qg
    # the discrepancy with the paper: zero actions raise the spread
    assert za["spread_k_le_10"] > 2.0 * chain["spread_k_le_10"], (za, chain)
    assert za["spread_k_gt_50"] > 5.0 * chain["spread_k_gt_50"], (za, chain)
