"""Observers against the station's true contact wrench on the arm (slow: ~60 s, 3 seeds).

The rig runs at the preset's own plant step and control period (shaft_bearing:
2 ms since issue 14), the observers at the plant step.
"""

import numpy as np
import pytest

from precise_insert.estimation.validation import (
    FORCE_STEP,
    PHASES,
    run_validation,
    score,
    speed_at_contacts,
    whole_run_rms,
)
from precise_insert.estimation.validation_rig import SLOW_SPEED
from precise_insert.scenarios import make_scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def run():
    log = run_validation(make_scenario("shaft_bearing"))
    return log, {(r["scenario"], r["observer"]): r for r in score(log)}


def test_the_rig_runs_at_the_presets_step(run):
    log, _ = run
    preset = make_scenario("shaft_bearing")
    step = float(np.median(np.diff(log.t)))
    assert step == pytest.approx(preset.control_period), (
        f"the rig logged every {step} s, the preset's control period is {preset.control_period} s"
    )


def test_every_touch_down_is_gentle(run):
    log, _ = run
    contacts = speed_at_contacts(log.t, log.truth, log.V_WE)
    assert len(contacts) >= 2, f"expected the press and the insertion contacts, got {contacts}"
    # The press onto the top face and the first chamfer contact of the insertion
    # are approaches along the face normal; later onsets inside the bore are
    # wall contacts re-made while sliding along the axis.
    press = contacts[0]
    chamfer = next(c for c in contacts if c[0] > PHASES["insertion"][0])
    for t, speed, _ in (press, chamfer):
        assert speed <= 1.5 * SLOW_SPEED, f"E hit the part at {speed} m/s at t = {t} s"
    for t, _, peak in contacts:
        assert peak < 40.0, f"contact onset at t = {t} s peaked at {peak} N"


def test_constant_contact_bias_and_rise_time(run):
    _, rows = run
    for observer in ("ekf", "momentum"):
        row = rows[("constant_contact", observer)]
        assert row["peak_force_N"] > 0.9 * abs(FORCE_STEP), f"contact not established: {row}"
        assert row["bias_N"] <= 0.02 * abs(FORCE_STEP), f"{observer} bias {row['bias_N']} N"
        assert row["rise_time_s"] is not None and row["rise_time_s"] <= 10e-3, (
            f"{observer} lags the force step by {row['rise_time_s']} s"
        )


def _assert_issue_4_criterion(rows, seed):
    row = rows[("insertion", "ekf")]
    limit = 0.05 * row["peak_force_N"]
    assert row["rms_error_N"] <= limit, (
        f"seed {seed}: insertion RMS {row['rms_error_N']} N > 5 % of peak ({limit} N)"
    )
    lag_ekf = rows[("constant_contact", "ekf")]["rise_time_s"]
    lag_mom = rows[("constant_contact", "momentum")]["rise_time_s"]
    assert lag_ekf is not None and lag_ekf <= 10e-3, f"seed {seed}: EKF lag {lag_ekf} s"
    assert lag_mom is not None and lag_ekf <= lag_mom + 1e-9, (
        f"seed {seed}: EKF lag {lag_ekf} s > momentum lag {lag_mom} s"
    )
    bias = rows[("constant_contact", "ekf")]["bias_N"]
    assert bias <= 0.02 * abs(FORCE_STEP), f"seed {seed}: constant-contact bias {bias} N"


def test_insertion_rms_within_five_percent_of_peak(run):
    _, rows = run
    _assert_issue_4_criterion(rows, 0)


@pytest.mark.parametrize("seed", [1, 2])
def test_insertion_criterion_holds_on_other_seeds(seed):
    # With the joint positions measured (20-bit encoders) the EKF meets the
    # 5 % criterion at a 6 ms lag on seeds 0-4 (BENCHMARKS.md, Estimation);
    # seeds 1 and 2 were the ones the velocity-only EKF missed (1.5 %, 2.5 %).
    log = run_validation(make_scenario("shaft_bearing", seed=seed))
    _assert_issue_4_criterion({(r["scenario"], r["observer"]): r for r in score(log)}, seed)


def test_identified_friction_removes_the_free_motion_bias(run):
    log, rows = run
    fit = log.friction["identified"]
    np.testing.assert_allclose(fit["coulomb_N_m"], 0.1, rtol=0.05, err_msg="f_c misidentified")
    for observer in ("ekf", "momentum"):
        bias = rows[("free_motion", observer)]["bias_N"]
        # without the friction model both observers were 0.66 N off in free motion
        assert bias < 0.1, f"{observer} free-motion bias {bias} N with identified friction"


def test_ekf_beats_momentum_on_the_whole_run_at_no_more_lag(run):
    log, rows = run
    rms = whole_run_rms(log, exclude_impacts=False)
    ratio = rms["ekf"] / rms["momentum"]
    # Issue 4's criterion: the EKF beats the momentum observer over the whole run.
    assert ratio < 1.0, f"EKF/momentum RMS ratio over the whole run {ratio} ≥ 1"
    for phase in ("free_motion", "constant_contact", "sliding", "insertion"):
        # Per phase without the 20 ms after one-sample impulses (> 20 N): the
        # sliding phase's touch-downs put 30-40 N into one sample, which no
        # causal observer reproduces and which decide its raw RMS either way.
        ekf = rows[(phase, "ekf")]["rms_error_excluding_impacts_N"]
        mom = rows[(phase, "momentum")]["rms_error_excluding_impacts_N"]
        assert ekf < mom, f"{phase}: EKF RMS {ekf} N ≥ momentum {mom} N (impacts excluded)"
    lag_ekf = rows[("constant_contact", "ekf")]["rise_time_s"]
    lag_mom = rows[("constant_contact", "momentum")]["rise_time_s"]
    assert lag_ekf <= lag_mom + 1e-9, f"EKF lag {lag_ekf} s vs momentum {lag_mom} s"
    assert np.all(np.isfinite(log.ekf)) and np.all(np.isfinite(log.momentum))
