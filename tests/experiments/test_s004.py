"""Seed 004 experiment: the test-time rule and the quick run's files."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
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


def test_budgets_follow_seed_004_section_v():
    paper, full = s004._PAPER, s004._FULL
    assert (paper["seeds"], paper["train_episodes"], paper["train_max_steps"]) == (3, 40, 1000), (
        "seed 004 §V: 3 seeds, 40 training episodes stopped at the goal or after 1000 steps")
    assert (paper["test_episodes"], paper["test_max_steps"]) == (8, 200), "8 tests of <= 200 steps"
    assert full["seeds"] == 1 and full["test_episodes"] == 8
    assert s004.GRID_REWARD == "pose", "the paper's grid runs the dense reward"
    assert s004.VARIANTS == {"sparse": ("sparse", None), "memory300": ("pose", 300)}
    assert s004.PAPER_SCALE
    with pytest.raises(ValueError, match="exclude each other"):
        s004.run(quick=True, seeds=1, out_dir=Path("unused"), backend="local",
                 ray_address=None, paper_scale=True)


def test_task_overrides_give_eight_inclinations_and_a_lubricated_fit():
    from precise_insert.scenarios import apply_overrides, make_scenario

    scenario = apply_overrides(make_scenario("shaft_bearing"), s004.TASK_OVERRIDES)
    assert scenario.pose_error.distribution == "ring8"
    assert scenario.pose_error.tilt == pytest.approx(np.radians(2.0))
    assert scenario.contact.mu_static == scenario.contact.mu_dynamic == 0.2
    assert make_scenario("shaft_bearing").contact.mu_static == 0.4, "the preset is unchanged"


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
def test_quick_experiment_writes_tables_logs_claims_and_figures(tmp_path):
    out = tmp_path / "s004"
    res = subprocess.run([sys.executable, "-m", "precise_insert.cli", "experiment", "s004",
                          "--quick", "--out", str(out), "--json"],
                         capture_output=True, text=True, timeout=1500)
    assert res.returncode == 0, res.stderr[-2000:]
    report = json.loads(res.stdout)
    assert {"claims", "machine", "progress"} <= set(report)
    assert report["progress"]["trials_finished"] == report["progress"]["trials"] == 11
    assert json.loads((out / "table.json").read_text())["rows"] == report["rows"]
    for algo in s004.ALGOS:
        run = out / "runs" / algo / "lr1e-03_it10" / "seed0"
        result = json.loads((run / "result.json").read_text())
        assert result["train_episodes"] == 2 and len(result["mean_q"]) == 2, result
        assert all(np.isfinite(result["mean_q"])), result["mean_q"]
        assert len(result["test_times"]) == 1 and 0 < result["test_times"][0] <= 20, result
        spec = json.loads((run / "run.json").read_text())
        assert spec["reward"] == "pose" and spec["overrides"] == s004.TASK_OVERRIDES, spec
        sparse = json.loads((out / "runs" / algo / "sparse_lr1e-03_it10" / "seed0" /
                             "run.json").read_text())
        assert sparse["reward"] == "", sparse
        memory = json.loads((out / "runs" / algo / "memory300_lr1e-03_it10" / "seed0" /
                             "run.json").read_text())
        assert memory["buffer_size"] == 300, memory
    rows = {(r["method"], r["metric"]) for r in report["rows"]}
    assert (s004.PRIOR_LABEL, "mean test time, steps") in rows
    for p in s004.RANDOM_QUICK:
        assert (p.label, "mean test time, steps") in rows, p.label
    assert len(report["claims"]) == 5
    for c in report["claims"]:
        assert set(c) == {"claim", "paper", "ours", "test", "p_value", "holds"}, c
        assert isinstance(c["holds"], bool), c
    for fig in report["figures"]:
        assert open(fig, "rb").read(8) == b"\x89PNG\r\n\x1a\n", fig


def test_first_sweep_runs_the_bars_first_then_whole_seeds_of_paired_settings():
    names = [t.name for t in s004.first_sweep(s004._PAPER, 2)]
    bars = s004.bar_names(s004._PAPER)
    assert bars[0] == s004.PRIOR and len(bars) == 1 + len(s004.RANDOM_FULL)
    head = [f"random/{b}/seed{s}" for s in range(2) for b in bars]
    assert names[:len(head)] == head, names[:len(head)]
    assert names[len(head)] == "fig2/seed0"
    grid = names[len(head) + 1:]
    assert len(grid) == 2 * 2 * len(s004.GRID)
    for k, (lr, it) in enumerate(s004.GRID):  # seed 0 first, DDPG and QG-DDPG side by side
        assert grid[2 * k: 2 * k + 2] == [f"{s004._name(a, lr, it)}/seed0" for a in s004.ALGOS]
    assert all(n.endswith("seed1") for n in grid[2 * len(s004.GRID):])


def test_variant_sweep_runs_each_variant_at_each_algorithms_best_setting():
    best = {"ddpg": (1e-3, 10), "qg-ddpg": (1e-2, 50)}
    trials = s004.variant_sweep(s004._PAPER, 3, best)
    names = {t.name for t in trials}
    assert len(trials) == 3 * 2 * 2
    assert "qg-ddpg/memory300_lr1e-02_it50/seed2" in names
    assert "ddpg/sparse_lr1e-03_it10/seed0" in names
    memory = next(t for t in trials if t.name == "ddpg/memory300_lr1e-03_it10/seed0")
    assert memory.params["buffer_size"] == 300 and memory.params["reward"] == "pose"


def test_a_trial_trained_on_the_train_tier_is_tested_on_the_faithful_task_and_on_the_tier(
        tmp_path, monkeypatch):
    seen = []
    real = s004._test_env

    def recording(spec, test_max_steps):
        seen.append(list(spec.overrides))
        return real(spec, test_max_steps)

    monkeypatch.setattr(s004, "_test_env", recording)
    r = s004.learner_trial(out_dir=tmp_path, seed=0, algorithm="qg-ddpg", critic_lr=1e-3,
                           gradient_steps=1, train_episodes=1, train_max_steps=4,
                           test_max_steps=3, test_episodes=1, buffer_size=100, reward="pose",
                           loop=dict(learning_starts=2, batch_size=2), checkpoint_every=4,
                           train_overrides=["fidelity=train"])
    trained_on = json.loads((tmp_path / "run.json").read_text())["overrides"]
    assert trained_on == [*s004.TASK_OVERRIDES, "fidelity=train"], trained_on
    assert seen == [list(s004.TASK_OVERRIDES), trained_on], "faithful test first, then the tier"
    assert (tmp_path / "test_episodes_train_tier.json").exists()
    tier = r["train_tier_test"]
    assert tier["overrides"] == ["fidelity=train"] and sum(tier["end_reasons"].values()) == 1
    assert r["test_time"] <= 3 and tier["test_time"] <= 3


def test_paper_and_default_learners_train_on_the_tier_and_the_bars_run_faithfully():
    for cfg in (s004._PAPER, s004._FULL):
        trials = s004.first_sweep(cfg, 1) + s004.variant_sweep(
            cfg, 1, {"ddpg": (1e-3, 10), "qg-ddpg": (1e-3, 10)})
        learners = [t for t in trials if t.fn.endswith("learner_trial")]
        assert learners and all(t.params["train_overrides"] == ["fidelity=train"]
                                for t in learners)
        assert all("train_overrides" not in t.params for t in trials if t not in learners)
    quick = [t for t in s004.first_sweep(s004._QUICK, 1) if t.fn.endswith("learner_trial")]
    assert quick and all(t.params["train_overrides"] is None for t in quick)


def _cli(*argv, timeout=300):
    return subprocess.run([sys.executable, "-m", "precise_insert.cli", *argv],
                          capture_output=True, text=True, timeout=timeout)


def test_report_only_tabulates_the_finished_trials_and_runs_nothing(tmp_path):
    """The prior's three committed paper-scale trials: the report's row is their mean test time."""
    committed = Path(__file__).parents[2] / "docs/experiments/s004_paper_6a1ae73/runs/random/prior"
    prior = tmp_path / "runs" / "random" / "prior"
    times, runs = [], 0
    for seed in (0, 1, 2):
        src = committed / f"seed{seed}"
        (prior / f"seed{seed}").mkdir(parents=True)
        for name in ("result.json", "test_episodes.json"):
            if (src / name).exists():
                (prior / f"seed{seed}" / name).write_bytes((src / name).read_bytes())
        times.append(json.loads((src / "result.json").read_text())["test_time"])
        runs += 1
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    res = _cli("experiment", "s004", "--paper-scale", "--out", str(tmp_path), "--report-only",
               "--json")
    assert res.returncode == 0, res.stderr[-2000:]
    report = json.loads(res.stdout)
    assert report["progress"]["trials_finished"] == runs, report["progress"]
    row = next(r for r in report["rows"] if r["method"].startswith("Prior alone"))
    assert row["ours"] == pytest.approx(np.mean(times)), (row, times)
    after = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    added = {str(p) for p in set(after) - set(before)}
    assert {"table.csv", "table.json"} <= added and not any(a.startswith("runs") for a in added), (
        f"--report-only must only write the table, wrote {sorted(added)}")


@pytest.mark.parametrize("argv, message", [
    (["s000", "--report-only"], "holds no runs/ folder"),
    (["s004", "--report-only", "--ray", "local"], "--ray does not apply"),
])
def test_report_only_refuses_what_it_cannot_tabulate(tmp_path, argv, message):
    if "--ray" in argv:
        (tmp_path / "none" / "runs").mkdir(parents=True)
    res = _cli("experiment", *argv, "--out", str(tmp_path / "none"))
    assert res.returncode != 0 and message in res.stderr, res.stderr
    assert "Traceback" not in res.stderr, res.stderr
    assert "--ray" in argv or not (tmp_path / "none").exists(), "a refused run made its folder"
