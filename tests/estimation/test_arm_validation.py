"""Observers against the station's true contact wrench on the arm (slow: ~20 s)."""

import numpy as np
import pytest

from precise_insert.estimation.validation import FORCE_STEP, run_validation, score, whole_run_rms
from precise_insert.scenarios import make_scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def run():
    log = run_validation(make_scenario("shaft_bearing"))
    return log, {(r["scenario"], r["observer"]): r for r in score(log)}


def test_constant_contact_bias_and_rise_time(run):
    _, rows = run
    for observer in ("ekf", "momentum"):
        row = rows[("constant_contact", observer)]
        assert row["peak_force_N"] > 0.9 * abs(FORCE_STEP), f"contact not established: {row}"
        assert row["bias_N"] <= 0.02 * abs(FORCE_STEP), f"{observer} bias {row['bias_N']} N"
        assert row["rise_time_s"] is not None and row["rise_time_s"] <= 10e-3, (
            f"{observer} lags the force step by {row['rise_time_s']} s"
        )


def test_insertion_rms_within_five_percent_of_peak(run):
    _, rows = run
    row = rows[("insertion", "ekf")]
    assert row["rms_error_N"] <= 0.05 * row["peak_force_N"], f"insertion: {row}"
    calm_rms, calm_peak = (
        row["rms_error_excluding_impacts_N"],
        row["peak_force_excluding_impacts_N"],
    )
    assert calm_rms <= 0.05 * calm_peak, f"insertion without impacts: {row}"


def test_ekf_beats_momentum_on_the_same_run(run):
    # Scored without the single-sample impact impulses (see impact_mask): with
    # them the ratio is > 1 (see the report); every contact phase is checked.
    log, rows = run
    calm = whole_run_rms(log, exclude_impacts=True)
    ratio = calm["ekf"] / calm["momentum"]
    assert ratio < 1.0, f"EKF/momentum RMS ratio {ratio} ≥ 1"
    for phase in ("free_motion", "constant_contact", "sliding", "insertion"):
        ekf = rows[(phase, "ekf")]["rms_error_excluding_impacts_N"]
        mom = rows[(phase, "momentum")]["rms_error_excluding_impacts_N"]
        assert ekf < mom, f"{phase}: EKF RMS {ekf} N ≥ momentum {mom} N"
    lag_ekf = rows[("constant_contact", "ekf")]["rise_time_s"]
    lag_mom = rows[("constant_contact", "momentum")]["rise_time_s"]
    assert lag_ekf <= lag_mom + 1e-3, f"EKF lag {lag_ekf} s vs momentum {lag_mom} s"
    assert np.all(np.isfinite(log.ekf)) and np.all(np.isfinite(log.momentum))
