"""Seed 004 experiment: the test-time rule and the quick run's files."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from precise_insert.experiments import s004


def test_test_time_counts_unsolved_and_early_failures_as_max():
    episodes = [{"steps": 40, "success": True}, {"steps": 3, "success": False},
                {"steps": 200, "success": False}]
    assert s004.test_time(episodes, 200) == pytest.approx((40 + 200 + 200) / 3)
    with pytest.raises(ValueError, match="episodes"):
        s004.test_time([], 200)


def test_test_time_sem_is_the_standard_error_of_that_mean():
    episodes = [{"steps": 40, "success": True}, {"steps": 3, "success": False}]
    # times 40 and 200: std (ddof 1) 113.137, s.e.m. 80
    assert s004.test_time_sem(episodes, 200) == pytest.approx(80.0)
    assert s004.test_time_sem(episodes[:1], 200) == 0.0, "one episode has no spread"


def test_train_times_score_finished_episodes_like_tests(tmp_path):
    csv = tmp_path / "progress.csv"
    csv.write_text("steps,episodes,success,episode_length\n"
                   "37,1,1,37\n237,2,0,200\n240,3,0,3\n300,3,0,60\n")
    # inserted in 37; time limit; force limit after 3 steps (unsolved = 200); the
    # budget cut the last episode (same episode count): left out
    assert s004.train_times(csv, 200) == [37.0, 200.0, 200.0]


def test_full_budget_and_paper_scale():
    full, paper = s004._FULL, s004._PAPER
    assert full["eval_every"] == full["steps"], "full: one test at the end (the tests dominate)"
    assert full["random_episodes"] >= full["test_episodes"], "the bar covers the tests' seeds"
    assert (paper["seeds"], paper["test_episodes"], paper["random_episodes"]) == (3, 8, 8), (
        "seed 004 § V: 3 seeds, 8 test episodes")
    assert paper["steps"] == 40 * paper["max_steps"], "40 training episodes of <= 200 steps"
    assert s004.PAPER_SCALE
    with pytest.raises(ValueError, match="exclude each other"):
        s004.run(quick=True, seeds=1, out_dir=Path("unused"), backend="local",
                 ray_address=None, paper_scale=True)


def test_grid_is_the_papers_eight_settings():
    assert len(set(s004.GRID)) == 8
    assert {lr for lr, _ in s004.GRID} == {1e-5, 1e-4, 1e-3, 1e-2}
    assert {it for _, it in s004.GRID} == {10, 50}


def test_beating_random_means_beating_every_baseline():
    # seed 004 Fig. 4: "entries beating all random baselines"; the best baseline decides
    assert s004.beats_every_baseline(31.0, [32.0, 80.0, 200.0])
    assert not s004.beats_every_baseline(40.0, [32.0, 80.0, 200.0]), "slower than uniform"
    assert not s004.beats_every_baseline(32.0, [32.0]), "a tie does not beat"
    with pytest.raises(ValueError, match="baseline_times"):
        s004.beats_every_baseline(1.0, [])


def test_best_setting_is_the_lowest_mean_test_time_over_seeds():
    cfg = {"grid": [(1e-3, 10), (1e-2, 50), (1e-4, 10)]}
    times = {(1e-3, 10): [30, 50], (1e-2, 50): [35, 36], (1e-4, 10): [10, 200]}
    results = {f"ddpg/lr{lr:.0e}_it{it}/seed{k}": {"test_time": t}
               for (lr, it), ts in times.items() for k, t in enumerate(ts)}
    assert s004.best_setting(results, cfg, "ddpg", 2) == (1e-2, 50), "means 40, 35.5, 105"
    assert s004.best_setting(results, cfg, "ddpg", 1) == (1e-4, 10), "seed 0 only"


def test_random_baselines_cover_the_papers_three_kinds():
    for spec in (s004.RANDOM_FULL, s004.RANDOM_QUICK):
        assert {p.kind for p in spec} == {"uniform", "normal", "ou"}
        assert all(p.limit == 3.0 for p in spec), "seed 004: residual torques in [-3, 3] N·m"
        assert len({p.name for p in spec}) == len(spec)


@pytest.mark.training
def test_quick_experiment_writes_tables_logs_and_figures(tmp_path):
    out = tmp_path / "s004"
    res = subprocess.run([sys.executable, "-m", "precise_insert.cli", "experiment", "s004",
                          "--quick", "--out", str(out), "--json"],
                         capture_output=True, text=True, timeout=1500)
    assert res.returncode == 0, res.stderr[-2000:]
    report = json.loads(res.stdout)
    assert set(report) == {"experiment", "quick", "wall_time_s", "seeds", "rows", "figures"}
    assert json.loads((out / "table.json").read_text())["rows"] == report["rows"]
    assert (out / "table.csv").read_text().startswith("method,task,metric,ours,paper,note")
    for algo in s004.ALGOS:
        run = out / "runs" / algo / "lr1e-03_it10" / "seed0"
        assert (run / "progress.csv").stat().st_size > 0, run
        curve = json.loads((run / "test_curve.json").read_text())
        assert [p["steps"] for p in curve] == [20, 40], curve
        assert all(0 < p["test_time"] <= 20 for p in curve), curve
        result = json.loads((run / "result.json").read_text())
        assert result["train_times"] and all(0 < t <= 20 for t in result["train_times"]), result
        for variant in ("pose", "memory300"):
            folder = out / "runs" / algo / f"{variant}_lr1e-03_it10" / "seed0"
            assert (folder / "result.json").exists(), folder
        spec = json.loads((out / "runs" / algo / "pose_lr1e-03_it10" / "seed0" /
                           "run.json").read_text())
        assert spec["reward"] == "pose", spec
        assert spec["learner"].get("dense") is (True if algo == "qg-ddpg" else None), spec
    for p in s004.RANDOM_QUICK:
        episodes = json.loads((out / "runs" / "random" / p.name / "seed0" /
                               "episodes.json").read_text())
        assert len(episodes) == 1 and 1 <= episodes[0]["steps"] <= 20, episodes
    rows = {(r["method"], r["metric"]): r for r in report["rows"]}
    for p in s004.RANDOM_QUICK:
        assert (p.label, "mean test time, steps") in rows, p.label
    assert rows[("Random residual, uniform ±3 N·m", "mean test time, steps")]["paper"] == 32
    for label in ("DDPG", "QG-DDPG"):
        wins = rows[(label, "settings beating every random baseline (of 1)")]["ours"]
        assert wins in (0.0, 1.0)
        assert (f"{label}, dense pose reward", "mean test time, steps") in rows
        assert (f"{label}, 300-transition memory, sparse reward",
                "mean test time, steps") in rows
    assert ("Fig. 2 chain, ZA+QG", "Q spread, states k > 50") in rows
    for fig in report["figures"]:
        assert open(fig, "rb").read(8) == b"\x89PNG\r\n\x1a\n", fig


def test_first_sweep_starts_with_the_bar_and_pairs_the_algorithms_per_setting():
    names = [t.name for t in s004.first_sweep(s004._FULL, 1)]
    n_random = len(s004.RANDOM_FULL)
    assert all(n.startswith("random/") for n in names[:n_random]), names[:n_random]
    assert names[n_random] == "fig2/seed0", names[n_random]
    grid = names[n_random + 1:]
    assert len(grid) == 2 * len(s004.GRID), grid
    for k, (lr, it) in enumerate(s004.GRID):  # a cut sweep leaves DDPG and QG-DDPG rows in pairs
        assert grid[2 * k: 2 * k + 2] == [f"{s004._name(a, lr, it)}/seed0" for a in s004.ALGOS]


def test_fig5_draws_training_and_tests_and_merges_a_tied_grid():
    cfg = {"grid": [(1e-3, 10), (1e-2, 50)], "max_steps": 200}
    curve = [{"steps": 200, "episodes": 3, "test_time": 0.0, "test_time_sem": 5.0}]
    results = {"random/uniform/seed0": {"test_time": 51.0}}
    for algo in s004.ALGOS:
        for (lr, it), t in zip(cfg["grid"], (120.0, 200.0), strict=True):
            results[f"{s004._name(algo, lr, it)}/seed0"] = {
                "test_time": t, "train_times": [200.0, 80.0, 40.0],
                "curve": [dict(curve[0], test_time=t)]}
    labels = [t.get_text() for t in s004._fig5(results, cfg, 1).axes[0].get_legend().get_texts()]
    assert "DDPG best (1e-03, 10): training" in labels, labels
    assert "QG-DDPG worst: test" in labels, labels
    for r in results.values():  # every setting the same: one curve per algorithm
        r["test_time"] = 200.0
    labels = [t.get_text() for t in s004._fig5(results, cfg, 1).axes[0].get_legend().get_texts()]
    assert [t for t in labels if t.endswith("training")] == [
        f"{a} every setting tied, first (1e-03, 10): training" for a in ("DDPG", "QG-DDPG")], labels
