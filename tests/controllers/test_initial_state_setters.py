"""Public setters that start a system's Context state (instead of writes by index)."""

import numpy as np
import pytest

from precise_insert.configs.controllers import AdmittanceGains
from precise_insert.configs.estimation import SensorConfig
from precise_insert.controllers.admittance import StageAdmittanceController
from precise_insert.estimation.ft_sensor import FTSensorModel


def test_admittance_starts_at_rest_at_q0_with_a_quantised_command():
    gains = AdmittanceGains()
    ctrl = StageAdmittanceController(gains=gains, control_period=1e-3, q0=np.zeros(6))
    ctx = ctrl.CreateDefaultContext()
    q0 = np.array([1.4e-6, -2.6e-6, 3e-3, 0.0, 0.0, 0.0])
    ctrl.set_initial_state(ctx, q0)
    command = ctrl.GetOutputPort("stage_position_commanded").Eval(ctx)
    expected = np.round(q0 / np.asarray(gains.resolution)) * np.asarray(gains.resolution)
    np.testing.assert_allclose(command, expected, rtol=0, atol=1e-15)
    assert command[0] == pytest.approx(1e-6) and command[1] == pytest.approx(-3e-6), command
    state = ctx.get_discrete_state(0).get_value()
    np.testing.assert_array_equal(state, np.concatenate([q0, np.zeros(6)]))
    with pytest.raises(ValueError, match="q0"):
        ctrl.set_initial_state(ctx, np.full(6, np.nan))


def test_sensor_steady_state_reads_the_given_wrench_at_once():
    sensor = FTSensorModel(SensorConfig(), seed=3)
    ctx = sensor.CreateDefaultContext()
    reading = np.array([0.01, -0.02, 0.0, 0.5, -0.25, 9.81])
    sensor.set_steady_state(ctx, reading)
    np.testing.assert_array_equal(sensor.GetOutputPort("wrench_sensor_measured").Eval(ctx), reading)
    np.testing.assert_array_equal(sensor.GetOutputPort("sensor_status_measured").Eval(ctx), 0)
    with pytest.raises(ValueError, match="reading"):
        sensor.set_steady_state(ctx, np.zeros(5))
