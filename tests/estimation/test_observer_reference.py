"""Fast observer paths against reference computations (AutoDiff Ṁ, full filterpy EKF)."""

import numpy as np
import scipy.linalg
from filterpy.kalman import ExtendedKalmanFilter
from pydrake.systems.framework import DiagramBuilder

from precise_insert.configs.estimation import ObserverConfig
from precise_insert.estimation.dynamics import RigidBodyTerms
from precise_insert.estimation.observers import EkfContactWrenchObserver

from .plants import add_plant


def _pendulum():
    builder = DiagramBuilder()
    plant, _, frame_E = add_plant(builder, "pendulum")
    return plant, frame_E


def _reference_beta(plant, terms, q, v):
    """β = τ_g + Ṁ·v − C·v − D·v with Ṁ from AutoDiffXd (exact)."""
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, v)
    mdot = terms.mass_matrix_derivative_autodiff(q, v)
    damping = np.array([0.2, 0.05])
    return (
        plant.CalcGravityGeneralizedForces(ctx) + mdot @ v - plant.CalcBiasTerm(ctx) - damping * v
    )


def test_central_difference_mdot_matches_autodiff():
    plant, frame_E = _pendulum()
    terms = RigidBodyTerms(plant=plant, frame_E=frame_E)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, v = rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2)
        p, beta, A = terms.evaluate(q, v)
        ref = _reference_beta(plant, terms, q, v)
        assert np.allclose(beta, ref, rtol=1e-8, atol=1e-9), f"β {beta} != AutoDiff {ref}"
        assert np.allclose(p, terms.mass_matrix(q) @ v, rtol=1e-12), "p != M·v"
        assert np.allclose(A, terms.wrench_map(q), rtol=1e-12), "evaluate's A != wrench_map"
    p, beta, _ = terms.evaluate(np.array([0.3, 0.1]), np.zeros(2))
    assert np.array_equal(p, np.zeros(2)), f"momentum at rest {p}"


class _ReferenceEkf(ExtendedKalmanFilter):
    """filterpy EKF with the position-augmented model written out independently."""

    def __init__(self, plant, terms, h):
        super().__init__(dim_x=6, dim_z=4)
        self.terms, self.h = terms, h

    def predict_x(self, u=0):
        tau_u, q_m = u
        x = self.x.ravel().copy()
        x[:2] += self.h * (tau_u + x[2:4])
        q_mass = x[4:] if q_m is None else q_m
        x[4:] += self.h * np.linalg.inv(self.terms.mass_matrix(q_mass)) @ x[:2]
        self.x = x.reshape(-1, 1)


def test_ekf_fast_path_equals_full_filterpy_reference_through_a_fault():
    plant, frame_E = _pendulum()
    ekf = EkfContactWrenchObserver(plant=plant, frame_E=frame_E)
    assert ekf.uses_positions, "the default EKF should measure the joint positions"
    terms = RigidBodyTerms(plant=plant, frame_E=frame_E)
    Q, R = ekf.noise_covariances
    nv, h = 2, ekf.config.period
    eye, zero = np.eye(nv), np.zeros((nv, nv))
    Mi = np.linalg.inv(terms.mass_matrix(terms.default_positions()))
    F = np.block([[eye, h * eye, zero], [zero, eye, zero], [h * Mi, h * h * Mi, eye]])
    H = np.block([[eye, zero, zero], [zero, zero, eye]])
    assert np.allclose(ekf.model[0], F, rtol=1e-12), "F differs from the written-out model"
    prior = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
    K = prior @ H.T @ np.linalg.inv(H @ prior @ H.T + R)
    P0 = (np.eye(3 * nv) - K @ H) @ prior
    assert np.allclose(ekf.steady_state_covariance, P0, rtol=1e-9), "P∞ differs from DARE"

    ref = _ReferenceEkf(plant, terms, h)
    ref.F, ref.Q, ref.R = F, Q, R
    ctx = ekf.CreateDefaultContext()
    t = np.arange(300) * h
    q_traj = np.vstack([0.8 * np.cos(3 * t), -0.5 + 0.3 * np.sin(5 * t)])
    v_traj = np.vstack([-2.4 * np.sin(3 * t), 1.5 * np.cos(5 * t)])
    tau_traj = np.vstack([0.5 * np.sin(7 * t), 0.2 + 0.1 * t])
    bad = set(range(100, 106))
    u_prev, cov_after_fault, max_err = None, None, 0.0
    for k in range(t.size):
        x_in = np.concatenate([q_traj[:, k], v_traj[:, k]])
        if k in bad:
            x_in[1] = np.nan
        ekf.GetInputPort("robot_state_measured").FixValue(ctx, x_in)
        ekf.GetInputPort("joint_torque_measured").FixValue(ctx, tau_traj[:, k])
        ctx.SetDiscreteState(ekf.EvalUniquePeriodicDiscreteUpdate(ctx))
        if k in bad:
            ref.predict((u_prev, None))
        else:
            q, v = q_traj[:, k], v_traj[:, k]
            p = terms.mass_matrix(q) @ v
            if u_prev is None:
                ref.x = np.concatenate([p, np.zeros(nv), q]).reshape(-1, 1)
                ref.P = P0.copy()
            else:
                ref.predict((u_prev, q))
                z = np.concatenate([p, q]).reshape(-1, 1)
                ref.update(z, lambda _x: H, lambda x: H @ x)
            u_prev = tau_traj[:, k] + _reference_beta(plant, terms, q, v)
        tau_ext = ekf.GetOutputPort("tau_ext_estimated").Eval(ctx)
        max_err = max(max_err, float(np.max(np.abs(tau_ext - ref.x.ravel()[nv : 2 * nv]))))
        if k == max(bad) + 1:
            cov_after_fault = ekf.GetOutputPort("tau_ext_covariance_estimated").Eval(ctx).copy()
    assert max_err < 1e-6, f"fast EKF deviates from the filterpy reference by {max_err} N·m"
    steady = ekf.steady_state_covariance[nv : 2 * nv, nv : 2 * nv].ravel()
    assert not np.allclose(cov_after_fault, steady, rtol=1e-6), "fault did not grow P"
    final = ekf.GetOutputPort("tau_ext_covariance_estimated").Eval(ctx)
    assert np.array_equal(final, steady), "P did not return to the steady state after the fault"


def test_measured_positions_shrink_the_steady_state_torque_uncertainty():
    # Same noise, same bandwidth knob: the positions add information, so the
    # steady-state variance of every τ_ext entry must drop (and the filter
    # without them must be the 2·nv model).
    plant, frame_E = _pendulum()
    with_q = EkfContactWrenchObserver(plant=plant, frame_E=frame_E)
    without = EkfContactWrenchObserver(
        plant=plant, frame_E=frame_E, config=ObserverConfig(ekf_use_positions=False)
    )
    assert without.steady_state_covariance.shape == (4, 4), "no-position EKF has the wrong size"
    var_q = np.diag(with_q.steady_state_covariance[2:4, 2:4])
    var_0 = np.diag(without.steady_state_covariance[2:4, 2:4])
    assert np.all(var_q < 0.98 * var_0), f"τ_ext variance with q {var_q} vs without {var_0}"
