"""Momentum observer and EKF contact-wrench observer on 1- and 2-DOF plants."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from precise_insert.configs.estimation import ObserverConfig
from precise_insert.estimation.dynamics import RigidBodyTerms
from precise_insert.estimation.observers import EkfContactWrenchObserver, MomentumObserver

from .plants import SLIDER_MASS, add_plant, build_observed

G = 9.81
F_Z = 5.0  # N, the step applied to the slider
T_STEP = 0.1


def _momentum(plant, frame_E):
    return MomentumObserver(plant=plant, frame_E=frame_E)


def _ekf(plant, frame_E):
    return EkfContactWrenchObserver(plant=plant, frame_E=frame_E)


def _rise_time(t, y, final, t0):
    after = (t >= t0 - 1e-12) & (y >= 0.632 * final)
    return t[np.argmax(after)] - t0


@pytest.fixture(scope="module")
def slider_run():
    # Gravity-compensated slider; a +5 N force along z steps on at 0.1 s.
    simulator, plant, frame_E, systems, logs = build_observed(
        "slider",
        actuation=[SLIDER_MASS * G],
        observers=[_momentum, _ekf],
        force=(np.array([0, 0, 0, 0, 0, F_Z]), T_STEP),
    )
    simulator.AdvanceTo(0.3)
    ctx = simulator.get_context()
    data = {key: log.FindLog(ctx).data() for key, log in logs.items()}
    return logs["state"].FindLog(ctx).sample_times(), data


def test_momentum_observer_matches_discrete_first_order_law(slider_run):
    t, data = slider_run
    r = data[(0, "tau_ext_estimated")][0]
    # period 0 (default) = the plant step: the slider of plants.py steps at 1 ms
    K, h = ObserverConfig().momentum_gain, 1e-3
    assert ObserverConfig().period == 0.0
    # First-order discrete law r_j = F·(1 − (1 − K·h)^j); the log at
    # t_s + j·h shows r_j (force switched on at t_s).
    j = np.round((t - T_STEP) / h).astype(int)
    expected = np.where(j > 0, F_Z * (1.0 - (1.0 - K * h) ** np.maximum(j, 0)), 0.0)
    err = np.max(np.abs(r - expected))
    assert err < 1e-6 * F_Z, f"momentum residual deviates from the analytic law by {err} N"


@pytest.mark.parametrize("index", [0, 1])
def test_constant_force_recovered_with_rise_time_and_no_bias(slider_run, index):
    t, data = slider_run
    tau = data[(index, "tau_ext_estimated")][0]
    wrench = data[(index, "F_E_W_estimated")]
    before = np.abs(tau[t < T_STEP]).max()
    assert before < 1e-6, f"observer {index} reports {before} N with no external force"
    bias = abs(tau[-1] - F_Z)
    assert bias < 1e-6 * F_Z, f"observer {index} steady-state bias {bias} N"
    expected_wrench = np.array([0, 0, 0, 0, 0, F_Z])
    assert np.allclose(wrench[:, -1], expected_wrench, atol=1e-4), f"F_E_W {wrench[:, -1]}"
    rise = _rise_time(t, tau, F_Z, T_STEP)
    assert 1e-3 <= rise <= 10e-3, f"observer {index} 63 % rise time {rise} s not in [1, 10] ms"


def test_double_pendulum_free_swing_and_tip_force():
    # Swinging, damped double pendulum (M(q) varies, Coriolis, gravity, joint
    # damping all matter); a constant tip force switches on at 0.5 s.
    F_W = np.array([0.0, 0.0, 0.0, 3.0, 0.0, -2.0])
    simulator, plant, frame_E, systems, logs = build_observed(
        "pendulum",
        actuation=[0.0, 0.0],
        observers=[_momentum, _ekf],
        force=(F_W, 0.5),
        q0=[0.8, -0.5],
    )
    simulator.AdvanceTo(1.0)
    ctx = simulator.get_context()
    t = logs["state"].FindLog(ctx).sample_times()
    x = logs["state"].FindLog(ctx).data()
    terms = RigidBodyTerms(plant=plant, frame_E=frame_E)
    truth = np.array(
        [terms.jacobian(x[:2, k]).T @ F_W if t[k] >= 0.5 else np.zeros(2) for k in range(len(t))]
    ).T
    speed = np.abs(x[2:]).max()
    assert speed > 1.0, f"pendulum barely moves ({speed} rad/s); the test would prove nothing"
    for index in (0, 1):
        tau = logs[(index, "tau_ext_estimated")].FindLog(ctx).data()
        free = (t > 0.05) & (t < 0.5)
        loaded = t > 0.6
        free_err = np.abs(tau[:, free]).max()
        assert free_err < 0.02, f"observer {index}: {free_err} N·m of phantom torque in free swing"
        err = np.abs(tau[:, loaded] - truth[:, loaded]).max()
        scale = np.abs(truth[:, loaded]).max()
        assert err < 0.05 * scale, f"observer {index}: tip-force torque error {err} of {scale} N·m"


@pytest.mark.parametrize("make", [_momentum, _ekf])
def test_nan_measurement_holds_estimate_and_flags(make):
    simulator, plant, frame_E, systems, logs = build_observed(
        "slider",
        actuation=[SLIDER_MASS * G],
        observers=[make],
        force=(np.array([0, 0, 0, 0, 0, F_Z]), 0.05),
        corrupt=(0.15, 0.16),
    )
    simulator.AdvanceTo(0.3)
    ctx = simulator.get_context()
    t = logs["state"].FindLog(ctx).sample_times()
    tau = logs[(0, "tau_ext_estimated")].FindLog(ctx).data()[0]
    wrench = logs[(0, "F_E_W_estimated")].FindLog(ctx).data()
    status = logs[(0, "observer_status_estimated")].FindLog(ctx).data()
    assert np.all(np.isfinite(tau)) and np.all(np.isfinite(wrench)), "observer emitted NaN"
    window = (t > 0.1505) & (t < 0.1605)
    assert np.all(status[0, window] == 1.0), f"fault flag not raised: {status[0, window]}"
    assert status[1, -1] == 10.0, f"expected 10 rejected updates, counted {status[1, -1]}"
    assert status[0, -1] == 0.0, "fault flag stuck after the fault ended"
    held = tau[window]
    assert np.ptp(held) < 1e-9, f"estimate moved while measurements were NaN: {held}"
    assert abs(tau[-1] - F_Z) < 1e-3 * F_Z, f"did not recover after the fault: {tau[-1]}"


def test_mass_matrix_derivative_matches_finite_difference():
    builder = DiagramBuilder()
    plant, _, frame_E = add_plant(builder, "pendulum")
    terms = RigidBodyTerms(plant=plant, frame_E=frame_E)
    q, v = np.array([0.4, -1.1]), np.array([1.3, -0.7])
    eps = 1e-6
    mdot = (terms.mass_matrix(q + eps * v) - terms.mass_matrix(q - eps * v)) / (2 * eps)
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, v)
    expected_beta = (
        plant.CalcGravityGeneralizedForces(ctx)
        + mdot @ v
        - plant.CalcBiasTerm(ctx)
        - np.array([0.2, 0.05]) * v
    )
    p, beta = terms.momentum_terms(q, v)
    assert np.allclose(p, terms.mass_matrix(q) @ v), "p != M·v"
    assert np.allclose(beta, expected_beta, atol=1e-7), f"β {beta} != {expected_beta}"


def test_bad_inputs_raise_naming_the_field():
    builder = DiagramBuilder()
    plant, _, frame_E = add_plant(builder, "slider")
    with pytest.raises(ValueError, match="process_covariance"):
        EkfContactWrenchObserver(
            plant=plant, frame_E=frame_E, process_covariance=np.diag([1.0, -1.0])
        )
    with pytest.raises(ValueError, match="measurement_covariance.*positive definite"):
        EkfContactWrenchObserver(
            plant=plant, frame_E=frame_E, measurement_covariance=np.zeros((2, 2))
        )
    # state [p; τ_ext; q] on the 1-DOF slider: 3x3 (2x2 without positions)
    with pytest.raises(ValueError, match=r"process_covariance must be 3x3"):
        EkfContactWrenchObserver(plant=plant, frame_E=frame_E, process_covariance=np.eye(2))
    with pytest.raises(ValueError, match=r"process_covariance must be 2x2"):
        EkfContactWrenchObserver(
            plant=plant,
            frame_E=frame_E,
            config=ObserverConfig(ekf_use_positions=False),
            process_covariance=np.eye(3),
        )
    with pytest.raises(ValueError, match="observer.ekf_position_noise_std.*0.0"):
        EkfContactWrenchObserver(
            plant=plant, frame_E=frame_E, config=ObserverConfig(ekf_position_noise_std=0.0)
        )
    with pytest.raises(ValueError, match="observer.momentum_gain"):
        MomentumObserver(plant=plant, frame_E=frame_E, config=ObserverConfig(momentum_gain=-1.0))
    with pytest.raises(ValueError, match="observer.momentum_gain·period"):
        MomentumObserver(plant=plant, frame_E=frame_E, config=ObserverConfig(momentum_gain=2000.0))
    other_builder = DiagramBuilder()
    other_plant, _, other_frame = add_plant(other_builder, "pendulum")
    with pytest.raises(ValueError, match="frame_E 'tip'"):
        MomentumObserver(plant=plant, frame_E=other_frame)
    with pytest.raises(TypeError, match="plant"):
        MomentumObserver(plant="arm", frame_E=frame_E)


def test_observer_period_follows_the_plant_step_or_raises():
    """Default period = the plant's step; a period the plant's step does not divide raises."""
    for step in (1e-3, 2e-3, 5e-3):
        plant, _, frame_E = add_plant(DiagramBuilder(), "slider", time_step=step)
        plant_step = plant.time_step()
        for cls in (MomentumObserver, EkfContactWrenchObserver):
            obs = cls(plant=plant, frame_E=frame_E)
            assert obs.config.period == pytest.approx(plant_step), (
                f"{cls.__name__} runs at {obs.config.period} s on a {plant_step} s plant"
            )
        if ObserverConfig().momentum_gain * 2 * plant_step < 1:  # K_O·h < 1 at twice the step
            twice = MomentumObserver(
                plant=plant, frame_E=frame_E, config=ObserverConfig(period=2 * plant_step)
            )
            assert twice.config.period == pytest.approx(2 * plant_step)
    plant, _, frame_E = add_plant(DiagramBuilder(), "slider", time_step=2e-3)
    for bad in (1e-3, 3e-3):
        with pytest.raises(ValueError, match=rf"observer.period .*{bad!r}"):
            MomentumObserver(plant=plant, frame_E=frame_E, config=ObserverConfig(period=bad))
    with pytest.raises(ValueError, match="observer.momentum_gain·period"):
        MomentumObserver(plant=plant, frame_E=frame_E, config=ObserverConfig(momentum_gain=600.0))
