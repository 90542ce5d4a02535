"""EstimationConfig validation and the plant-effect systems."""

import numpy as np
import pytest

from precise_insert.configs.estimation import (
    EstimationConfig,
    LowpassConfig,
    ObserverConfig,
    SensorConfig,
)
from precise_insert.estimation.plant_effects import AdditiveNoise, JointFriction
from precise_insert.scenarios import (
    apply_overrides,
    make_scenario,
    scenario_from_yaml,
    scenario_to_yaml,
)


def test_defaults_validate_and_roundtrip_through_yaml():
    scenario = make_scenario("shaft_bearing")
    scenario.estimation.sensor.force_noise_std = 0.3
    again = scenario_from_yaml(scenario_to_yaml(scenario))
    assert again.estimation == scenario.estimation, "estimation config changed in YAML"
    changed = apply_overrides(scenario, ["estimation.lowpass.cutoff_hz=80"])
    assert changed.estimation.lowpass.cutoff_hz == 80.0
    assert scenario.estimation.lowpass.cutoff_hz == 50.0, "override mutated the caller"


@pytest.mark.parametrize(
    "config, match",
    [
        (EstimationConfig(wrench_source="guess"), "estimation.wrench_source.*guess"),
        (EstimationConfig(sensor=SensorConfig(force_range=0.0)), "estimation.sensor.force_range"),
        (
            EstimationConfig(lowpass=LowpassConfig(cutoff_hz=500.0)),
            "estimation.lowpass.cutoff_hz.*500",
        ),
        (
            EstimationConfig(observer=ObserverConfig(ekf_measurement_std=-1.0)),
            "estimation.observer.ekf_measurement_std.*-1.0",
        ),
        (
            EstimationConfig(observer=ObserverConfig(period=float("nan"))),
            "estimation.observer.period",
        ),
    ],
)
def test_bad_values_name_the_dotted_field(config, match):
    with pytest.raises(ValueError, match=match):
        config.validate()


def test_joint_friction_torque_is_viscous_plus_smoothed_coulomb():
    friction = JointFriction(
        num_positions=2, viscous=[0.1, 0.2], coulomb=[0.5, 0.0], stribeck_velocity=0.01
    )
    ctx = friction.CreateDefaultContext()
    friction.get_input_port().FixValue(ctx, [0.3, 0.1, 1.0, -2.0])
    out = friction.get_output_port().Eval(ctx)
    expected = [-(0.1 * 1.0 + 0.5 * np.tanh(100.0)), 0.2 * 2.0]
    assert np.allclose(out, expected), f"friction {out} != {expected}"
    with pytest.raises(ValueError, match="coulomb"):
        JointFriction(num_positions=1, viscous=[0.1], coulomb=[0.1, 0.2])


def test_additive_noise_statistics_and_determinism():
    def samples(seed, stream):
        noise = AdditiveNoise(std=[0.5, 0.0], period=1e-3, seed=seed, stream=stream)
        ctx = noise.CreateDefaultContext()
        noise.get_input_port().FixValue(ctx, [1.0, 2.0])
        out = []
        for k in range(3000):
            ctx.SetTime(k * 1e-3)
            out.append(noise.get_output_port().Eval(ctx).copy())
        return np.array(out)

    a, b, c = samples(4, 1), samples(4, 1), samples(4, 2)
    assert np.array_equal(a, b), "same seed gave different noise"
    assert not np.array_equal(a, c), "streams 1 and 2 are identical"
    assert abs(a[:, 0].std() - 0.5) < 0.03, f"noise σ {a[:, 0].std()} != 0.5"
    assert np.all(a[:, 1] == 2.0), "zero-σ channel is noisy"
    with pytest.raises(ValueError, match="std"):
        AdditiveNoise(std=[-1.0], period=1e-3, seed=0)


def test_encoder_quantisation_step_and_error_statistics():
    # A 20-bit encoder: readings are whole multiples of Δ, within Δ/2 of the
    # truth, and on a slow ramp the error is uniform with σ = Δ/√12.
    step = 2.0 * np.pi / 2**20
    enc = AdditiveNoise(std=[0.0, 0.0], period=1e-3, seed=0, resolution=[step, 0.0])
    ctx = enc.CreateDefaultContext()
    truth = 0.3 + np.linspace(0.0, 500.0 * step, 4001)
    errors = []
    for k, q in enumerate(truth):
        ctx.SetTime(k * 1e-3)
        enc.get_input_port().FixValue(ctx, [q, q])
        y = enc.get_output_port().Eval(ctx)
        assert abs(y[0] / step - round(y[0] / step)) < 1e-6, f"{y[0]} is not a multiple of Δ"
        assert y[1] == q, "unquantised channel changed"
        errors.append(y[0] - q)
    errors = np.array(errors)
    assert np.abs(errors).max() <= 0.5 * step * (1 + 1e-9), f"error {np.abs(errors).max()} > Δ/2"
    sigma = errors.std()
    assert abs(sigma - step / np.sqrt(12.0)) < 0.05 * step, f"quantisation σ {sigma} vs Δ/√12"
    with pytest.raises(ValueError, match="resolution.*-1"):
        AdditiveNoise(std=[0.0], period=1e-3, seed=0, resolution=[-1.0])
