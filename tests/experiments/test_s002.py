"""Seed 002 experiment: the blind-controller estimate against brute force, the quick run's files."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from precise_insert.experiments import s002


@pytest.mark.parametrize("r, k, z_margin", [(3.5e-3, 2, 5e-3), (8e-3, 1, math.inf),
                                             (12.5e-3, 2, 20e-3)])
def test_blind_success_matches_monte_carlo(r, k, z_margin):
    rng = np.random.default_rng(7)
    e = s002.SIGMA * rng.standard_normal((400_000, 3))
    hit = np.all(np.abs(e[:, :k]) < r, axis=1) & (e[:, 2] < z_margin)
    p = s002.blind_success_probability(r, s002.SIGMA, k, z_margin)
    se = math.sqrt(p * (1 - p) / len(e))
    assert abs(hit.mean() - p) < 4 * se + 1e-4, f"analytic {p:.4f} vs Monte-Carlo {hit.mean():.4f}"


def test_blind_success_paper_capture_widths():
    # The brief's reading of the paper's 40 %: r ≈ 8 mm for one axis, ≈ 13.5 mm for two.
    p = s002.blind_success_probability
    assert p(8.0e-3, 0.015, 1, math.inf) == pytest.approx(0.41, abs=0.01)
    assert p(13.5e-3, 0.015, 2, math.inf) == pytest.approx(0.40, abs=0.01)


_BAD = [(dict(r=0.0), "r"), (dict(sigma=float("nan")), "sigma"), (dict(k=-1), "k"),
        (dict(z_margin=float("nan")), "z_margin")]


@pytest.mark.parametrize("kwargs, field", _BAD)
def test_blind_success_rejects_bad_input(kwargs, field):
    args = dict(r=1e-3, sigma=0.015, k=2, z_margin=1e-3) | kwargs
    with pytest.raises(ValueError, match=field):
        s002.blind_success_probability(**args)


def test_capture_geometry_of_preset_and_paper_task():
    base = s002.capture_geometry([])
    assert base["r"] == pytest.approx(1.5e-3 + 1e-3 + 1e-3), base  # clearance + two chamfers
    assert base["z_margin"] == pytest.approx(5e-3), base  # depth 15 mm − success at 10 mm
    task = s002.capture_geometry(s002.PAPER_TASK)
    assert task["r"] == pytest.approx(1.5e-3 + 10e-3 + 3e-3), task  # the funnel
    assert task["z_margin"] == pytest.approx(30e-3), task  # 45 mm deep, success at 15 mm
    p = s002.blind_success_probability(task["r"], s002.SIGMA, task["k"], task["z_margin"])
    assert 0.3 <= p <= 0.5, p  # the blind estimate sits at the paper's 40 % anchor


@pytest.mark.training
def test_quick_experiment_writes_tables_logs_and_figures(tmp_path):
    out = tmp_path / "s002"
    res = subprocess.run([sys.executable, "-m", "precise_insert.cli", "experiment", "s002",
                          "--quick", "--out", str(out), "--json"],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    report = json.loads(res.stdout)
    assert set(report) == {"experiment", "quick", "wall_time_s", "seeds", "rows", "figures",
                           "claims", "machine", "progress"}
    assert report["progress"]["trials_finished"] == report["progress"]["trials"], report
    assert report["progress"]["eval_seeds_disjoint_from_training"] is True
    assert report["machine"]["trial_torch_threads"] and report["machine"]["torch"]
    for claim in report["claims"]:
        assert set(claim) == {"claim", "paper", "ours", "test", "p_value", "holds"}, claim
    assert report["experiment"] == "s002" and report["quick"] is True
    assert (out / "table.csv").read_text().startswith("method,task,metric,ours,paper,note")
    assert json.loads((out / "table.json").read_text())["rows"] == report["rows"]
    for key in s002._QUICK["methods"]:
        run_dir = out / "runs" / key / "seed0"
        assert (run_dir / "progress.csv").stat().st_size > 0, key
        evals = json.loads((run_dir / "eval_episodes.json").read_text())
        assert len(evals) == s002._QUICK["eval_episodes"], (key, evals)
        ends = json.loads((run_dir / "result.json").read_text())["end_reasons"]
        assert sum(ends.values()) == len(evals), (key, ends)
    for row in report["rows"]:
        assert {"method", "task", "metric", "ours", "paper"} <= set(row), row
        assert row["ours"] is None or 0.0 <= row["ours"] <= 100.0, row
    robust = [r for r in report["rows"] if r["method"].endswith("no retraining")]
    assert len(robust) == len(s002.ROBUSTNESS), robust  # foam, hanging: the best seed, no training
    for row in robust:
        assert row["ours"] is not None and "best seed 0's weights" in row["note"], row
    for kind in s002.ROBUSTNESS:
        evals = json.loads((out / "runs" / f"robust_{kind}" / "seed0" /
                            "eval_episodes.json").read_text())
        assert len(evals) == s002._QUICK["eval_episodes"], (kind, evals)
    episodes = json.loads((out / "runs" / "ic" / "seed0" / "episodes.json").read_text())
    assert len(episodes) == s002._QUICK["ic_episodes"] and len(episodes[0]["error"]) == 3
    for fig in report["figures"]:
        assert open(fig, "rb").read(8) == b"\x89PNG\r\n\x1a\n", fig


def test_paper_scale_is_the_papers_budget_and_refused_where_not_built(tmp_path):
    assert (s002._PAPER["seeds"], s002._PAPER["eval_episodes"], s002._PAPER["steps"]) == (
        5, 100, 3000), "seed 002 Table 1: 5 seeds, 100 insertions after 3000 steps"
    import importlib

    from precise_insert.experiments import EXPERIMENTS

    built = {n: getattr(importlib.import_module(m), "PAPER_SCALE", False)
             for n, m in sorted(EXPERIMENTS.items())}
    cases = [(["s002", "--paper-scale", "--quick"], "exclude each other")]
    unbuilt = [n for n, b in built.items() if not b]
    if unbuilt:
        cases.append(([unbuilt[0], "--paper-scale"], f"not built for {unbuilt[0]} (built for: "
                      + ", ".join(n for n, b in built.items() if b) + ")"))
    for args, needle in cases:
        res = subprocess.run([sys.executable, "-m", "precise_insert.cli", "experiment", *args,
                              "--out", str(tmp_path / "x")], capture_output=True, text=True,
                             timeout=120)
        assert res.returncode != 0 and needle in res.stderr, (args, res.stderr)
        assert "Traceback" not in res.stderr, res.stderr
    with pytest.raises(ValueError, match="exclude each other"):
        s002.run(quick=True, seeds=1, out_dir=tmp_path, backend="local", ray_address=None,
                 paper_scale=True)


def test_sweep_runs_the_no_rl_rows_first_then_the_learners_seed_by_seed():
    names = [t.name for t in s002.sweep_trials(s002._PAPER, 5, loop={})]
    assert names[:3] == ["ic/seed0", "ic_decay/seed0", "ic_preset/seed0"], names[:3]
    learners = names[3:]
    n_methods = len(s002._PAPER["methods"])
    assert len(learners) == 5 * n_methods, learners
    for s in range(5):  # a cut sweep leaves every method with the same finished seeds
        block = learners[s * n_methods:(s + 1) * n_methods]
        assert block == [f"{key}/seed{s}" for key in s002._PAPER["methods"]], block
