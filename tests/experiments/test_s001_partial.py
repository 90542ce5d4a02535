"""s001's partial report: on the committed run of record it is that run's table; cut, it counts."""

import json
import shutil
from pathlib import Path

import pytest

from precise_insert.experiments import s001

RECORD = Path(__file__).parents[2] / "docs/experiments/s001_preset_depth"


@pytest.fixture
def record(tmp_path):
    shutil.copytree(RECORD, tmp_path / "s001", ignore=shutil.ignore_patterns("*.png"))
    return tmp_path / "s001"


def test_partial_report_of_the_finished_run_of_record_is_its_table(record):
    table = json.loads((RECORD / "table.json").read_text())
    report = s001.partial_report(record, paper_scale=False).to_json()
    assert report["progress"] == {"trials_finished": 26, "trials": 26}, report["progress"]
    assert report["rows"] == table["rows"], "rows differ from the run of record's table"
    assert report["claims"] == table["claims"], "claims differ from the run of record's table"
    assert report["figures"], "every header method has its seed-0 log: Fig. 9 is drawn"


def test_a_cut_sweep_tabulates_the_seeds_it_has(record):
    naf = record / "runs" / "pin_header" / "naf_gmr"
    kept = [json.loads((naf / f"seed{s}" / "result.json").read_text())["episodes"]
            for s in (0, 1, 2)]
    for s in (3, 4):
        (naf / f"seed{s}" / "result.json").unlink()
    report = s001.partial_report(record, paper_scale=False).to_json()
    assert report["progress"] == {"trials_finished": 24, "trials": 26}, report["progress"]
    row = next(r for r in report["rows"] if r["task"] == "pin_header"
               and r["metric"] == "training episodes" and r["method"] == s001.METHODS["naf_gmr"][0])
    assert row["ours"] == pytest.approx(sum(kept) / 3), (row, kept)
    assert "3 seeds" in next(r["note"] for r in report["rows"] if r["method"] == row["method"]
                             and r["metric"] == "steps per insertion")
