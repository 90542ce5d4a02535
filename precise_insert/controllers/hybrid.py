"""Hybrid task-space force/impedance control (seed 004 §IV-A), tool frame E.

In E (Drake order [rot; trans]), with S_f the diagonal force selection:

    F_E = (I − S_f)(−K e_E − D V_E) + S_f f_cmd + clip(F_E_E_desired)
    f_cmd = sat(f_ref + k_p (f_ref − f_app) + k_i ξ − d_f v_E)     (force axes)
    u = Jᵀ blockdiag(R_WE, R_WE) F_E + N τ₀ + C v − τ_g

f_app = −(contact force on E) is the force the tool exerts on its
environment, from the ``F_E_W_measured`` input (the true, sensed or
estimated contact wrench). Anti-windup: the integral action k_i ξ is clamped
to ±``integrator_limit`` N, back-calculated when the force saturates, and
bled to zero (rate ``back_calculation``) while out of contact (|f_app| below
``contact_threshold``), so losing contact does not wind the integrator up.
The tilt limit clamps the desired orientation to a cone of half-angle
``tilt_limit`` about world +z and drops feed-forward torques that would tilt
the tool further once it is at the limit. The modal damping of the
impedance axes is cached in the Context as in :mod:`.impedance`.
"""

import math

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from precise_insert.configs.controllers import HybridGains
from precise_insert.controllers._arm_base import ArmTorqueController
from precise_insert.controllers.impedance import modal_damping
from precise_insert.controllers.limits import check_discrete_bound, pose_error_matrix

CONTACT_THRESHOLD = 0.5  # N; |f_app| below this counts as "no contact"


def _block(R: np.ndarray) -> np.ndarray:
    out = np.zeros((6, 6))
    out[:3, :3] = R
    out[3:, 3:] = R
    return out


def _to_E(a_W: np.ndarray, R_WE: np.ndarray) -> np.ndarray:
    """(6,) spatial vector re-expressed from W in E: blockdiag(R_EW, R_EW) a_W."""
    return (a_W.reshape(2, 3) @ R_WE).ravel()


def _to_W(a_E: np.ndarray, R_WE: np.ndarray) -> np.ndarray:
    """(6,) spatial vector re-expressed from E in W: blockdiag(R_WE, R_WE) a_E."""
    return (a_E.reshape(2, 3) @ R_WE.T).ravel()


def tilt_angle(R_WE: RotationMatrix) -> float:
    """Angle between E's z axis and world +z, rad."""
    return float(np.arccos(np.clip(R_WE.matrix()[2, 2], -1.0, 1.0)))


def clamp_tilt(X_WD: RigidTransform, limit: float) -> RigidTransform:
    """Rotate the desired pose back onto the tilt cone if it lies outside, keeping p."""
    R = X_WD.rotation()
    tilt = tilt_angle(R)
    if tilt <= limit:
        return X_WD
    z = R.matrix()[:, 2]
    axis = np.cross(z, [0.0, 0.0, 1.0])
    norm = np.linalg.norm(axis)
    axis = np.array([1.0, 0.0, 0.0]) if norm < 1e-12 else axis / norm
    back = RotationMatrix(AngleAxis(tilt - limit, axis))
    return RigidTransform(back @ R, X_WD.translation())


class HybridForceImpedanceController(ArmTorqueController):
    """Hybrid force/impedance controller with PI force loop and anti-windup.

    .. pydrake_system::

        name: HybridForceImpedanceController
        input_ports:
        - robot_state_measured
        - X_WE_desired
        - F_E_W_measured
        - V_WE_desired (optional)
        - F_E_E_desired (optional)
        output_ports:
        - arm_torque_commanded
        - torque_saturated
        - force_integral_estimated

    Ports: as :class:`CartesianImpedanceController`, plus ``F_E_W_measured``
    (6: contact spatial force on E about Eo, expressed in W, Drake order
    [τ; f], N·m and N; connect the station's ``F_E_W_true``, a sensor model
    or the EKF's ``F_E_W_estimated``), ``F_E_E_desired`` (6: feed-forward
    wrench the robot applies to E, expressed in E, Drake order; torques are
    clipped to ±``residual_torque_limit``; seed 004's residual [τx, τy]) and
    ``force_integral_estimated`` (6: the integral action k_i ξ per E axis, N).

    Args: as :class:`CartesianImpedanceController` with ``gains: HybridGains``.
    """

    _GAINS_TYPE = HybridGains

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        frame_E: Frame,
        gains: HybridGains,
        control_period: float,
        model_instance: ModelInstanceIndex | None = None,
        q_posture: np.ndarray | None = None,
        prefix: str = "controller.hybrid",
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
        self.set_name("hybrid_force_impedance_controller")
        self._sel = np.asarray(gains.force_selection, dtype=float)
        self._K = np.diag(np.asarray(gains.stiffness, dtype=float) * (1.0 - self._sel))
        self._f_ref = np.zeros(6)
        self._f_ref[5] = gains.force_reference
        self._f_ref *= self._sel
        self._F_port = self.DeclareVectorInputPort("F_E_W_measured", 6)
        self._ff_port = self.DeclareVectorInputPort("F_E_E_desired", 6)
        self._xi_index = self.DeclareDiscreteState(6)
        self.DeclareStateOutputPort("force_integral_estimated", self._xi_index)
        self._declare_damping_cache()
        self._free = 1.0 - self._sel
        self._cos_tilt_limit = math.cos(gains.tilt_limit)
        terms = self.arm_model.terms(self.arm_model.default_positions(), np.zeros(self.num_joints))
        self.discrete_bound = self._check_gains(terms)

    @property
    def force_integral_index(self):
        """Discrete state group of the integral action k_i·ξ per E axis (6,), N."""
        return self._xi_index

    def set_force_integral(self, context, integral) -> None:
        """Set the integral action k_i·ξ (6 values, N, Drake order in E) in ``context``."""
        value = np.asarray(integral, dtype=float)
        if value.shape != (6,) or not np.isfinite(value).all():
            raise ValueError(f"force integral must be 6 finite values in N, got {integral!r}")
        context.SetDiscreteState(self._xi_index, value)

    def _modal_damping_E(self, terms) -> np.ndarray:
        """(6, 6) modal damping of the impedance axes in E, from Λ_E = R_b Λ R_bᵀ."""
        Rb = _block(terms.T_WE[:3, :3].T)
        Lambda_E = Rb @ terms.Lambda @ Rb.T
        return modal_damping(self._K, Lambda_E, self._gains.damping_ratio)

    def _damping_E(self, terms) -> np.ndarray:
        return self._modal_damping_E(terms) + np.diag(self._sel * self._gains.force_damping)

    def _check_gains(self, terms) -> dict:
        g, J, n = self._gains, terms.J, self.num_joints
        Rb = _block(terms.X_WE.rotation().matrix())
        # Force axes act like a stiffness k_p·k_env on contact; the impedance axes are K.
        K = J.T @ Rb @ self._K @ Rb.T @ J + g.nullspace_stiffness * np.eye(n)
        D = J.T @ Rb @ self._damping_E(terms) @ Rb.T @ J + g.nullspace_damping * np.eye(n)
        return check_discrete_bound(f"{self._prefix}.stiffness", terms.M, K, D, self._h)

    def _force_terms(self, context, terms):
        """(f_unsat, f_sat, e_f, in_contact) on the force axes, N, in E.

        Computed once per update and kept in ``terms.extras``.
        """
        cached = terms.extras.get("force")
        if cached is not None:
            return cached
        g, sel, R = self._gains, self._sel, terms.T_WE[:3, :3]
        f_app = -_to_E(self._F_port.Eval(context), R) * sel
        e_f = (self._f_ref - f_app) * sel
        V_E = _to_E(terms.V_WE, R)
        integral = context.get_discrete_state(self._xi_index).get_value()
        f_unsat = (self._f_ref + g.force_kp * e_f + integral - g.force_damping * V_E) * sel
        f_sat = np.clip(f_unsat, -g.force_limit, g.force_limit)
        in_contact = bool((np.abs(f_app) > CONTACT_THRESHOLD).any())
        terms.extras["force"] = out = (f_unsat, f_sat, e_f, in_contact)
        return out

    def _desired_T_WD(self, context) -> np.ndarray:
        X_des = self._X_des_port.Eval(context)
        T = X_des.GetAsMatrix4()
        if T[2, 2] >= self._cos_tilt_limit:  # tilt = arccos(R_zz) within the limit
            return T
        return clamp_tilt(X_des, self._gains.tilt_limit).GetAsMatrix4()

    def task_wrench_E(self, context, terms) -> np.ndarray:
        """(6,) wrench the robot applies on E, expressed in E, Drake order, N·m / N."""
        g, R = self._gains, terms.T_WE[:3, :3]
        e_E = _to_E(pose_error_matrix(terms.T_WE, self._desired_T_WD(context)), R)
        V = terms.V_WE
        if self._V_des_port.HasValue(context):
            V = V - self._V_des_port.Eval(context)
        V_E = _to_E(V, R)
        # The force-damping diagonal of _damping_E only acts on force axes, masked here.
        D = self._cached_damping(context, terms, self._modal_damping_E)
        F = (-(self._K @ e_E) - D @ V_E) * self._free + self._force_terms(context, terms)[1]
        if self._ff_port.HasValue(context):
            ff = np.array(self._ff_port.Eval(context), dtype=float)
            ff[:3] = np.clip(ff[:3], -g.residual_torque_limit, g.residual_torque_limit)
            if R[2, 2] <= self._cos_tilt_limit:  # at or beyond the tilt limit
                ff[:3] = self._drop_tilting_torque(R, ff[:3])
            F = F + ff
        return F

    @staticmethod
    def _drop_tilting_torque(R_WE, tau_E: np.ndarray) -> np.ndarray:
        R = R_WE.matrix() if isinstance(R_WE, RotationMatrix) else np.asarray(R_WE)
        z = R[:, 2]
        axis_W = np.cross([0.0, 0.0, 1.0], z)  # rotating about it increases the tilt
        norm = np.linalg.norm(axis_W)
        if norm < 1e-12:
            return tau_E
        axis_E = R.T @ (axis_W / norm)
        along = float(tau_E @ axis_E)
        return tau_E - max(along, 0.0) * axis_E

    def _task_torque(self, context, terms, q, v) -> np.ndarray:
        return terms.J.T @ _to_W(self.task_wrench_E(context, terms), terms.T_WE[:3, :3])

    def _extra_update(self, context, discrete_state, terms, q, v, saturated) -> None:
        g, h = self._gains, self._h
        integral = context.get_discrete_state(self._xi_index).get_value()
        f_unsat, f_sat, e_f, in_contact = self._force_terms(context, terms)
        if in_contact:
            step = g.force_ki * e_f + g.back_calculation * (f_sat - f_unsat)
        else:
            step = -g.back_calculation * integral
        new = np.clip(integral + h * step * self._sel, -g.integrator_limit, g.integrator_limit)
        discrete_state.get_mutable_vector(self._xi_index).SetFromVector(new)


def add_hybrid_force_impedance_controller(
    *,
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    frame_E: Frame,
    gains: HybridGains,
    control_period: float,
    model_instance: ModelInstanceIndex | None = None,
    q_posture: np.ndarray | None = None,
) -> HybridForceImpedanceController:
    """Add a :class:`HybridForceImpedanceController` to ``builder`` (ports unconnected)."""
    return builder.AddSystem(
        HybridForceImpedanceController(
            plant=plant,
            frame_E=frame_E,
            gains=gains,
            control_period=control_period,
            model_instance=model_instance,
            q_posture=q_posture,
        )
    )
