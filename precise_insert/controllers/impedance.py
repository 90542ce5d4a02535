"""Cartesian impedance control of a torque-controlled arm (seed 002, eq 5).

    u = −Jᵀ (S e + D (V_WE − V_WE_desired) − F_E_W_desired) + N(q) τ₀ + C(q, v) v − τ_g(q)

with e = [orientation error by quaternion difference; p_WE − p_WE_desired] in
W (Drake order, rotation first), S, D 6×6 symmetric positive definite, τ₀ a
joint posture spring-damper and N = I − Jᵀ J̄ᵀ its dynamically consistent
null-space projector. τ_g is Drake's generalized gravity force (it appears on
the right of M v̇ + C v = τ_g + u), so −τ_g is eq 5's G(q). The paper writes
S·(a′ − P) inside −Jᵀ(…); the sign that makes a spring is e = P − a′, which
is what this module uses. Without a damping matrix, D comes from a damping
ratio ζ and the task-space inertia Λ(q) by modal design: with Sφ = ω²Λφ,
ΦᵀΛΦ = I, D = ΛΦ diag(2ζω) ΦᵀΛ, so each task-space mode has ratio ζ.
That D is kept in the Context (discrete state: [q at which it was computed;
D row-major]) and recomputed once the robot has moved more than
``gains.damping_refresh_tolerance`` (0: at every update).
"""

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder
from scipy.linalg import lapack

from precise_insert import checks
from precise_insert.configs.controllers import ImpedanceGains
from precise_insert.controllers._arm_base import ArmTorqueController
from precise_insert.controllers.arm_model import ArmTerms
from precise_insert.controllers.limits import check_discrete_bound, pose_error_matrix


def _exact_zeros(w2: np.ndarray) -> np.ndarray:
    """ω² with values below ``1e-12 · max ω²`` (rounding noise about 0) set to 0."""
    return np.where(w2 > 1e-12 * max(float(w2.max()), 0.0), w2, 0.0)


def modal_damping(S: np.ndarray, Lambda: np.ndarray, zeta: float) -> np.ndarray:
    """Damping giving every mode of Λ ẍ + D ẋ + S x = 0 the ratio ζ.

    The generalized symmetric eigenproblem S φ = ω² Λ φ (ΦᵀΛΦ = I) is solved
    by LAPACK ``dsygvd`` directly (what ``scipy.linalg.eigh(S, Λ)`` wraps,
    without its per-call checks); S may be singular: zero-stiffness axes get
    zero damping, and eigenvalues ω² below 1e-12·max ω² count as exact zeros
    (their rounding noise would otherwise enter D through the square root, at
    ~1e-7 relative).

    Args:
        S: (k, k) symmetric positive semi-definite stiffness.
        Lambda: (k, k) SPD inertia.
        zeta: damping ratio ≥ 0.

    Returns:
        (k, k) symmetric PSD damping D = ΛΦ diag(2ζω) ΦᵀΛ.

    Raises:
        ValueError: Λ is not positive definite.
    """
    w2, Phi, info = lapack.dsygvd(S, Lambda)
    if info != 0:
        raise ValueError(f"task-space inertia must be positive definite, got {Lambda!r}")
    LP = Lambda @ Phi
    D = (LP * (2.0 * zeta * np.sqrt(_exact_zeros(w2)))) @ LP.T
    return 0.5 * (D + D.T)


class CartesianImpedanceController(ArmTorqueController):
    """Cartesian impedance controller with posture, limits and OSQP allocation.

    .. pydrake_system::

        name: CartesianImpedanceController
        input_ports:
        - robot_state_measured
        - X_WE_desired
        - V_WE_desired (optional)
        - F_E_W_desired (optional)
        output_ports:
        - arm_torque_commanded
        - torque_saturated

    Ports: ``robot_state_measured`` (2n: q rad, v rad/s of the robot
    instance); ``X_WE_desired`` (abstract RigidTransform, pose of E in W);
    ``V_WE_desired`` (6, spatial velocity of E in W, Drake order [ω; v],
    zero when unconnected); ``F_E_W_desired`` (6, feed-forward spatial force
    the robot applies to E at Eo, expressed in W, Drake order [τ; f], N·m and
    N, zero when unconnected); ``arm_torque_commanded`` (n, N·m, one per robot
    velocity, held over each control period); ``torque_saturated`` (1: 1.0
    when a torque or rate limit was active at the last update).

    Dynamics come from the ``plant`` passed in (give the station's plant, so
    the welded part is included), evaluated on a private context.

    Args:
        plant: finalized plant with the robot.
        frame_E: controlled frame.
        gains: ImpedanceGains.
        control_period: s.
        model_instance: robot instance (None: the whole plant).
        q_posture: (n,) null-space posture, rad (None: plant default).

    Raises:
        ValueError: S or D not SPD, ζ < 0, limits mis-sized, or gains that
            violate ω·h ≪ 1 / d·h/I ≪ 1 at the plant's default configuration.
    """

    _GAINS_TYPE = ImpedanceGains

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        frame_E: Frame,
        gains: ImpedanceGains,
        control_period: float,
        model_instance: ModelInstanceIndex | None = None,
        q_posture: np.ndarray | None = None,
        prefix: str = "controller.impedance",
    ) -> None:
        super().__init__(
            plant=plant,
            frame_E=frame_E,
            model_instance=model_instance,
            control_period=control_period,
            gains=gains,
            q_posture=q_posture,
            prefix=prefix,
        )
        self.set_name("cartesian_impedance_controller")
        self._S = checks.spd_matrix(f"{prefix}.stiffness", gains.stiffness, 6)
        self._D = (
            checks.spd_matrix(f"{prefix}.damping", gains.damping, 6) if len(gains.damping) else None
        )
        self._F_ff_port = self.DeclareVectorInputPort("F_E_W_desired", 6)
        if self._D is None:
            self._declare_damping_cache()
        terms = self.arm_model.terms(self.arm_model.default_positions(), np.zeros(self.num_joints))
        self.discrete_bound = self.check_gains(terms)

    def damping_matrix(self, terms: ArmTerms) -> np.ndarray:
        """(6, 6) task damping D at the state of ``terms``, Drake order."""
        if self._D is not None:
            return self._D
        return modal_damping(self._S, terms.Lambda, self._gains.damping_ratio)

    def check_gains(self, terms: ArmTerms) -> dict:
        """Discrete-time bound of the joint-space gains at ``terms``' state."""
        g, J, n = self._gains, terms.J, self.num_joints
        K = J.T @ self._S @ J + g.nullspace_stiffness * np.eye(n)
        D = J.T @ self.damping_matrix(terms) @ J + g.nullspace_damping * np.eye(n)
        return check_discrete_bound(f"{self._prefix}.stiffness", terms.M, K, D, self._h)

    def task_wrench(self, context, terms: ArmTerms) -> np.ndarray:
        """(6,) spatial force on E at Eo in W, Drake order, from the impedance law, N·m / N."""
        T_WD = self._X_des_port.Eval(context).GetAsMatrix4()
        e = pose_error_matrix(terms.T_WE, T_WD)
        D = (
            self._D
            if self._D is not None
            else self._cached_damping(context, terms, self.damping_matrix)
        )
        V = terms.V_WE
        if self._V_des_port.HasValue(context):
            V = V - self._V_des_port.Eval(context)
        F = -(self._S @ e) - D @ V
        if self._F_ff_port.HasValue(context):
            F = F + self._F_ff_port.Eval(context)
        return F

    def _task_torque(self, context, terms, q, v) -> np.ndarray:
        return terms.J.T @ self.task_wrench(context, terms)


def add_cartesian_impedance_controller(
    *,
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    frame_E: Frame,
    gains: ImpedanceGains,
    control_period: float,
    model_instance: ModelInstanceIndex | None = None,
    q_posture: np.ndarray | None = None,
) -> CartesianImpedanceController:
    """Add a :class:`CartesianImpedanceController` to ``builder`` (ports unconnected).

    Returns:
        The controller; connect ``robot_state_measured``, ``X_WE_desired`` and
        ``arm_torque_commanded`` to the station.
    """
    return builder.AddSystem(
        CartesianImpedanceController(
            plant=plant,
            frame_E=frame_E,
            gains=gains,
            control_period=control_period,
            model_instance=model_instance,
            q_posture=q_posture,
        )
    )
