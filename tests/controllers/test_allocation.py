"""OSQP torque allocation: exact when unconstrained, optimal when limits bind."""

import numpy as np
import scipy.optimize

from precise_insert.controllers.allocation import TorqueAllocator
from precise_insert.controllers.limits import torque_bounds


def _problem(seed=0, n=7):
    rng = np.random.default_rng(seed)
    J_bar = rng.normal(size=(n, 6))
    u_des = rng.normal(scale=10.0, size=n)
    return J_bar, u_des


def test_equals_unconstrained_solution_when_no_limit_binds():
    J_bar, u_des = _problem()
    alloc = TorqueAllocator(7)
    u, sat = alloc.solve(u_des, J_bar, -100 * np.ones(7), 100 * np.ones(7), np.zeros(7))
    assert np.allclose(u, u_des, atol=1e-6), f"QP moved an unconstrained torque: {u - u_des}"
    assert not sat, "saturation flag set without active limit"


def test_matches_scipy_bounded_least_squares_when_limits_bind():
    J_bar, u_des = _problem(1)
    lo, hi = -5 * np.ones(7), 5 * np.ones(7)
    alloc = TorqueAllocator(7, regularization=1e-4)
    u, sat = alloc.solve(u_des, J_bar, lo, hi, np.zeros(7))
    # Same cost as ½‖A(u − u_des)‖² with A = [J̄ᵀ; √ε I].
    A = np.vstack([J_bar.T, np.sqrt(1e-4) * np.eye(7)])
    ref = scipy.optimize.lsq_linear(A, A @ u_des, bounds=(lo, hi), tol=1e-12).x
    assert sat, "limits bind but saturation flag is off"
    assert np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12), f"bounds violated: {u}"
    assert np.allclose(u, ref, atol=1e-4), f"OSQP {u} vs scipy {ref}"


def test_rate_bounds_keep_lower_below_upper():
    lo, hi = torque_bounds(np.array([1.0, 1.0]), np.array([5.0, -5.0]), 10.0, 1e-3)
    assert np.all(lo <= hi), f"inconsistent bounds {lo} {hi}"
    # The magnitude limit wins over the rate limit when the previous torque is outside it.
    assert np.allclose(lo, [1.0, -1.0]) and np.allclose(hi, [1.0, -1.0]), f"{lo} {hi}"
    lo, hi = torque_bounds(np.array([10.0]), np.array([2.0]), 100.0, 1e-2)
    assert np.allclose([lo[0], hi[0]], [1.0, 3.0]), f"rate box {lo} {hi}"
