"""Experiment tables: the success-rate interval against its closed form, end-reason counts.

The s002 rows and claims are tested in ``test_s002_claims.py``.
"""

import math

import pytest

from precise_insert.experiments.report import end_reason_counts, success_interval


def _wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return 100 * (centre - half), 100 * (centre + half)


@pytest.mark.parametrize("k, n", [(0, 20), (4, 20), (7, 100), (94, 100), (100, 100), (1, 1)])
def test_success_interval_is_the_wilson_score_interval(k, n):
    low, high = success_interval(k, n)
    want = _wilson(k, n)
    assert low == pytest.approx(want[0], abs=1e-9) and high == pytest.approx(want[1], abs=1e-9), (
        f"{k}/{n}: got {low:.4f}–{high:.4f} %, Wilson closed form {want[0]:.4f}–{want[1]:.4f} %")
    assert 0.0 <= low <= 100 * k / n <= high <= 100.0


def test_success_interval_of_seven_in_a_hundred():
    low, high = success_interval(7, 100)
    assert (round(low, 2), round(high, 2)) == (3.43, 13.75), (low, high)


@pytest.mark.parametrize("args, kwargs, error, field", [
    ((3, 0), {}, ValueError, "trials"), ((-1, 5), {}, ValueError, "successes"),
    ((6, 5), {}, ValueError, "successes"), ((1.5, 5), {}, TypeError, "successes"),
    ((1, True), {}, TypeError, "trials"), ((1, 5), {"confidence": 1.0}, ValueError, "confidence"),
])
def test_success_interval_names_the_bad_field(args, kwargs, error, field):
    with pytest.raises(error, match=field):
        success_interval(*args, **kwargs)


def test_end_reason_counts_tallies_every_episode_by_reason():
    episodes = [{"end_reason": r} for r in ("time_limit", "inserted", "time_limit", "force_limit")]
    assert end_reason_counts(episodes) == {"force_limit": 1, "inserted": 1, "time_limit": 2}
    assert list(end_reason_counts(episodes)) == ["force_limit", "inserted", "time_limit"]
    assert end_reason_counts([]) == {}


def test_table_json_names_its_figures_relative_to_its_folder(tmp_path):
    import json

    from precise_insert.experiments.report import ExperimentReport, write_report

    (tmp_path / "runs").mkdir()
    inside, outside = tmp_path / "runs" / "fig.png", "/elsewhere/fig9.png"
    report = ExperimentReport("s000", False, [0], figures=[str(inside), outside])
    write_report(report, tmp_path)
    stored = json.loads((tmp_path / "table.json").read_text())["figures"]
    assert stored == ["runs/fig.png", outside], stored
    assert report.to_json()["figures"][0] == str(inside), "the printed report keeps full paths"
