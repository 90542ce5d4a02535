"""s000's partial report: on the committed run of record it is that run's table; cut, it counts."""

import json
import shutil
from pathlib import Path

import pytest

from precise_insert.experiments import s000

RECORD = Path(__file__).parents[2] / "docs/experiments/s000"


@pytest.fixture
def record(tmp_path):
    shutil.copytree(RECORD, tmp_path / "s000",
                    ignore=shutil.ignore_patterns("*.png", "superseded_*"))
    return tmp_path / "s000"


def test_partial_report_of_the_finished_run_of_record_is_its_table(record):
    table = json.loads((RECORD / "table.json").read_text())
    report = s000.partial_report(record, paper_scale=False).to_json()
    assert report["progress"] == {"trials_finished": 9, "trials": 9}, report["progress"]
    assert report["rows"] == table["rows"], "rows differ from the run of record's table"
    assert report["claims"] == table["claims"], "claims differ from the run of record's table"
    assert len(report["figures"]) == 2, report["figures"]


def test_a_cut_sweep_tabulates_what_finished_and_claims_over_complete_seeds(record):
    classic = record / "runs" / "classic"
    kept = [json.loads((classic / f"seed{s}" / "result.json").read_text())["base"]
            ["steps_per_insertion"] for s in (0, 1)]
    (classic / "seed2" / "result.json").unlink()
    report = s000.partial_report(record, paper_scale=False).to_json()
    assert report["progress"] == {"trials_finished": 8, "trials": 9}, report["progress"]
    row = next(r for r in report["rows"] if r["method"] == "classic force-guided [17]"
               and r["metric"] == "steps per insertion" and r["task"] == s000.TASK)
    assert row["ours"] == pytest.approx(sum(kept) / 2), (row, kept)
    full = s000.claims(record, [0, 1], s000.BUDGET[False])
    assert report["claims"] == full, "claims must come from seeds 0 and 1, the complete ones"


def test_no_complete_seed_gives_rows_but_no_claims(record):
    for kind in ("classic", "dqfd_no_pretraining"):
        for s in (0, 1, 2):
            (record / "runs" / kind / f"seed{s}" / "result.json").unlink()
    report = s000.partial_report(record, paper_scale=False).to_json()
    assert report["progress"]["trials_finished"] == 3
    assert report["claims"] == [] and report["figures"] == []
    assert {r["method"] for r in report["rows"]} >= {"DQfD, K = e^r", "DQfD pretrained"}
    assert not any(r["method"].startswith("classic") for r in report["rows"]), report["rows"]
