"""s000's ε schedule and its computed claims (fast: no simulation)."""

import json

import numpy as np
import pytest

from precise_insert.experiments import s000
from precise_insert.experiments.s000_claims import (
    episodes_of,
    pretraining_claim,
    steps_claim,
    steps_for_test,
    steps_until_score_positive,
)
from precise_insert.learning.dqfd import DQfD, DQfDConfig


@pytest.mark.parametrize("quick", [True, False, "paper"])
def test_s000_epsilon_reaches_its_final_value_by_the_runs_last_step(quick):
    b = s000.BUDGET[quick]
    trials = s000._trials([0], b, "demos.npz")
    dqfd = [t for t in trials if t.fn.endswith("train_dqfd")]
    assert len(dqfd) == 2
    for t in dqfd:
        cfg = DQfDConfig(torso="mlp", mlp_hidden=(8,), **t.params["learner"])
        eps = DQfD(7, 5, cfg).epsilon
        assert eps(0) == pytest.approx(1.0)
        assert eps(t.params["steps"] - 1) == pytest.approx(0.1)  # seed 000: 1.0 -> 0.1
    if quick is not True:  # the full run's ε is at 0.1 for its last fifth (Fig. 6 readable)
        assert eps(int(0.8 * b["steps"])) == pytest.approx(0.1)
        assert eps(int(0.5 * b["steps"])) > 0.3


def _eps(steps, success=None):
    success = success or [True] * len(steps)
    return [{"steps": s, "success": ok} for s, ok in zip(steps, success, strict=True)]


def test_steps_for_test_ranks_failures_behind_every_insertion():
    x = steps_for_test(_eps([5, 40, 7], [True, False, True]), max_steps=40)
    assert x.tolist() == [5.0, 41.0, 7.0]


def test_steps_claim_holds_only_with_p_below_005_and_30_trials_each():
    rng = np.random.default_rng(0)
    fast, slow = _eps(rng.integers(8, 11, 30).tolist()), _eps(rng.integers(13, 16, 30).tolist())
    row = steps_claim("A < B", "28 vs 54", fast, slow, name_a="A", name_b="B", max_steps=40)
    assert set(row) == {"claim", "paper", "ours", "test", "p_value", "holds"}
    assert row["p_value"] < 1e-6 and row["holds"] is True
    assert "30/30 inserted" in row["ours"] and "fewer by" in row["ours"]
    reverse = steps_claim("B < A", "", slow, fast, name_a="B", name_b="A", max_steps=40)
    assert reverse["p_value"] > 0.99 and reverse["holds"] is False
    assert "not fewer by" in reverse["ours"]
    few = steps_claim("A < B", "", fast[:10], slow[:10], name_a="A", name_b="B", max_steps=40)
    assert few["p_value"] < 0.05 and few["holds"] is False  # fewer than 30 trials
    # a method that fails every trial cannot win on steps
    failed = _eps([1] * 30, [False] * 30)
    assert steps_claim("F < B", "", failed, slow, name_a="F", name_b="B",
                       max_steps=40)["holds"] is False


def test_steps_until_score_positive_is_the_step_after_the_last_nonpositive_mean():
    steps = np.array([10, 20, 30, 40, 50])
    assert steps_until_score_positive(steps, np.array([1, 1, 1, 1, 1.0]), window=2) == 10
    assert steps_until_score_positive(steps, np.array([-3, -1, 2, 2, 2.0]), window=2) == 30
    assert steps_until_score_positive(steps, np.array([1, 1, 1, 1, -5.0]), window=2) is None
    assert steps_until_score_positive(np.array([]), np.array([])) is None
    with pytest.raises(ValueError, match="equal-length"):
        steps_until_score_positive(steps, np.ones(3))


def test_pretraining_claim_needs_every_one_of_three_seeds():
    row = pretraining_claim([100, 200, None], [300, 400, None], budget=500)
    assert row["holds"] is False  # the third seed ties (never positive in either)
    row = pretraining_claim([100, 200, 300], [300, None, 400], budget=500)
    assert row["holds"] is True and row["p_value"] == pytest.approx(0.125)
    assert pretraining_claim([1, 2], [3, 4], budget=500)["holds"] is False  # two seeds


def test_episodes_of_reads_eval_files_in_order(tmp_path):
    for i in range(2):
        (tmp_path / f"e{i}.json").write_text(json.dumps(
            {"summary": {}, "episodes": [{"steps": i, "success": True}]}))
    assert [e["steps"] for e in episodes_of([tmp_path / "e0.json", tmp_path / "e1.json"])] \
        == [0, 1]


def test_s000_paper_scale_runs_the_faithful_depth_with_the_papers_budget():
    b = s000.BUDGET["paper"]
    trials = s000._trials([0, 1, 2], b, "demos.npz")
    assert all(t.params["overrides"] == ["insertion_depth=3e-3", *s000.STAGE] for t in trials)
    assert all(t.params["train_overrides"] == ["fidelity=train"] for t in trials
               if t.name.startswith("dqfd")), "DQfD trains on the train tier"
    assert all("train_overrides" not in t.params for t in trials
               if t.name.startswith("classic")), "the classic strategy runs faithfully"
    dq = [t.params for t in trials if t.name.startswith("dqfd_pretrained")]
    assert len(dq) == 3 and dq[0]["pretrain_updates"] == 8000 and dq[0]["e_threshold"] == 20
    assert 3 * b["eval_episodes"] >= s000.PAPER_TRIALS
    with pytest.raises(ValueError, match="exclude"):
        s000.run(quick=True, paper_scale=True, seeds=None, out_dir="x", backend="local",
                 ray_address=None)


@pytest.mark.slow
def test_train_dqfd_trains_on_the_train_tier_and_evaluates_faithfully(tmp_path):
    from precise_insert.experiments import trials
    from precise_insert.learning.runs import read_spec

    result = trials.train_dqfd(out_dir=tmp_path, seed=0, demos="", overrides=list(s000.FAST),
                               steps=2, pretrain_updates=0, max_steps=2, eval_episodes=1,
                               train_overrides=["fidelity=train"], e_threshold=0)
    spec = read_spec(tmp_path)
    assert spec.overrides == [*s000.FAST, "fidelity=train"], spec.overrides
    assert result["steps"] == 2 and "eval_fixed_step" in result
    assert "eval_modulated_train_tier" in result, "the transfer row: the policy on its tier"
