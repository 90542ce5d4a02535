"""Cartesian impedance realised on the arm's implicit joint PD actuators.

The torque-level law (seed 002 eq 5, :mod:`.impedance`) is integrated
explicitly by Drake's discrete solver: its damping bounds the plant step
(d·h/I ≪ 1) and it must run at every plant step. Drake's own manipulation
stations instead drive an arm through the plant's joint PD actuators
(``PdControllerGains``), which SAP integrates *implicitly*, with targets from a
slower loop. This controller does the same for a Cartesian impedance with
stiffness S and damping D (Drake order [rot; trans]):

- joint stiffness K = Jᵀ S J + k₀ I and damping B = Jᵀ D J + d₀ I (k₀, d₀:
  the null-space posture gains); PdControllerGains are one scalar pair per
  actuator, so the actuators carry their diagonals K_ii, B_ii, evaluated once
  at the arm's start configuration q₀ (D from ``damping_ratio`` and Λ(q₀)
  when ``gains.damping`` is empty);
- targets by differential inverse kinematics, refreshed every control period
  from the measured q: q_d = q − J⁺ e + (I − J⁺ J)(q_posture − q), with e the
  pose error of E from the desired pose (:func:`.limits.pose_error_matrix`)
  and J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹ (damped least squares, λ = ``IK_DAMPING``);
  v_d = J⁺ V_WE_desired;
- feed-forward u_ff = τ_spring + diag K(q₀) (q − q_d) − τ_g + C v + Jᵀ
  F_E_W_desired, with τ_spring = −Jᵀ S e + N(−k₀ (q − q_posture)) eq 5's
  spring and posture torque (N the dynamically consistent null-space
  projector), held over the period.

At an update instant the actuators then apply exactly eq 5's spring, posture
and gravity/Coriolis torques, plus the implicit damping −diag B (v − v_d);
between updates the diagonal stiffness and damping react to motion
implicitly (the spring's change over a period is diag K(q₀) δq instead of
J(q)ᵀ S J(q) δq), which is what lets the plant step and the control period
grow. What differs from eq 5: the damping is the diagonal of B at q₀ (its
off-diagonal coupling would be an explicit damping term again, the one the
discrete bound forbids), the off-diagonal stiffness K − diag K acts only
through the held feed-forward (checked against ω·h ≪ 1), and there are no
torque-rate limits or QP allocation (the plant clips each actuator at its
effort limit).
BENCHMARKS.md ("Arm: joint PD mode") measures both modes on the same episodes.

.. pydrake_system::

    name: JointPdImpedanceController
    input_ports:
    - robot_state_measured
    - X_WE_desired
    - V_WE_desired
    - F_E_W_desired
    output_ports:
    - arm_desired_state
    - arm_torque_commanded

``robot_state_measured`` (2n: q rad, v rad/s); ``X_WE_desired`` (abstract
RigidTransform); ``V_WE_desired`` (6, Drake order [ω; v], rad/s, m/s; zero
when unconnected); ``F_E_W_desired`` (6, [τ; f], N·m, N, zero when
unconnected). ``arm_desired_state`` (2n: q_d rad, v_d rad/s) goes to the
plant's desired-state input of the robot; ``arm_torque_commanded`` (n, N·m) is
the feed-forward u_ff on the actuation input. Both are discrete state (a
zero-order hold, one control period of latency, like the torque controllers).
"""

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex, PdControllerGains
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from precise_insert.checks import spd_matrix as check_spd
from precise_insert.configs.controllers import ImpedanceGains
from precise_insert.controllers.arm_model import ArmModel, ArmTerms
from precise_insert.controllers.impedance import modal_damping
from precise_insert.controllers.limits import check_discrete_bound, pose_error_matrix

#: λ of the damped least-squares inverse J⁺ = Jᵀ(J Jᵀ + λ² I)⁻¹ (units of J: m, 1).
IK_DAMPING = 1e-3


def joint_gains(terms: ArmTerms, gains: ImpedanceGains) -> tuple[np.ndarray, np.ndarray]:
    """Joint stiffness and damping matrices of a Cartesian impedance at ``terms``' state.

    Args:
        terms: the arm's dynamics terms (J (6, n), Λ (6, 6)).
        gains: S, D (or ζ) and the posture gains k₀, d₀.

    Returns:
        (K, B): (n, n) each, K = Jᵀ S J + k₀ I in N·m/rad, B = Jᵀ D J + d₀ I in
        N·m·s/rad.
    """
    S = np.asarray(gains.stiffness, dtype=float)
    D = (
        np.asarray(gains.damping, dtype=float)
        if len(gains.damping)
        else modal_damping(S, terms.Lambda, gains.damping_ratio)
    )
    J, eye = terms.J, np.eye(terms.J.shape[1])
    return (
        J.T @ S @ J + gains.nullspace_stiffness * eye,
        J.T @ D @ J + gains.nullspace_damping * eye,
    )


class JointPdImpedanceController(LeafSystem):
    """Cartesian impedance as implicit joint PD targets + feed-forward (module docstring).

    Args:
        plant: finalized plant holding the robot (its actuators get the gains
            from :meth:`set_actuator_gains`).
        frame_E: controlled frame.
        gains: ImpedanceGains (S, D or ζ, posture gains); the torque-rate
            limit and allocation fields do not apply here.
        control_period: target refresh period, s, > 0.
        model_instance: the robot instance (its velocities are the actuated ones).
        q_posture: (n,) null-space posture, rad; None = the plant's default
            positions, which are also q₀ for the actuator gains.

    Raises:
        ValueError: bad gains, a non-positive period, or a coupling stiffness
            (K − diag K) that violates ω·h ≪ 1 at q₀ and ``control_period``.
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        frame_E: Frame,
        gains: ImpedanceGains,
        control_period: float,
        model_instance: ModelInstanceIndex,
        q_posture: np.ndarray | None = None,
        prefix: str = "controller.impedance",
    ) -> None:
        super().__init__()
        if not isinstance(gains, ImpedanceGains):
            raise TypeError(f"gains must be ImpedanceGains, got {type(gains).__name__}")
        gains.validate(prefix)
        if not (isinstance(control_period, (int, float)) and 0 < control_period < math.inf):
            raise ValueError(f"control_period must be > 0 s, got {control_period!r}")
        self.set_name("joint_pd_impedance_controller")
        self._arm = ArmModel(plant, frame_E, model_instance)
        self._gains, self._h, self._prefix = gains, float(control_period), prefix
        self._S = check_spd(f"{prefix}.stiffness", gains.stiffness, 6)
        n = self._n = self._arm.nv
        q0 = self._arm.default_positions()
        self._q_posture = q0 if q_posture is None else np.asarray(q_posture, dtype=float).copy()
        if self._q_posture.shape != (n,) or not np.all(np.isfinite(self._q_posture)):
            raise ValueError(f"q_posture must be {n} finite values, got {q_posture!r}")
        terms0 = self._arm.terms(q0, np.zeros(n))
        K0, B0 = joint_gains(terms0, gains)
        self.kp, self.kd = np.diag(K0).copy(), np.diag(B0).copy()
        coupling = K0 - np.diag(self.kp)
        self.discrete_bound = check_discrete_bound(
            f"{prefix}.stiffness (joint coupling)", terms0.M, coupling, np.zeros((n, n)), self._h
        )
        self._state_port = self.DeclareVectorInputPort("robot_state_measured", 2 * n)
        self._X_des_port = self.DeclareAbstractInputPort(
            "X_WE_desired", AbstractValue.Make(RigidTransform())
        )
        self._V_des_port = self.DeclareVectorInputPort("V_WE_desired", 6)
        self._F_ff_port = self.DeclareVectorInputPort("F_E_W_desired", 6)
        x_d0 = np.concatenate([q0, np.zeros(n)])
        self._xd_index = self.DeclareDiscreteState(BasicVector(x_d0))
        self._u_index = self.DeclareDiscreteState(BasicVector(-terms0.tau_g))
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self._update)
        self.DeclareStateOutputPort("arm_desired_state", self._xd_index)
        self.DeclareStateOutputPort("arm_torque_commanded", self._u_index)

    @property
    def arm_model(self) -> ArmModel:
        """The dynamics model evaluated at every update."""
        return self._arm

    def set_actuator_gains(self) -> None:
        """Give the robot's actuators PdControllerGains(kp_i, kd_i).

        Sets the plant's model values (contexts made afterwards start with
        them); call before building the Simulator.
        """
        plant = self._arm.plant
        robot_v = list(
            plant.GetVelocitiesFromArray(self._arm.instance, np.arange(plant.num_velocities()))
        )
        for index in plant.GetJointActuatorIndices(self._arm.instance):
            actuator = plant.get_joint_actuator(index)
            i = robot_v.index(actuator.joint().velocity_start())
            actuator.set_controller_gains(PdControllerGains(p=self.kp[i], d=self.kd[i]))

    def targets(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(x_d (2n,) = [q_d rad; v_d rad/s], u_ff (n,) N·m) from the inputs in ``context``."""
        x = self._state_port.Eval(context)
        if not np.isfinite(x).all():  # Drake would abort the process on a NaN state
            raise RuntimeError(f"{self._prefix}: robot_state_measured is not finite: {x!r}")
        n = self._n
        q = x[:n]
        terms = self._arm.terms_from_state(x)
        e = pose_error_matrix(terms.T_WE, self._X_des_port.Eval(context).GetAsMatrix4())
        J = terms.J
        J_pinv = J.T @ np.linalg.solve(J @ J.T + IK_DAMPING**2 * np.eye(6), np.eye(6))
        dq_null = self._q_posture - q
        q_d = q - J_pinv @ e + dq_null - J_pinv @ (J @ dq_null)
        v_d = np.zeros(n)
        if self._V_des_port.HasValue(context):
            v_d = J_pinv @ self._V_des_port.Eval(context)
        spring = -(J.T @ (self._S @ e)) + terms.project_nullspace(
            -self._gains.nullspace_stiffness * (q - self._q_posture)
        )
        u_ff = spring + self.kp * (q - q_d) + terms.Cv - terms.tau_g
        if self._F_ff_port.HasValue(context):
            u_ff = u_ff + J.T @ self._F_ff_port.Eval(context)
        x_d = np.concatenate([q_d, v_d])
        if not (np.isfinite(x_d).all() and np.isfinite(u_ff).all()):
            raise RuntimeError(f"{self._prefix}: non-finite joint targets at q={q!r}")
        return x_d, u_ff

    def _update(self, context, discrete_state) -> None:
        x_d, u_ff = self.targets(context)
        discrete_state.get_mutable_vector(self._xd_index).SetFromVector(x_d)
        discrete_state.get_mutable_vector(self._u_index).SetFromVector(u_ff)


def add_joint_pd_impedance_controller(
    *,
    builder: DiagramBuilder,
    plant: MultibodyPlant,
    frame_E: Frame,
    gains: ImpedanceGains,
    control_period: float,
    model_instance: ModelInstanceIndex,
    q_posture: np.ndarray | None = None,
) -> JointPdImpedanceController:
    """Add a :class:`JointPdImpedanceController`, set the actuator gains, connect q_d.

    Connects ``arm_desired_state`` to the plant's desired-state input of
    ``model_instance`` and gives its actuators the controller's gains; the
    caller connects ``robot_state_measured``, ``arm_torque_commanded`` and the
    targets, as for :func:`.impedance.add_cartesian_impedance_controller`.
    """
    ctrl = builder.AddSystem(
        JointPdImpedanceController(
            plant=plant,
            frame_E=frame_E,
            gains=gains,
            control_period=control_period,
            model_instance=model_instance,
            q_posture=q_posture,
        )
    )
    ctrl.set_actuator_gains()
    builder.Connect(
        ctrl.GetOutputPort("arm_desired_state"), plant.get_desired_state_input_port(model_instance)
    )
    return ctrl
