"""FTSensorModel: statistics, saturation, quantisation, latency, determinism."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

from precise_insert.configs.estimation import SensorConfig
from precise_insert.estimation.ft_sensor import FTSensorModel

_OFF = dict(
    saturation_enabled=False,
    quantization_enabled=False,
    noise_enabled=False,
    bias_enabled=False,
    drift_enabled=False,
    latency_enabled=False,
)


def _config(**on) -> SensorConfig:
    return SensorConfig(**{**_OFF, **on})


def _run(config: SensorConfig, wrench, duration: float, seed: int = 0):
    """Simulate the sensor on a constant wrench; returns (times, outputs, status)."""
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(np.asarray(wrench, dtype=float)))
    sensor = builder.AddSystem(FTSensorModel(config, seed=seed))
    builder.Connect(source.get_output_port(), sensor.get_input_port())
    log = LogVectorOutput(sensor.GetOutputPort("wrench_sensor_measured"), builder, config.period)
    status = LogVectorOutput(sensor.GetOutputPort("sensor_status_measured"), builder, config.period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    ctx = simulator.get_context()
    return log.FindLog(ctx).sample_times(), log.FindLog(ctx).data(), status.FindLog(ctx).data()


WRENCH = np.array([0.01, -0.02, 0.03, 1.0, -2.0, -5.0])


def test_noise_sigma_and_mean_measured_from_samples():
    _, y, _ = _run(_config(noise_enabled=True), WRENCH, 3.0)
    y = y[:, 1:]  # first log entry precedes the first sample
    std = y.std(axis=1)
    assert np.allclose(std[3:], 0.2, rtol=0.06), f"force noise σ {std[3:]} != 0.2 N"
    assert np.allclose(std[:3], 2e-3, rtol=0.06), f"torque noise σ {std[:3]} != 2e-3 N·m"
    err = np.abs(y.mean(axis=1) - WRENCH)
    assert np.all(err < 4 * std / np.sqrt(y.shape[1])), f"noise is biased: mean error {err}"
    corr = np.corrcoef(y[3:])
    assert np.max(np.abs(corr - np.eye(3))) < 0.1, f"channels are correlated: {corr}"


def test_quantisation_step_and_error_bound():
    cfg = _config(quantization_enabled=True, noise_enabled=True)
    _, y, _ = _run(cfg, WRENCH, 1.0)
    forces = y[3:, 1:] * 128.0
    assert np.allclose(forces, np.round(forces), atol=1e-9), "forces are not multiples of 1/128 N"
    levels = np.unique(np.round(forces[2]))
    central = levels[np.abs(levels - (-5.0 * 128)) <= 0.1 * 128]  # within ±0.5σ
    assert np.all(np.diff(central) == 1), f"quantisation step is not 1/128 N: {central}"
    _, y_clean, _ = _run(_config(quantization_enabled=True), WRENCH, 0.01)
    err = np.abs(y_clean[:, -1] - WRENCH)
    assert np.all(err[3:] <= 0.5 / 128 + 1e-12), f"force quantisation error {err[3:]}"
    assert np.all(err[:3] <= 0.5 / 4000 + 1e-12), f"torque quantisation error {err[:3]}"


def test_saturation_clips_and_flags():
    wrench = np.array([0.3, 0.0, -0.1, 25.0, -30.0, 10.0])
    _, y, status = _run(_config(saturation_enabled=True), wrench, 0.01)
    expected = np.array([0.25, 0.0, -0.1, 18.0, -18.0, 10.0])
    assert np.allclose(y[:, -1], expected), f"saturated output {y[:, -1]} != {expected}"
    assert np.array_equal(status[:6, -1], [1, 0, 0, 1, 1, 0]), f"flags {status[:, -1]}"
    assert status[6, -1] == 0.0


def test_latency_delays_a_step_by_whole_periods():
    cfg = _config(latency_enabled=True)
    cfg.latency = 3e-3
    t, y, _ = _run(cfg, WRENCH, 0.01)
    first = int(np.argmax(np.abs(y[5]) > 0))
    t_plain, y_plain, _ = _run(_config(), WRENCH, 0.01)
    first_plain = int(np.argmax(np.abs(y_plain[5]) > 0))
    assert first - first_plain == 3, f"latency of {first - first_plain} samples, expected 3"
    assert np.allclose(y[:, -1], WRENCH)


def test_bias_and_drift_statistics():
    cfg = _config(bias_enabled=True, drift_enabled=True)
    cfg.bias = [0.0, 0.0, 0.0, 0.5, 0.0, -0.25]
    cfg.drift_force_std = 0.1  # N/√s
    finals = []
    for seed in range(16):
        _, y, _ = _run(cfg, np.zeros(6), 1.0, seed=seed)
        finals.append(y[3:, -1] - np.array(cfg.bias[3:]))
    drift = np.array(finals).ravel()  # 48 draws of N(0, 0.1² · 1 s)
    assert 0.06 < drift.std() < 0.14, f"drift σ after 1 s {drift.std()} != 0.1 N"
    assert abs(drift.mean()) < 0.06, f"drift mean {drift.mean()} is not ≈ 0"


def test_same_seed_same_output_bitwise_other_seed_differs():
    cfg = SensorConfig()
    _, a, _ = _run(cfg, WRENCH, 0.2, seed=7)
    _, b, _ = _run(cfg, WRENCH, 0.2, seed=7)
    _, c, _ = _run(cfg, WRENCH, 0.2, seed=8)
    assert np.array_equal(a, b), "same seed gave different outputs"
    assert not np.array_equal(a, c), "different seeds gave identical outputs"


def test_nan_input_is_flagged_and_never_emitted():
    wrench = WRENCH.copy()
    wrench[4] = np.nan
    _, y, status = _run(SensorConfig(), wrench, 0.02)
    assert np.all(np.isfinite(y)), "sensor emitted NaN"
    assert status[6, -1] == 1.0, "invalid input not flagged"


def test_bad_config_names_the_field():
    with pytest.raises(ValueError, match="sensor.force_noise_std.*-0.1"):
        FTSensorModel(SensorConfig(force_noise_std=-0.1))
    with pytest.raises(ValueError, match="sensor.bias"):
        FTSensorModel(SensorConfig(bias=[0.0, 1.0]))
    with pytest.raises(TypeError, match="seed"):
        FTSensorModel(SensorConfig(), seed=1.5)
    with pytest.raises(TypeError, match="saturation_enabled"):
        FTSensorModel(SensorConfig(saturation_enabled="yes"))


def _run_with_context_seed(seed_param: int | None, duration: float = 0.05, ctor_seed: int = 0):
    """Simulate the default sensor; optionally set the seed parameter in the context."""
    cfg = SensorConfig()
    builder = DiagramBuilder()
    source = builder.AddSystem(ConstantVectorSource(WRENCH))
    sensor = builder.AddSystem(FTSensorModel(cfg, seed=ctor_seed))
    builder.Connect(source.get_output_port(), sensor.get_input_port())
    log = LogVectorOutput(sensor.GetOutputPort("wrench_sensor_measured"), builder, cfg.period)
    simulator = Simulator(builder.Build())
    root = simulator.get_context()
    sensor_ctx = sensor.GetMyMutableContextFromRoot(root)
    if seed_param is not None:
        sensor.set_seed(sensor_ctx, seed_param)
    assert sensor.get_seed(sensor_ctx) == (ctor_seed if seed_param is None else seed_param)
    simulator.AdvanceTo(duration)
    return log.FindLog(root).data()


def test_seed_parameter_in_context_selects_the_noise_sequence():
    default = _run_with_context_seed(None, ctor_seed=5)
    again = _run_with_context_seed(5)  # parameter 5 on a sensor built with seed 0
    assert np.array_equal(default, again), "seed parameter 5 != sensor constructed with seed 5"
    other = _run_with_context_seed(2**53 - 1)
    assert not np.array_equal(default, other), "a different seed parameter repeated the noise"
    assert np.array_equal(other, _run_with_context_seed(2**53 - 1)), "same parameter, new output"


def test_restoring_the_default_context_restores_the_default_seed():
    sensor = FTSensorModel(SensorConfig(), seed=3)
    default = sensor.CreateDefaultContext()
    ctx = sensor.CreateDefaultContext()
    sensor.set_seed(ctx, 123456789)
    ctx.SetTimeStateAndParametersFrom(default)
    assert sensor.get_seed(ctx) == 3, f"seed after restore {sensor.get_seed(ctx)} != 3"


def test_bad_seed_parameter_is_rejected_with_its_value():
    sensor = FTSensorModel(SensorConfig())
    ctx = sensor.CreateDefaultContext()
    with pytest.raises(ValueError, match="seed.*-1"):
        sensor.set_seed(ctx, -1)
    with pytest.raises(ValueError, match=str(2**53)):
        sensor.set_seed(ctx, 2**53)
    with pytest.raises(TypeError, match="seed.*0.5"):
        sensor.set_seed(ctx, 0.5)
