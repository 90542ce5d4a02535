"""Linear(ised) model of the contact-wrench EKF: x = [p; τ_ext] or [p; τ_ext; q].

Over one period h, with the known input u = τ + β(q, v) (N·m or N):

    p⁻ = p + h·(u + τ_ext),   τ_ext⁻ = τ_ext + w,   q⁻ = q + h·M(q)⁻¹·p⁻,

the last row only when the joint positions are measured (then nq = nv and
q̇ = v = M⁻¹·p). Measurements: z = M(q_m)·v_m (momentum from the measured
velocity) and, with positions, z_q = q_m. The q row is the only nonlinear
part: the mean uses M at the measured positions of the update (an input,
like u; Drake's discrete plant steps q_k = q_{k-1} + h·v_k); the
covariance and the gain use the Jacobian with M frozen at the start pose M₀
(a constant-gain EKF: F, H, Q, R are constant, so P settles to one P∞; the
neglected ∂(M⁻¹·p)/∂q·δq is ∝ |v|·h·δq, < 1e-8 of the kept terms at the
validation run's speeds).
"""

from collections.abc import Callable

import numpy as np
import scipy.linalg
from filterpy.kalman import ExtendedKalmanFilter


def model_matrices(
    nv: int, period: float, mass_inverse: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F, B, H of the filter.

    Args:
        nv: number of velocities.
        period: h, s.
        mass_inverse: (nv, nv) M₀⁻¹ for the position row, or None (no positions).

    Returns:
        F (n, n), B (n, nv), H (m, n) with n = 2nv (+ nv), m = nv (+ nv);
        state order [p; τ_ext; (q)], measurement order [p; (q)].
    """
    h, eye, zero = period, np.eye(nv), np.zeros((nv, nv))
    if mass_inverse is None:
        F = np.block([[eye, h * eye], [zero, eye]])
        B = np.vstack([h * eye, zero])
        return F, B, np.hstack([eye, zero])
    Mi = np.asarray(mass_inverse, dtype=float)
    F = np.block([[eye, h * eye, zero], [zero, eye, zero], [h * Mi, h * h * Mi, eye]])
    B = np.vstack([h * eye, zero, h * h * Mi])
    H = np.block([[eye, zero, zero], [zero, zero, eye]])
    return F, B, H


def steady_state_posterior(
    F: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> np.ndarray:
    """Steady-state posterior covariance of the Kalman filter (F, H, Q, R)."""
    prior = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
    gain = prior @ H.T @ np.linalg.inv(H @ prior @ H.T + R)
    posterior = (np.eye(F.shape[0]) - gain @ H) @ prior
    return 0.5 * (posterior + posterior.T)


class NonlinearPredictEkf(ExtendedKalmanFilter):
    """filterpy's EKF whose mean prediction is a given function x⁻ = f(x, u).

    filterpy documents overriding ``predict_x`` for a prediction that the
    Taylor expansion F does not give; the covariance still uses F.
    """

    def __init__(
        self, dim_x: int, dim_z: int, predict_mean: Callable[[np.ndarray, object], np.ndarray]
    ) -> None:
        super().__init__(dim_x=dim_x, dim_z=dim_z)
        self._predict_mean = predict_mean

    def predict_x(self, u=0) -> None:
        """x ← f(x, u) with x (n, 1); ``u`` is passed to f unchanged."""
        self.x = self._predict_mean(self.x.ravel(), u).reshape(-1, 1)
