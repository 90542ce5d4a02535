"""``precise-insert experiment s000|s001 --quick`` end to end (training): outputs, well-formed.

Checks the files and keys, not the numbers (a quick run is far too short to learn).
"""

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from precise_insert.cli import main
from precise_insert.experiments.action_log import read_action_log
from precise_insert.learning.progress import COLUMNS, read_progress

pytestmark = pytest.mark.training

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run_quick(name, out, capsys):
    rc = main(["experiment", name, "--quick", "--out", str(out), "--json"])
    assert rc in (0, None), f"experiment {name} --quick exited {rc}"
    printed = json.loads(capsys.readouterr().out)
    base = {"experiment", "quick", "wall_time_s", "seeds", "rows", "figures"}
    extra = {"claims", "machine"}  # issue 29: both experiments carry them
    assert set(printed) == base | extra, sorted(printed)
    assert printed["experiment"] == name and printed["quick"] is True
    table = json.loads((out / "table.json").read_text())
    assert table["rows"] == printed["rows"], "table.json differs from the printed report"
    with open(out / "table.csv", newline="") as f:
        csv_rows = list(csv.DictReader(f))
    assert len(csv_rows) == len(printed["rows"]) > 0
    for row in printed["rows"]:
        assert set(row) == {"method", "task", "metric", "ours", "paper", "note"}, row
        for key in ("ours", "paper"):
            assert row[key] is None or isinstance(row[key], (int, float)), row
    assert printed["figures"], "no figures"
    for fig in printed["figures"]:
        with open(fig, "rb") as f:
            assert f.read(8) == PNG_MAGIC, f"{fig} is not a PNG"
    return printed


def _check_progress(folder):
    rows = read_progress(folder / "progress.csv")
    assert rows, f"{folder}/progress.csv has no episode rows"
    assert set(COLUMNS) <= set(rows[0]), f"{folder}/progress.csv lacks columns"
    assert (folder / "run.json").exists(), folder
    assert (folder / "result.json").exists(), folder


def test_s000_quick_writes_table_progress_and_figures(tmp_path, capsys):
    out = tmp_path / "s000"
    printed = _run_quick("s000", out, capsys)
    table = json.loads((out / "table.json").read_text())
    assert table["claims"] == printed["claims"] and len(printed["claims"]) == 3
    for claim in printed["claims"]:
        assert set(claim) == {"claim", "paper", "ours", "test", "p_value", "holds"}, claim
        assert claim["holds"] is False, claim  # 2 trials and 1 seed can never hold
    assert {"cpu", "nproc", "torch"} <= set(printed["machine"])
    for run in ("dqfd_pretrained", "dqfd_no_pretraining"):
        _check_progress(out / "runs" / run / "seed0")
        result = json.loads((out / "runs" / run / "seed0" / "result.json").read_text())
        assert {"eval_modulated", "eval_fixed_step", "episodes", "action_correctness_rate",
                "greedy_actions"} <= set(result), result
        log = read_action_log(out / "runs" / run / "seed0" / "actions.csv")
        assert log["step"].size == result["steps"], "one action-log row per training step"
        assert set(np.unique(log["explored"])) <= {0.0, 1.0}
        assert int((log["explored"] == 0).sum()) == result["greedy_actions"]
        rate = log["correctness_rate"]
        assert np.all(np.isnan(rate) | ((rate >= 0) & (rate <= 1))), rate
    assert (out / "runs" / "classic" / "seed0" / "eval_classic_base.json").exists()
    metrics = {(r["method"], r["metric"]) for r in printed["rows"]}
    for method in ("DQfD, K = e^r", "DQfD, fixed step (no K)", "classic force-guided [17]"):
        assert (method, "steps per insertion") in metrics, method
    for method in ("DQfD pretrained", "DQfD no pretraining"):
        assert (method, "action correctness rate (final)") in metrics, method
    papers = {r["method"]: r["paper"] for r in printed["rows"]
              if r["metric"] == "steps per insertion"}
    assert papers["DQfD, K = e^r"] == 28 and papers["classic force-guided [17]"] == 54


def test_s001_quick_writes_table_progress_and_figures(tmp_path, capsys):
    out = tmp_path / "s001"
    printed = _run_quick("s001", out, capsys)
    for kind in ("naf_gmr", "ddpg_gmr", "naf_no_initial"):
        folder = out / "runs" / "pin_header" / kind / "seed0"
        _check_progress(folder)
        result = json.loads((folder / "result.json").read_text())
        assert {"eval", "episodes_until_stable", "episodes_until_reward_stable", "returns",
                "episodes"} <= set(result), result
        assert len(result["returns"]) == result["episodes"], result
        spec = json.loads((folder / "run.json").read_text())
        assert spec["algorithm"] in ("naf", "ddpg") and not spec["seed_env"], spec
        assert spec["demos"] == "" or Path(spec["demos"]).is_absolute(), spec
        if kind == "ddpg_gmr":  # seed 001's DDPG states its own settings over DDPG's
            assert spec["learner"]["hidden"] == [256, 256] and spec["learner"]["tau"] == 0.005
    gmr = json.loads((out / "runs" / "pin_header" / "gmr_alone" / "seed0" /
                      "result.json").read_text())
    assert {"success_rate", "steps_per_insertion", "gmm_components"} <= set(gmr), gmr
    labels = {r["method"] for r in printed["rows"]}
    assert {"GMR initial policy alone", "NAF residual on GMR", "DDPG residual on GMR",
            "NAF without initial policy (ANAF)"} <= labels
    stable = {r["metric"]: r for r in printed["rows"] if r["method"] == "NAF residual on GMR"
              and r["metric"].startswith("episodes until stable")}
    reward_row = next(r for m, r in stable.items() if "reward criterion" in m)
    success_row = next(r for m, r in stable.items() if "success criterion" in m)
    assert reward_row["paper"] == 160 and success_row["paper"] is None, stable


def test_evaluate_command_reproduces_a_residual_trials_own_evaluation(tmp_path, capsys):
    """A tiny s001 residual run: `precise-insert evaluate DIR` reads its run folder (the one
    format) and, on the same evaluation seeds, reproduces the trial's final evaluation."""
    from precise_insert.experiments import s001
    from precise_insert.experiments.trials import record_demos, train_residual

    demos = record_demos(out_dir=tmp_path, seed=100, kind="continuous",
                         scenario="pin_header", overrides=s001.FAST_PIN, episodes=2,
                         max_steps=50)
    run_dir = tmp_path / "naf"
    run_dir.mkdir()
    result = train_residual(out_dir=run_dir, seed=0, algorithm="naf", base="gmr",
                            demos=demos["path"], scenario="pin_header",
                            overrides=s001.FAST_PIN, steps=8, max_steps=50, eval_episodes=1,
                            loop={"learning_starts": 4, "batch_size": 4})
    assert (run_dir / "run.json").exists() and (run_dir / "final").is_dir()
    assert not (run_dir / "trial.json").exists(), "one run-folder format"
    rc = main(["evaluate", str(run_dir), "--episodes", "1", "--json"])
    assert rc in (0, None), f"evaluate exited {rc}"
    printed = json.loads(capsys.readouterr().out)
    own = json.loads((run_dir / "eval_final.json").read_text())["episodes"][0]
    got = printed["episodes"][0]
    assert (got["seed"], got["steps"], got["success"]) == (own["seed"], own["steps"],
                                                          own["success"]), (got, own)
    assert printed["success_rate"] == result["eval"]["success_rate"]
    assert printed["algorithm"] == "naf" and printed["scenario"] == "pin_header"
