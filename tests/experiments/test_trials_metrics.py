"""The metrics of experiments s000/s001 against brute-force definitions (fast, no simulation)."""

import math

import numpy as np
import pytest

from precise_insert.experiments.plots import moving_band
from precise_insert.experiments.trials import (
    episodes_until_reward_stable,
    episodes_until_stable,
    summarize_episodes,
)


def _stable_brute(success, window, rate):
    """Smallest k >= window with every trailing window ending at episode >= k at >= rate."""
    n = len(success)
    for k in range(window, n + 1):
        if all(np.mean(success[e - window:e]) >= rate for e in range(k, n + 1)):
            return k
    return None


@pytest.mark.parametrize("trial", range(200))
def test_episodes_until_stable_matches_brute_force(trial):
    rng = np.random.default_rng(trial)
    n = int(rng.integers(0, 40))
    p = rng.uniform(0.3, 1.0)
    success = [int(x) for x in rng.random(n) < p]
    window = int(rng.integers(1, 12))
    got = episodes_until_stable(success, window=window, rate=0.9)
    assert got == _stable_brute(success, window, 0.9), (success, window, got)


def test_episodes_until_stable_on_a_learned_run():
    success = [0] * 7 + [1] * 3 + [1] * 20  # from episode 8 on every episode succeeds
    # the first 10-window with >= 9 successes ends at episode 16 (episodes 7..16: one failure)
    assert episodes_until_stable(success, window=10, rate=0.9) == 16
    assert episodes_until_stable([1] * 9, window=10) is None, "fewer episodes than the window"
    assert episodes_until_stable([1] * 20 + [0, 0], window=10) is None, "ends below the rate"
    with pytest.raises(ValueError, match="window"):
        episodes_until_stable([1], window=0)


def _reward_stable_brute(returns, window, tol):
    """Smallest k >= window with every trailing window ending at episode >= k varying < tol."""
    n = len(returns)
    for k in range(window, n + 1):
        if all(max(returns[e - window:e]) - min(returns[e - window:e]) < tol
               for e in range(k, n + 1)):
            return k
    return None


@pytest.mark.parametrize("trial", range(200))
def test_episodes_until_reward_stable_matches_brute_force(trial):
    rng = np.random.default_rng(1000 + trial)
    n = int(rng.integers(0, 40))
    # returns that settle: noise shrinking over the episodes, some runs never settling
    scale = rng.uniform(0.5, 4.0) * np.exp(-np.arange(n) / rng.uniform(3, 30))
    returns = list(rng.normal(size=n) * scale + rng.uniform(-5, 5))
    window = int(rng.integers(1, 12))
    got = episodes_until_reward_stable(returns, window=window, tolerance=1.0)
    assert got == _reward_stable_brute(returns, window, 1.0), (returns, window, got)


def test_episodes_until_reward_stable_on_hand_made_returns():
    # a learning curve: -20, -15, -10, -5, then flat at 3 with +-0.4 wiggles from episode 5
    returns = [-20.0, -15.0, -10.0, -5.0] + [3.0, 3.4, 2.6, 3.0] * 4
    # the first 10-window without the -5 (range 0.8 < 1) is episodes 5..14: stable from 14
    assert episodes_until_reward_stable(returns, window=10) == 14
    assert episodes_until_reward_stable(returns, window=4) == 8
    # one late outlier (a failed insertion) makes the last window vary by >= 1: not stable
    assert episodes_until_reward_stable(returns + [1.0], window=10) is None
    # a variation of exactly 1 is not "less than 1"
    assert episodes_until_reward_stable([0.0, 1.0] * 10, window=10) is None
    assert episodes_until_reward_stable([0.0, 0.999] * 10, window=10) == 10
    assert episodes_until_reward_stable([1.0] * 9, window=10) is None, "fewer than W episodes"
    # success saturates where the reward does not: both criteria on one run
    success = [1] * 16
    assert episodes_until_stable(success, window=10) == 10
    with pytest.raises(ValueError, match="window"):
        episodes_until_reward_stable([1.0], window=0)
    with pytest.raises(ValueError, match="tolerance"):
        episodes_until_reward_stable([1.0], tolerance=0.0)
    with pytest.raises(ValueError, match="finite"):
        episodes_until_reward_stable([1.0, float("nan")], window=1)


def test_summarize_episodes_counts_only_inserted_steps():
    rows = [{"success": True, "steps": 10, "max_radial_force": 0.02},
            {"success": False, "steps": 50, "max_radial_force": float("nan")},
            {"success": True, "steps": 20, "max_radial_force": 0.04}]
    s = summarize_episodes(rows)
    assert s["success_rate"] == pytest.approx(2 / 3)
    assert s["steps_per_insertion"] == 15.0, "the failed episode's 50 steps must not count"
    assert s["mean_max_radial_force_N"] == pytest.approx(0.03), "NaN forces are skipped"
    assert s["max_radial_force_N"] == 0.04
    none = summarize_episodes([{"success": False, "steps": 3, "max_radial_force": math.nan}])
    assert none["steps_per_insertion"] is None and none["mean_max_radial_force_N"] is None
    with pytest.raises(ValueError, match="rows"):
        summarize_episodes([])


def test_moving_band_is_the_trailing_window_mean_and_percentiles():
    rng = np.random.default_rng(5)
    v = rng.normal(size=30)
    mean, low, high = moving_band(v, 10)
    for i in (0, 4, 9, 29):
        w = v[max(0, i - 9): i + 1]
        assert mean[i] == pytest.approx(w.mean())
        assert low[i] == pytest.approx(np.percentile(w, 5))
        assert high[i] == pytest.approx(np.percentile(w, 95))
    assert np.all(low <= mean + 1e-12) and np.all(mean <= high + 1e-12)
    with pytest.raises(ValueError, match="window"):
        moving_band(v, 0)
    with pytest.raises(ValueError, match="q"):
        moving_band(v, 3, q=1.5)


def test_finished_episodes_drops_the_row_of_the_episode_cut_off_by_the_budget(tmp_path):
    from precise_insert.experiments.plots import finished_episodes, progress_columns

    (tmp_path / "progress.csv").write_text(
        "steps,episodes,return,success\n4,1,3.5,1\n9,2,-1.0,1\n13,3,4.0,1\n15,3,2.0,0\n")
    rows = finished_episodes(tmp_path / "progress.csv")
    assert [r["steps"] for r in rows] == ["4", "9", "13"], rows
    cols = progress_columns(tmp_path / "progress.csv", ("return", "success"))
    np.testing.assert_array_equal(cols["return"], [3.5, -1.0, 4.0])


def test_trial_functions_name_the_bad_field(tmp_path):
    from precise_insert.experiments.trials import record_demos, train_residual

    common = dict(out_dir=tmp_path, seed=0, demos="", scenario="pin_header", overrides=[],
                  steps=1, max_steps=5, eval_episodes=1)
    with pytest.raises(ValueError, match="algorithm.*'sac'"):
        train_residual(algorithm="sac", base="gmr", **common)
    with pytest.raises(ValueError, match="base.*'blend'"):
        train_residual(algorithm="naf", base="blend", **common)
    with pytest.raises(ValueError, match="kind.*'mixed'"):
        record_demos(out_dir=tmp_path, seed=0, kind="mixed", scenario="micro_peg",
                     overrides=[], episodes=1, max_steps=5)


def test_correctness_rate_on_a_hand_made_sequence():
    from precise_insert.experiments.action_log import correctness_rate

    explored = [True, False, False, True, False, False]
    rewards = [5.0, 1.0, -2.0, 3.0, 0.0, 0.5]
    # greedy steps 2, 3, 5, 6 with rewards 1 (correct), -2, 0 (not > 0), 0.5 (correct);
    # exploratory steps 1 and 4 never count, whatever their reward
    want = [np.nan, 1 / 1, 1 / 2, 1 / 2, 1 / 3, 2 / 4]
    got = correctness_rate(explored, rewards)
    np.testing.assert_allclose(got, want, equal_nan=True,
                               err_msg="running rate over greedy actions only")
    assert np.isnan(correctness_rate([True], [1.0])[0]), "no greedy action yet: NaN"
    with pytest.raises(ValueError, match="same length"):
        correctness_rate([True, False], [1.0])


def _dqfd(epsilon):
    import torch

    from precise_insert.learning.dqfd import DQfD, DQfDConfig

    torch.manual_seed(0)
    return DQfD(3, 5, DQfDConfig(torso="mlp", mlp_hidden=(8,), epsilon_start=epsilon,
                                 epsilon_end=epsilon))


@pytest.mark.parametrize("epsilon", [0.0, 0.4, 1.0])
def test_action_recorder_flags_the_epsilon_draws_and_leaves_actions_unchanged(epsilon, tmp_path):
    import copy

    from precise_insert.experiments.action_log import ActionRecorder, read_action_log

    bare = _dqfd(epsilon)
    rec = ActionRecorder(copy.deepcopy(bare))
    obs = np.random.default_rng(1).normal(size=(60, 3)).astype(np.float32)
    rng_a, rng_b, rng_ref = (np.random.default_rng(7) for _ in range(3))
    want_flags = []
    for t, o in enumerate(obs):  # reference: DQfD's ε-greedy draws, replayed by hand
        u = rng_ref.random()
        want_flags.append(u < epsilon)
        if u < epsilon:
            rng_ref.integers(5)
        if t % 20 == 0:
            rec.start_episode()
        a = rec.act(o, explore=True, step=t, rng=rng_a)
        assert a == bare.act(o, explore=True, step=t, rng=rng_b), f"action changed at step {t}"
        rec.observe(a, float(t % 3) - 1.0, {})  # rewards -1, 0, 1, -1, ...
    assert rng_a.random() == rng_b.random(), "the recorder changed the random stream"
    assert [s[1] for s in rec.steps] == want_flags
    assert [s[0] for s in rec.steps] == [t // 20 for t in range(60)], "episode index"
    final = rec.write(tmp_path / "actions.csv")
    log = read_action_log(tmp_path / "actions.csv")
    greedy = ~np.array(want_flags)
    if greedy.any():
        correct = greedy & (np.arange(60) % 3 == 2)
        assert final == pytest.approx(correct.sum() / greedy.sum())
        assert log["correctness_rate"][-1] == pytest.approx(final)
    else:
        assert final is None and np.isnan(log["correctness_rate"]).all()
    np.testing.assert_array_equal(log["explored"], np.array(want_flags, float))
    # evaluation (explore=False) passes through without recording
    rec.act(obs[0], explore=False, step=0, rng=rng_a)
    assert len(rec.steps) == 60 and rec.name == "dqfd" and rec.config() == bare.config()


def test_action_recorder_counts_loop_random_steps_as_exploration_and_needs_epsilon():
    from precise_insert.experiments.action_log import ActionRecorder

    rec = ActionRecorder(_dqfd(0.0))
    rec.start_episode()
    rec.observe(np.int64(0), 2.0, {})  # no act(): a uniform random_steps action
    assert rec.steps == [(0, True, 2.0)]
    with pytest.raises(TypeError, match="epsilon"):
        ActionRecorder(object())


def test_curves_figure_takes_one_band_window_per_panel():
    from precise_insert.experiments.plots import curves_figure

    panels = [("x", "a", {"c": ([1, 2, 3], [1.0, 2.0, 3.0])}),
              ("x", "b", {"c": ([1, 2, 3], [0.5, np.nan, 0.25])})]
    fig = curves_figure(panels, title="t", band_window=[2, 0])
    banded, raw = fig.axes
    np.testing.assert_allclose(banded.lines[0].get_ydata(), [1.0, 1.5, 2.5],
                               err_msg="panel 1: trailing mean of 2")
    np.testing.assert_allclose(raw.lines[0].get_ydata(), [0.5, np.nan, 0.25],
                               err_msg="panel 2: raw values")
    with pytest.raises(ValueError, match="band_window"):
        curves_figure(panels, title="t", band_window=[2])


def test_action_recorder_forwards_the_reset_info_as_the_core_loop_calls_it():
    from precise_insert.experiments.action_log import ActionRecorder

    inner = _dqfd(0.0)
    seen = []
    inner.start_episode = seen.append  # the loop calls learner.start_episode(reset_info)
    rec = ActionRecorder(inner)
    rec.start_episode({"f_radial": 0.25})
    assert seen == [{"f_radial": 0.25}], f"reset info not forwarded to the learner: {seen}"
