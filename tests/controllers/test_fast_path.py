"""The fast per-update paths equal the reference computations (tests/controllers/reference.py)."""

import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.framework import DiagramBuilder
from reference import (
    reference_hybrid_torque,
    reference_impedance_torque,
    reference_modal_damping,
    reference_terms,
)

from precise_insert.configs.controllers import HybridGains, ImpedanceGains
from precise_insert.controllers.hybrid import HybridForceImpedanceController
from precise_insert.controllers.impedance import CartesianImpedanceController, modal_damping
from precise_insert.controllers.limits import pose_error, pose_error_matrix
from precise_insert.models_sdf import ARM_HOME_Q
from precise_insert.scenarios import make_scenario
from precise_insert.station import add_insertion_station

RTOL = 1e-9
N_STATES = 25


@pytest.fixture(scope="module")
def arm():
    builder = DiagramBuilder()
    return add_insertion_station(builder=builder, scenario=make_scenario("peg_skill"))


def _random_states(station, seed, count=N_STATES):
    rng = np.random.default_rng(seed)
    lo = station.plant.GetPositionLowerLimits() + 0.05
    hi = station.plant.GetPositionUpperLimits() - 0.05
    for _ in range(count):
        q = np.clip(ARM_HOME_Q + rng.normal(0.0, 0.4, 7), lo, hi)
        yield rng, q, rng.normal(0.0, 0.5, 7)


def _close(a, b, what):
    a, b = np.asarray(a), np.asarray(b)
    err = np.abs(a - b).max() / (1.0 + np.abs(b).max())
    assert err <= RTOL, f"{what}: fast path differs from reference by {err:.3g} (relative)"


def _no_limits(cls, **kw):
    return cls(
        torque_limit=[1e9] * 7,
        torque_rate_limit=0.0,
        allocation="clip",
        damping_refresh_tolerance=0.0,
        **kw,
    )


def test_arm_terms_equal_reference_on_random_states(arm):
    ctrl = CartesianImpedanceController(
        plant=arm.plant,
        frame_E=arm.frame_E,
        gains=ImpedanceGains(),
        control_period=1e-3,
        model_instance=arm.robot_instance,
    )
    for _, q, v in _random_states(arm, 1):
        fast = ctrl.arm_model.terms(q, v)
        ref = reference_terms(arm.plant, arm.frame_E, arm.robot_instance, q, v)
        _close(fast.T_WE, ref["X_WE"].GetAsMatrix4(), "X_WE")
        for name in ("J", "V_WE", "M", "Cv", "tau_g", "Lambda", "J_bar"):
            _close(getattr(fast, name), ref[name], name)
        tau = np.linspace(-1.0, 1.0, 7)
        _close(fast.project_nullspace(tau), fast.nullspace_projector() @ tau, "null space")


@pytest.mark.parametrize("singular_S", [False, True])
def test_modal_damping_equals_scipy_eigh(singular_S):
    rng = np.random.default_rng(2)
    for _ in range(20):
        A = rng.normal(size=(6, 6))
        Lam = A @ A.T + 0.1 * np.eye(6)
        d = rng.uniform(1.0, 600.0, 6)
        if singular_S:
            d[5] = 0.0  # the hybrid's zero z stiffness
        B = np.linalg.qr(rng.normal(size=(6, 6)))[0]
        S = B @ np.diag(d) @ B.T
        _close(modal_damping(S, Lam, 0.7), reference_modal_damping(S, Lam, 0.7), "D")


def test_pose_error_matrix_equals_drake_quaternion_path():
    rng = np.random.default_rng(3)
    angles = np.concatenate([rng.uniform(0.0, 0.5, 20), rng.uniform(2.6, np.pi - 1e-3, 20)])
    for angle in angles:  # the second half exercises the near-180° fallback
        axis = rng.normal(size=3)
        R_err = RotationMatrix(_axis_angle(axis / np.linalg.norm(axis), angle))
        X_D = RigidTransform(RollPitchYaw(rng.normal(size=3)), rng.normal(size=3))
        X_E = RigidTransform(R_err @ X_D.rotation(), rng.normal(size=3))
        _close(
            pose_error_matrix(X_E.GetAsMatrix4(), X_D.GetAsMatrix4()),
            pose_error(X_E, X_D),
            f"pose error at {angle:.3f} rad",
        )


def _axis_angle(axis, angle):
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _desired(rng, X_WE):
    R = RotationMatrix(RollPitchYaw(rng.normal(0.0, 0.2, 3))) @ X_WE.rotation()
    return RigidTransform(R, X_WE.translation() + rng.normal(0.0, 0.02, 3))


def test_impedance_torque_equals_reference_on_random_states(arm):
    gains = _no_limits(ImpedanceGains)
    ctrl = CartesianImpedanceController(
        plant=arm.plant,
        frame_E=arm.frame_E,
        gains=gains,
        control_period=1e-3,
        model_instance=arm.robot_instance,
        q_posture=ARM_HOME_Q,
    )
    ctx = ctrl.CreateDefaultContext()
    for rng, q, v in _random_states(arm, 4):
        ref_t = reference_terms(arm.plant, arm.frame_E, arm.robot_instance, q, v)
        X_des, V_des = _desired(rng, ref_t["X_WE"]), rng.normal(0.0, 0.1, 6)
        ctrl.GetInputPort("robot_state_measured").FixValue(ctx, np.concatenate([q, v]))
        ctrl.GetInputPort("X_WE_desired").FixValue(ctx, X_des)
        ctrl.GetInputPort("V_WE_desired").FixValue(ctx, V_des)
        u, saturated, *_ = ctrl.compute_torque(ctx)
        assert not saturated, "no limit should bind at 1e9 N·m"
        ref = reference_impedance_torque(ref_t, gains, q, v, ARM_HOME_Q, X_des, V_des)
        _close(u, ref, "impedance torque")


def test_hybrid_torque_equals_reference_on_random_states(arm):
    gains = _no_limits(HybridGains)
    ctrl = HybridForceImpedanceController(
        plant=arm.plant,
        frame_E=arm.frame_E,
        gains=gains,
        control_period=1e-3,
        model_instance=arm.robot_instance,
        q_posture=ARM_HOME_Q,
    )
    ctx = ctrl.CreateDefaultContext()
    for rng, q, v in _random_states(arm, 5):
        ref_t = reference_terms(arm.plant, arm.frame_E, arm.robot_instance, q, v)
        X_des = _desired(rng, ref_t["X_WE"])
        F = rng.normal(0.0, 10.0, 6)
        xi = np.zeros(6)
        xi[5] = rng.uniform(-10.0, 10.0)
        ctrl.GetInputPort("robot_state_measured").FixValue(ctx, np.concatenate([q, v]))
        ctrl.GetInputPort("X_WE_desired").FixValue(ctx, X_des)
        ctrl.GetInputPort("F_E_W_measured").FixValue(ctx, F)
        ctx.SetDiscreteState(ctrl._xi_index, xi)
        u = ctrl.compute_torque(ctx)[0]
        ref = reference_hybrid_torque(ref_t, gains, q, v, ARM_HOME_Q, X_des, F, xi)
        _close(u, ref, "hybrid torque")


def test_cached_damping_stays_within_one_percent_and_refreshes(arm):
    gains = ImpedanceGains(torque_limit=[1e9] * 7, torque_rate_limit=0.0, allocation="clip")
    tol = gains.damping_refresh_tolerance
    ctrl = CartesianImpedanceController(
        plant=arm.plant,
        frame_E=arm.frame_E,
        gains=gains,
        control_period=1e-3,
        model_instance=arm.robot_instance,
    )
    S = np.asarray(gains.stiffness)
    ctx = ctrl.CreateDefaultContext()
    ctrl.GetInputPort("X_WE_desired").FixValue(ctx, RigidTransform())
    worst = 0.0
    for rng, q, v in _random_states(arm, 6, 40):
        x = np.concatenate([q, v])
        ctrl.GetInputPort("robot_state_measured").FixValue(ctx, x)
        ctx.SetDiscreteState(ctrl.EvalUniquePeriodicDiscreteUpdate(ctx))  # stores D(q)
        D_q = reference_modal_damping(S, ctrl.arm_model.terms(q, v).Lambda, 1.0)
        near = q + rng.uniform(-tol, tol, 7)
        terms = ctrl.arm_model.terms(near, v)
        D_used = ctrl._cached_damping(ctx, terms, ctrl.damping_matrix)
        _close(D_used, D_q, "cached D (must be the one stored at q)")
        D_exact = reference_modal_damping(S, terms.Lambda, 1.0)
        worst = max(worst, np.linalg.norm(D_used - D_exact, 2) / np.linalg.norm(D_exact, 2))
        far = q + 3 * tol
        terms = ctrl.arm_model.terms(far, v)
        D_far = ctrl._cached_damping(ctx, terms, ctrl.damping_matrix)
        _close(D_far, reference_modal_damping(S, terms.Lambda, 1.0), "refreshed D")
    assert worst < 0.01, f"cached damping off by {worst:.2%} within the refresh tolerance"
