"""Torque limits, orientation error and the discrete-time bound on shipped gains."""

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

#: ω·h above this is rejected (ω: highest closed-loop frequency, h: control period).
#: The stage admittance enforces it (and the next) for its semi-implicit step only;
#: its "exact" (zero-order-hold) step is exact in free space at any period.
MAX_OMEGA_H = 0.3
#: d·h/I above this is rejected (explicit actuation; Drake integrates it explicitly).
MAX_DAMPING_H_OVER_I = 0.5


def orientation_error(R_WE: RotationMatrix, R_WD: RotationMatrix) -> np.ndarray:
    """Rotation vector taking the desired orientation D to the measured E, in W.

    Quaternion difference: q_err = q_WE ⊗ q_WD⁻¹ (shortest path, w ≥ 0);
    returns 2·vec(q_err), equal to θ·axis to second order.

    Returns:
        (3,) rad, expressed in W.
    """
    quat = (R_WE @ R_WD.inverse()).ToQuaternion()
    w, xyz = quat.w(), np.array([quat.x(), quat.y(), quat.z()])
    return 2.0 * xyz if w >= 0 else -2.0 * xyz


def pose_error(X_WE: RigidTransform, X_WD: RigidTransform) -> np.ndarray:
    """(6,) pose error of E from D in W, Drake order [rot (rad); p_WE − p_WD (m)]."""
    return np.concatenate(
        [
            orientation_error(X_WE.rotation(), X_WD.rotation()),
            X_WE.translation() - X_WD.translation(),
        ]
    )


#: Below this value of 1 + trace(R_err) = 4 w² (error angle above ~151°) the
#: fast path hands over to Drake's quaternion conversion.
_FAST_TRACE_MIN = 0.25


def pose_error_matrix(T_WE: np.ndarray, T_WD: np.ndarray) -> np.ndarray:
    """:func:`pose_error` from 4×4 homogeneous matrices, without Drake objects.

    Same quaternion-difference error: with R = R_WE R_WDᵀ and w = ½√(1 + tr R)
    ≥ 0, 2·vec(q) = [R₂₁ − R₁₂, R₀₂ − R₂₀, R₁₀ − R₀₁] / (2w). Small-matrix
    arithmetic runs on Python floats (cheaper than numpy on 3×3 data); near
    180° (1 + tr R < 0.25) it defers to Drake's conversion.

    Args:
        T_WE: (4, 4) pose of E in W (``RigidTransform.GetAsMatrix4()``).
        T_WD: (4, 4) desired pose of E in W.

    Returns:
        (6,) Drake order [rot (rad); p_WE − p_WD (m)], in W.
    """
    R = T_WE[:3, :3] @ T_WD[:3, :3].T
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = R.ravel().tolist()
    s = 1.0 + r0 + r4 + r8
    p = (T_WE[:3, 3] - T_WD[:3, 3]).tolist()
    if s < _FAST_TRACE_MIN:
        rot = orientation_error(RotationMatrix(T_WE[:3, :3]), RotationMatrix(T_WD[:3, :3])).tolist()
    else:
        k = 1.0 / math.sqrt(s)
        rot = [(r7 - r5) * k, (r2 - r6) * k, (r3 - r1) * k]
    return np.array(rot + p)


def torque_bounds(
    limit: np.ndarray, tau_prev: np.ndarray, rate_limit: float, period: float
) -> tuple[np.ndarray, np.ndarray]:
    """Box on the next torque from magnitude and rate limits.

    Args:
        limit: (n,) |u| bound, N·m (inf = none).
        tau_prev: (n,) previous command, N·m.
        rate_limit: |du/dt| bound, N·m/s (0 = none).
        period: control period, s.

    Returns:
        (lower, upper), each (n,), N·m; lower ≤ upper always.
    """
    lo, hi = -limit.copy(), limit.copy()
    if rate_limit > 0:
        step = rate_limit * period
        lo = np.maximum(lo, np.minimum(tau_prev - step, hi))
        hi = np.minimum(hi, np.maximum(tau_prev + step, lo))
    return lo, hi


def check_discrete_bound(
    name: str, M: np.ndarray, K_joint: np.ndarray, D_joint: np.ndarray, period: float
) -> dict:
    """Raise ValueError if joint-space gains violate ω·h ≪ 1 or d·h/I ≪ 1.

    ω² are the eigenvalues of M⁻¹K and d/I those of M⁻¹D (DESIGN.md: Drake
    treats actuation explicitly, so a controller with damping d on inertia I
    at step h diverges once d·h/I is large).

    Args:
        name: gain name for the message (e.g. "controller.impedance.stiffness").
        M: (n, n) mass matrix, kg·m².
        K_joint: (n, n) joint-space stiffness JᵀSJ (+ posture), N·m/rad.
        D_joint: (n, n) joint-space damping, N·m·s/rad.
        period: control period h, s.

    Returns:
        {"omega_h": max ω·h, "damping_h_over_inertia": max d·h/I}.
    """
    w2 = np.linalg.eigvals(np.linalg.solve(M, K_joint)).real
    d = np.linalg.eigvals(np.linalg.solve(M, D_joint)).real
    omega_h = float(np.sqrt(max(w2.max(), 0.0)) * period)
    dhi = float(max(d.max(), 0.0) * period)
    if omega_h > MAX_OMEGA_H:
        raise ValueError(
            f"{name} violates the discrete-time bound: ω·h = {omega_h:.3g} > {MAX_OMEGA_H} "
            f"at control period {period!r} s"
        )
    if dhi > MAX_DAMPING_H_OVER_I:
        raise ValueError(
            f"{name} damping violates the discrete-time bound: d·h/I = {dhi:.3g} > "
            f"{MAX_DAMPING_H_OVER_I} at control period {period!r} s"
        )
    return {"omega_h": omega_h, "damping_h_over_inertia": dhi}
