"""Friction identification from the observers' own free-motion measurements."""

import numpy as np
import pytest

from precise_insert.configs.estimation import ObserverConfig
from precise_insert.estimation.friction_calibration import run_friction_calibration
from precise_insert.estimation.friction_id import friction_torque
from precise_insert.estimation.observers import MomentumObserver
from precise_insert.estimation.plant_effects import Disturbances, JointFriction
from precise_insert.scenarios import make_scenario

from .plants import add_plant


@pytest.fixture(scope="module")
def calibration():
    true = Disturbances(viscous=0.08, coulomb=0.15, stribeck_velocity=0.02)
    fit, info = run_friction_calibration(make_scenario("shaft_bearing"), seed=3, disturbances=true)
    return true, fit, info


def test_calibration_recovers_the_plants_friction(calibration):
    true, fit, info = calibration
    assert info["max_contact_force_N"] == 0.0, f"calibration touched the part: {info}"
    np.testing.assert_allclose(
        fit.coulomb, true.coulomb, rtol=0.05, err_msg="Coulomb friction f_c misidentified"
    )
    np.testing.assert_allclose(
        fit.viscous, true.viscous, atol=0.03, err_msg="viscous friction b misidentified"
    )
    ratio = fit.stribeck_velocity / true.stribeck_velocity
    assert 0.75 <= ratio <= 1.35, f"v_s {fit.stribeck_velocity} vs true {true.stribeck_velocity}"


def test_identification_uses_the_measurements_not_a_default(calibration):
    """A plant without friction must identify ≈ zero friction."""
    none = Disturbances(viscous=0.0, coulomb=0.0)
    fit, _ = run_friction_calibration(make_scenario("shaft_bearing"), seed=3, disturbances=none)
    assert np.all(fit.coulomb < 0.01), f"frictionless plant gave f_c {fit.coulomb}"
    assert np.all(fit.viscous < 0.03), f"frictionless plant gave b {fit.viscous}"


def test_friction_torque_matches_the_plant_effect():
    v = np.array([-0.5, -0.004, 0.0, 0.01, 0.3])
    b, fc = np.full(5, 0.05), np.full(5, 0.1)
    plant_effect = JointFriction(num_positions=5, viscous=b, coulomb=fc, stribeck_velocity=0.01)
    expected = -(0.05 * v + 0.1 * np.tanh(v / 0.01))
    np.testing.assert_allclose(friction_torque(v, b, fc, 0.01), expected, rtol=0, atol=1e-15)
    np.testing.assert_allclose(plant_effect.torque(v), expected, rtol=0, atol=1e-15)


def test_observer_subtracts_its_friction_model():
    """Slider sliding at constant speed: the model's friction is not reported as τ_ext."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant, instance, frame = add_plant(builder, "slider")
    config = ObserverConfig(friction_viscous=[0.5], friction_coulomb=[2.0])
    with_model = MomentumObserver(plant=plant, frame_E=frame, config=config)
    without = MomentumObserver(plant=plant, frame_E=frame)
    results = []
    for obs in (with_model, without):
        ctx = obs.CreateDefaultContext()
        v = 0.1  # m/s, constant: ṗ = 0, so the unexplained input is −(τ + β + τ_f)
        obs.GetInputPort("robot_state_measured").FixValue(ctx, [0.0, v])
        tau = 9.81 * 2.0 + 0.5 * v + 2.0 * np.tanh(v / 0.01)  # holds gravity and friction
        obs.GetInputPort("joint_torque_measured").FixValue(ctx, [tau])
        Simulator(obs, ctx).AdvanceTo(0.4)
        results.append(obs.GetOutputPort("tau_ext_estimated").Eval(ctx)[0])
    friction = 0.5 * 0.1 + 2.0 * np.tanh(10.0)
    assert abs(results[0]) < 1e-6, f"with the friction model τ_ext = {results[0]} N, expected 0"
    assert abs(results[1] + friction) < 1e-3, f"without it τ_ext = {results[1]} N, not −{friction}"


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"friction_viscous": [0.1], "friction_coulomb": []}, "same length"),
        ({"friction_viscous": [-0.1], "friction_coulomb": [0.1]}, "friction_viscous[0]"),
        ({"friction_viscous": [0.1], "friction_coulomb": [float("nan")]}, "friction_coulomb[0]"),
        ({"friction_stribeck_velocity": 0.0}, "friction_stribeck_velocity"),
    ],
)
def test_bad_friction_config_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field.replace("[", r"\[").replace("]", r"\]")):
        ObserverConfig(**kwargs).validate()


def test_friction_model_of_the_wrong_size_is_rejected():
    from pydrake.systems.framework import DiagramBuilder

    plant, _, frame = add_plant(DiagramBuilder(), "slider")
    config = ObserverConfig(friction_viscous=[0.1, 0.1], friction_coulomb=[0.1, 0.1])
    with pytest.raises(ValueError, match="friction_viscous must have 1 entries"):
        MomentumObserver(plant=plant, frame_E=frame, config=config)
