"""ButterworthLowpass against scipy.signal's design and filtering."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial
from scipy import signal

from precise_insert.configs.estimation import LowpassConfig
from precise_insert.estimation.lowpass import ButterworthLowpass, design_butterworth_sos

H = 1e-3


def _filter_samples(config: LowpassConfig, u: np.ndarray) -> np.ndarray:
    """Run the Drake filter on samples u (channels × N) held over each period."""
    n = u.shape[1]
    times = np.arange(n + 1) * config.period
    values = np.hstack([u, u[:, -1:]])
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(times, values)))
    lowpass = builder.AddSystem(ButterworthLowpass(config, size=u.shape[0]))
    builder.Connect(source.get_output_port(), lowpass.get_input_port())
    log = LogVectorOutput(lowpass.get_output_port(), builder, config.period)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(n * config.period)
    data = log.FindLog(simulator.get_context()).data()
    # The log at t_k records the output before that instant's update, so log
    # entry k + 1 holds y_k, the filter output for input samples u_0..u_k.
    return data[:, 1 : n + 1]


def test_matches_sosfilt_sample_by_sample():
    config = LowpassConfig(order=4, cutoff_hz=40.0, period=H)
    rng = np.random.default_rng(3)
    u = rng.standard_normal((3, 400))
    y = _filter_samples(config, u)
    expected = signal.sosfilt(design_butterworth_sos(config), u, axis=1)
    assert np.allclose(y, expected, atol=1e-12), f"max error {np.max(np.abs(y - expected))}"


@pytest.mark.parametrize("order", [2, 3])
def test_frequency_response_equals_scipy_at_three_frequencies(order):
    config = LowpassConfig(order=order, cutoff_hz=50.0, period=H)
    freqs = np.array([10.0, 50.0, 150.0])
    n = 2000
    t = np.arange(n) * H
    u = np.sin(2 * np.pi * freqs[:, None] * t[None, :])
    y = _filter_samples(config, u)
    _, expected = signal.sosfreqz(design_butterworth_sos(config), worN=freqs, fs=1.0 / H)
    tail = slice(n // 2, n)  # after the transient
    for i, f in enumerate(freqs):
        basis = np.column_stack([np.sin(2 * np.pi * f * t[tail]), np.cos(2 * np.pi * f * t[tail])])
        (a, b), *_ = np.linalg.lstsq(basis, y[i, tail], rcond=None)
        measured = a + 1j * b  # y = Re(H·e^{iωt}) for u = sin: a = Re H, b = Im H
        assert abs(measured - expected[i]) < 1e-6, (
            f"order {order}, {f} Hz: H = {measured}, scipy {expected[i]}"
        )
    assert abs(abs(expected[1]) - 2**-0.5) < 1e-9, "cut-off is not the -3 dB point"


def test_steady_state_start_has_no_transient():
    config = LowpassConfig(order=2, cutoff_hz=20.0, period=H)
    lowpass = ButterworthLowpass(config, size=2)
    ctx = lowpass.CreateDefaultContext()
    lowpass.get_input_port().FixValue(ctx, [3.0, -1.5])
    lowpass.set_steady_state(ctx, np.array([3.0, -1.5]))
    simulator = Simulator(lowpass, ctx)
    simulator.AdvanceTo(0.05)
    out = lowpass.get_output_port().Eval(simulator.get_context())
    assert np.allclose(out, [3.0, -1.5], atol=1e-12), f"steady-state start drifted to {out}"


def test_cutoff_above_nyquist_and_bad_order_raise():
    with pytest.raises(ValueError, match=r"lowpass.cutoff_hz.*Nyquist.*600"):
        ButterworthLowpass(LowpassConfig(cutoff_hz=600.0, period=H))
    with pytest.raises(ValueError, match=r"lowpass.order.*0"):
        ButterworthLowpass(LowpassConfig(order=0))
    with pytest.raises(ValueError, match="size"):
        ButterworthLowpass(LowpassConfig(), size=0)
