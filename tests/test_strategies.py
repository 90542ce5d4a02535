"""Built-in strategies: descent profile, stage and arm insertions."""

import numpy as np
import pytest

from precise_insert.scenarios import apply_overrides, make_scenario, preset_names
from precise_insert.strategies import (
    StageStrategyGains,
    _descent_profile,
    run_insertion,
)

ZERO_ERROR = ["pose_error.position_xy=0", "pose_error.tilt=0", "pose_error.yaw=0"]


def test_descent_profile_respects_speeds_and_ends_at_target():
    t, z, v = _descent_profile(5e-3, -12e-3, 0.01, 0.004, 1e-3, 0.2)
    assert z[0] == 5e-3 and z[-1] == -12e-3
    assert np.all(np.diff(z) <= 0), "the target must only move down"
    assert np.max(-v) <= 0.01 + 1e-12
    accel = np.abs(np.diff(v[:-1])) / np.diff(t[:-1])  # the last sample is the stop
    assert np.max(accel) <= 0.01 / 0.2 + 1e-9, "speed changes faster than the ramp allows"
    near_face = np.abs(z[:-1]) < 1e-3
    assert np.max(-v[:-1][near_face]) <= 0.004 + 1e-12, "first contact must be slow"
    np.testing.assert_allclose(np.diff(z)[:-1], v[1:-1] * np.diff(t)[:-1], atol=1e-12)


def test_stage_gains_validation_names_field():
    with pytest.raises(ValueError, match="strategy.push_force"):
        StageStrategyGains(push_force=-1.0).validate()


def test_arm_strategy_inserts_frame_object_at_zero_error():
    scenario = apply_overrides(make_scenario("frame_insert"), ZERO_ERROR)
    run = run_insertion(scenario)
    assert run.inserted, f"frame_insert at zero pose error did not insert: {run.summary()}"
    lateral = np.max(np.linalg.norm(run.X_HE[:, :2, 3], axis=1))
    assert lateral < scenario.hole.clearance, f"the object left the frame's gap: {lateral} m"


def test_run_is_deterministic():
    scenario = make_scenario("round_peg_20um", seed=2)
    a = run_insertion(scenario, duration=0.5)
    b = run_insertion(scenario, duration=0.5)
    assert np.max(np.linalg.norm(a.F_E_W[:, 3:], axis=1)) > 0.1, "no contact: nothing compared"
    assert len(a.t) > 100, f"only {len(a.t)} samples logged in 0.3 s"
    assert np.max(np.linalg.norm(a.F_E_W[:, 3:], axis=1)) > 0.1, "no contact: nothing was compared"
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.X_HE, b.X_HE, err_msg="same seed, different trajectory")
    np.testing.assert_array_equal(a.F_E_W, b.F_E_W, err_msg="same seed, different forces")
    fields = ("inserted", "depth_m", "max_contact_force_N", "sim_time_s", "termination")
    assert [getattr(a, f) for f in fields] == [getattr(b, f) for f in fields]
    c = run_insertion(scenario, seed=3, duration=0.05)
    assert not np.array_equal(c.X_HE[0], a.X_HE[0]), "seed 3 started where seed 2 did"


@pytest.mark.slow
@pytest.mark.parametrize("name", preset_names())
def test_every_preset_inserts_at_zero_pose_error(name):
    scenario = apply_overrides(make_scenario(name), ZERO_ERROR)
    run = run_insertion(scenario)
    assert run.inserted, f"{name}: not inserted at zero pose error: {run.summary()}"


@pytest.mark.slow
def test_header_pitch_errors_insert_inside_the_clearance_and_jam_beyond_it():
    # pin_header: 10 µm radial clearance, rigid pins, holes on the nominal pitch.
    # Alternating ±6 µm errors leave every pin inside its bore at zero pose
    # error (no contact); ±15 µm cannot all fit at once: the header jams.
    inside = apply_overrides(make_scenario("pin_header"),
                             [*ZERO_ERROR, "peg.pin_offsets=[6e-6,-6e-6,6e-6,-6e-6]"])
    run = run_insertion(inside)
    assert run.inserted and run.max_contact_force_N < 1e-3, (
        f"±6 µm pitch errors inside the 10 µm clearance should insert untouched: {run.summary()}")
    beyond = apply_overrides(make_scenario("pin_header"),
                             [*ZERO_ERROR, "peg.pin_offsets=[15e-6,-15e-6,15e-6,-15e-6]"])
    run = run_insertion(beyond)
    assert not run.inserted and run.max_contact_force_N > 0.3, (
        f"±15 µm pitch errors exceed the clearance and should jam: {run.summary()}")
