"""Reference (slow, straightforward) forms of the controllers' per-update computations.

These are the first implementations, written with numpy.linalg / scipy.linalg
and Drake objects, kept to cross-check the fast paths of
``precise_insert.controllers`` (Cholesky/LAPACK, cached damping, Python-float
pose error) to 1e-9.
"""

import numpy as np
import scipy.linalg
from pydrake.multibody.tree import JacobianWrtVariable

from precise_insert.controllers.hybrid import clamp_tilt
from precise_insert.controllers.limits import pose_error


def block(R: np.ndarray) -> np.ndarray:
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    return out


def reference_terms(plant, frame_E, instance, q, v) -> dict:
    """J, M, Cv, τ_g, Λ, J̄ of the robot by np.linalg.solve / inv (whole-plant DOFs sliced)."""
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, instance, q)
    plant.SetVelocities(ctx, instance, v)
    world = plant.world_frame()
    idx = np.asarray(
        plant.GetVelocitiesFromArray(instance, np.arange(plant.num_velocities())), dtype=int
    )
    J = plant.CalcJacobianSpatialVelocity(
        ctx, JacobianWrtVariable.kV, frame_E, np.zeros(3), world, world
    )[:, idx]
    M = plant.CalcMassMatrix(ctx)[np.ix_(idx, idx)]
    Minv_Jt = np.linalg.solve(M, J.T)
    Lambda = np.linalg.inv(J @ Minv_Jt)
    Lambda = 0.5 * (Lambda + Lambda.T)
    return {
        "X_WE": plant.CalcRelativeTransform(ctx, world, frame_E),
        "J": J,
        "V_WE": J @ v,
        "M": M,
        "Cv": plant.CalcBiasTerm(ctx)[idx],
        "tau_g": plant.CalcGravityGeneralizedForces(ctx)[idx],
        "Lambda": Lambda,
        "J_bar": Minv_Jt @ Lambda,
    }


def reference_modal_damping(S: np.ndarray, Lambda: np.ndarray, zeta: float) -> np.ndarray:
    """D = ΛΦ diag(2ζω) ΦᵀΛ with scipy.linalg.eigh(S, Λ)."""
    w2, Phi = scipy.linalg.eigh(S, Lambda)
    w2 = np.where(w2 > 1e-12 * max(w2.max(), 0.0), w2, 0.0)  # zero-stiffness modes: exactly 0
    D = Lambda @ Phi @ np.diag(2.0 * zeta * np.sqrt(w2)) @ Phi.T @ Lambda
    return 0.5 * (D + D.T)


def _posture(t, gains, q, v, q_posture) -> np.ndarray:
    tau0 = -gains.nullspace_stiffness * (q - q_posture) - gains.nullspace_damping * v
    n = len(q)
    return (np.eye(n) - t["J"].T @ t["J_bar"].T) @ tau0


def reference_impedance_torque(t, gains, q, v, q_posture, X_des, V_des) -> np.ndarray:
    """Unconstrained u of seed 002 eq 5 (no limits), N·m."""
    S = np.asarray(gains.stiffness, dtype=float)
    D = reference_modal_damping(S, t["Lambda"], gains.damping_ratio)
    F = -S @ pose_error(t["X_WE"], X_des) - D @ (t["V_WE"] - V_des)
    return t["J"].T @ F + _posture(t, gains, q, v, q_posture) + t["Cv"] - t["tau_g"]


def reference_hybrid_torque(t, gains, q, v, q_posture, X_des, F_meas, xi) -> np.ndarray:
    """Unconstrained u of the hybrid law (no feed-forward, V_des = 0), N·m."""
    sel = np.asarray(gains.force_selection, dtype=float)
    K = np.diag(np.asarray(gains.stiffness, dtype=float) * (1.0 - sel))
    f_ref = np.zeros(6)
    f_ref[5] = gains.force_reference
    f_ref *= sel
    R_WE = t["X_WE"].rotation()
    R_EW = block(R_WE.matrix().T)
    Lambda_E = R_EW @ t["Lambda"] @ R_EW.T
    D_E = reference_modal_damping(K, Lambda_E, gains.damping_ratio) + np.diag(
        sel * gains.force_damping
    )
    X_D = clamp_tilt(X_des, gains.tilt_limit)
    e_E = R_EW @ pose_error(t["X_WE"], X_D)
    V_E = R_EW @ t["V_WE"]
    imp = (-K @ e_E - D_E @ V_E) * (1.0 - sel)
    f_app = -(R_EW @ F_meas) * sel
    e_f = (f_ref - f_app) * sel
    f_unsat = (f_ref + gains.force_kp * e_f + xi - gains.force_damping * V_E) * sel
    f_sat = np.clip(f_unsat, -gains.force_limit, gains.force_limit)
    F_W = block(R_WE.matrix()) @ (imp + f_sat)
    return t["J"].T @ F_W + _posture(t, gains, q, v, q_posture) + t["Cv"] - t["tau_g"]
