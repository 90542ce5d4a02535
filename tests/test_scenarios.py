"""Scenario presets, validation, YAML round trip and --set overrides."""

import math

import numpy as np
import pytest

from precise_insert.scenarios import (
    Scenario,
    apply_overrides,
    load_scenario,
    make_scenario,
    preset_names,
    sample_initial_pose_error,
    save_scenario,
    scenario_from_yaml,
    scenario_to_yaml,
)

REQUIRED_PRESETS = {"micro_peg", "pin_header", "frame_insert", "peg_skill", "shaft_bearing"}


def test_required_presets_exist_and_validate():
    assert REQUIRED_PRESETS <= set(preset_names())
    for name in preset_names():
        scenario = make_scenario(name)
        assert scenario.name == name
        assert scenario.steps_per_control >= 1


def test_seed_task_numbers():
    pins = make_scenario("pin_header")
    assert pins.peg.num_pins == 4
    assert math.isclose(2 * pins.peg.radius, 0.88e-3)
    assert math.isclose(2 * (pins.peg.radius + pins.hole.clearance), 0.90e-3)
    skill = make_scenario("peg_skill")
    assert math.isclose(2 * skill.peg.radius, 39e-3)
    assert math.isclose(2 * (skill.peg.radius + skill.hole.clearance), 40e-3)
    frame = make_scenario("frame_insert")
    assert math.isclose(2 * frame.hole.clearance, 3e-3), "seed 002: 3 mm tolerance in total"
    assert make_scenario("triode").peg.num_pins == 3


@pytest.mark.parametrize("name", sorted(REQUIRED_PRESETS))
def test_yaml_round_trip(name, tmp_path):
    scenario = make_scenario(name, seed=11)
    assert scenario_from_yaml(scenario_to_yaml(scenario)) == scenario
    path = tmp_path / "s.yaml"
    save_scenario(scenario, path)
    assert load_scenario(path) == scenario


def test_yaml_unknown_key_fails_naming_it():
    with pytest.raises(ValueError, match="bogus"):
        scenario_from_yaml("hole: {bogus: 1.0}\n")


def test_yaml_partial_file_reads_over_preset():
    base = make_scenario("pin_header")
    loaded = scenario_from_yaml("hole: {clearance: 2.0e-5}\n", defaults=base)
    assert loaded.hole.clearance == 2e-5 and loaded.peg.num_pins == 4
    assert base.hole.clearance == 10e-6, "defaults must not be mutated"


def test_missing_file_names_it(tmp_path):
    with pytest.raises(ValueError, match="nothere.yaml"):
        load_scenario(tmp_path / "nothere.yaml")


@pytest.mark.parametrize(
    ("assignment", "field"),
    [
        ("peg.radius=-1e-3", "peg.radius"),
        ("hole.clearance=0", "hole.clearance"),
        ("hole.clearance=-1e-6", "hole.clearance"),
        ("peg.pitch=0.5e-3", "peg.pitch"),
        ("time_step=3e-4", "time_step"),
        ("contact.mu_dynamic=0.9", "contact.mu_dynamic"),
        ("contact.approximation=tamsi", "contact.approximation"),
        ("robot.kind=tank", "robot.kind"),
        ("pose_error.distribution=cauchy", "pose_error.distribution"),
        ("hole.depth=nan", "hole.depth"),
        # Absurdly large geometry (unit slips) is rejected too.
        ("hole.depth=1e9", "hole.depth"),
        ("hole.outer_half_width=50", "hole.outer_half_width"),
        ("hole.clearance=1e-2", "hole.clearance"),
        ("hole.chamfer=1e-3", "hole.chamfer"),
        ("peg.radius=3", "peg.radius"),
        ("peg.length=20", "peg.length"),
        ("peg.mass=1e4", "peg.mass"),
    ],
)
def test_impossible_values_are_rejected_naming_the_field(assignment, field):
    base = make_scenario("pin_header")
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        apply_overrides(base, [assignment])


def test_interference_only_when_asked():
    base = make_scenario("shaft_bearing")
    with pytest.raises(ValueError, match="interference"):
        apply_overrides(base, ["hole.clearance=-5e-6"])
    fit = apply_overrides(base, ["hole.interference=true", "hole.clearance=-5e-6"])
    assert fit.hole.clearance == -5e-6


def test_overrides_type_checked_and_not_mutating():
    base = make_scenario("micro_peg")
    with pytest.raises(ValueError, match="unknown scenario key"):
        apply_overrides(base, ["peg.colour=red"])
    with pytest.raises(ValueError, match="integer"):
        apply_overrides(base, ["seed=1.5"])
    new = apply_overrides(base, ["robot.hole_position=[0.1, 0.2, 0.3]", "seed=4"])
    assert new.robot.hole_position == [0.1, 0.2, 0.3] and new.seed == 4
    assert base.seed == 0 and base.robot.hole_position == [0.0, 0.0, 0.0]


def test_pose_error_sampling_is_seeded_and_bounded():
    config = make_scenario("micro_peg").pose_error
    a = sample_initial_pose_error(config, np.random.default_rng(5))
    b = sample_initial_pose_error(config, np.random.default_rng(5))
    c = sample_initial_pose_error(config, np.random.default_rng(6))
    assert a == b and a != c
    draws = [sample_initial_pose_error(config, np.random.default_rng(s)) for s in range(200)]
    xy = np.array([d.p_xy for d in draws])
    assert np.all(np.abs(xy) <= config.position_xy), "uniform draws exceed their half width"
    assert np.max(np.abs(xy)) > 0.8 * config.position_xy, "draws do not cover the range"
    with pytest.raises(TypeError, match="Generator"):
        sample_initial_pose_error(config, 3)


def test_ring8_draws_exactly_the_eight_inclinations_evenly():
    # seed 004 §V: eight initial poses with different inclinations; ring8 = a tilt of exactly
    # `tilt` about the horizontal axis at azimuth k·45°, k uniform over 0…7
    config = apply_overrides(make_scenario("shaft_bearing"), ["pose_error.distribution=ring8",
                                                              "pose_error.tilt=0.03"]).pose_error
    draws = [sample_initial_pose_error(config, np.random.default_rng(s)) for s in range(800)]
    tilt = np.array([d.tilt_xy for d in draws])
    np.testing.assert_allclose(np.hypot(tilt[:, 0], tilt[:, 1]), 0.03, rtol=1e-12,
                               err_msg="every ring8 draw tilts by exactly pose_error.tilt")
    k = np.round(np.arctan2(tilt[:, 1], tilt[:, 0]) / (np.pi / 4)).astype(int) % 8
    np.testing.assert_allclose(np.arctan2(tilt[:, 1], tilt[:, 0]),
                               np.angle(np.exp(1j * k * np.pi / 4)), atol=1e-12,
                               err_msg="azimuths must be multiples of 45°")
    counts = np.bincount(k, minlength=8)
    assert counts.min() >= 70 and counts.max() <= 130, f"k not uniform over 0..7: {counts}"
    p = np.array([d.p_xy for d in draws])
    assert np.abs(p).max() <= config.position_xy and np.abs(p).max() > 0.9 * config.position_xy


def test_default_scenario_is_valid():
    scenario = Scenario()
    assert scenario.validate() is scenario, "validate() must return the scenario itself"


def test_top_face_rings_override_and_type():
    base = make_scenario("peg_skill")
    assert base.hole.top_face_rings is False, "rings must stay opt-in (trajectories differ)"
    ringed = apply_overrides(base, ["hole.top_face_rings=true"])
    assert ringed.hole.top_face_rings is True and base.hole.top_face_rings is False
    base.hole.top_face_rings = 1
    with pytest.raises(TypeError, match=r"hole\.top_face_rings.*1"):
        base.validate()


def test_train_tier_applies_the_presets_cheaper_settings_where_it_stands():
    from precise_insert.scenarios import TRAIN_TIERS

    faithful = make_scenario("micro_peg")
    train = apply_overrides(faithful, ["fidelity=train"])
    assert (faithful.fidelity, train.fidelity) == ("faithful", "train")
    assert (train.time_step, train.contact.model) == (2e-3, "convex")
    assert train.contact.peg_hydroelastic_modulus == 5e10
    assert train.peg == faithful.peg and train.hole == faithful.hole, "same parts"
    # later assignments win over the tier's, earlier ones are overwritten by it
    later = apply_overrides(faithful, ["fidelity=train", "time_step=1e-3"])
    earlier = apply_overrides(faithful, ["time_step=1e-3", "fidelity=train"])
    assert (later.time_step, earlier.time_step) == (1e-3, 2e-3)
    assert apply_overrides(train, ["fidelity=train"]) == train, "applying it twice changes nothing"
    assert set(TRAIN_TIERS) <= set(preset_names())
    header = apply_overrides(make_scenario("pin_header"), ["fidelity=train"])
    assert (header.contact.peg_resolution_hint, header.hole.num_sides) == (2e-4, 24)
    assert header.contact.peg_hydroelastic_modulus == 2e9, "the pins' modulus keeps the force"
    shaft = apply_overrides(make_scenario("shaft_bearing"), ["fidelity=train"])
    assert (shaft.time_step, shaft.control_period, shaft.hole.num_sides) == (4e-3, 4e-3, 32)
    assert shaft.contact.peg_resolution_hint == 1.2e-3


def test_train_tier_refusals_name_the_preset_and_value():
    with pytest.raises(ValueError, match="preset 'frame_insert' has no train tier"):
        apply_overrides(make_scenario("frame_insert"), ["fidelity=train"])
    with pytest.raises(ValueError, match="fidelity must be one of .*got 'fast'"):
        apply_overrides(make_scenario("micro_peg"), ["fidelity=fast"])
    train = apply_overrides(make_scenario("micro_peg"), ["fidelity=train"])
    with pytest.raises(ValueError, match="cannot undo a train tier"):
        apply_overrides(train, ["fidelity=faithful"])
