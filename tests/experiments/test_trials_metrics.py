"""The metrics of experiments s000/s001 against brute-force definitions (fast, no simulation)."""

import math

import numpy as np
import pytest

from precise_insert.experiments.plots import moving_band
from precise_insert.experiments.trials import episodes_until_stable, summarize_episodes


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
