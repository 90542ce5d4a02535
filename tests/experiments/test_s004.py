"""Seed 004 experiment: the test-time rule and the quick run's files."""

import json
import subprocess
import sys

import pytest

from precise_insert.experiments import s004


def test_test_time_counts_unsolved_and_early_failures_as_max():
    episodes = [{"steps": 40, "success": True}, {"steps": 3, "success": False},
                {"steps": 200, "success": False}]
    assert s004.test_time(episodes, 200) == pytest.approx((40 + 200 + 200) / 3)
    with pytest.raises(ValueError, match="episodes"):
        s004.test_time([], 200)


def test_grid_is_the_papers_eight_settings():
    assert len(set(s004.GRID)) == 8
    assert {lr for lr, _ in s004.GRID} == {1e-5, 1e-4, 1e-3, 1e-2}
    assert {it for _, it in s004.GRID} == {10, 50}


@pytest.mark.slow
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
        assert [p["steps"] for p in curve] == [50, 100], curve
        assert all(0 < p["test_time"] <= 50 for p in curve), curve
    methods = {r["method"] for r in report["rows"]}
    assert {"DDPG", "QG-DDPG", "Uniform random residual", "Fig. 2 chain, ZA+QG"} <= methods
    for fig in report["figures"]:
        assert open(fig, "rb").read(8) == b"\x89PNG\r\n\x1a\n", fig
