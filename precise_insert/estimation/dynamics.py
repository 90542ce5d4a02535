"""Rigid-body terms of a MultibodyPlant that the contact observers need.

The generalised momentum p = M(q)·v of a plant with joint damping D obeys

    ṗ = τ + τ_g(q) + Ṁ(q, v)·v − C(q, v)·v − D·v + τ_ext,

where τ is the actuation, τ_g the gravity generalised force (Drake's sign:
on the right-hand side), C·v Drake's bias term and τ_ext the external joint
torque (contact). Ṁ·v − C·v equals Cᵀ·v for the Christoffel C. Ṁ is a
central difference of M(q) along q̇ (see :meth:`RigidBodyTerms.evaluate`),
checked against forward-mode automatic differentiation in the tests.
"""

import numpy as np
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable, ModelInstanceIndex

from precise_insert.estimation._common import check_covariance

#: Step in q (rad or m) of the central difference that gives Ṁ.
MDOT_STEP = 1e-5


class RigidBodyTerms:
    """Evaluates M, the momentum drift term β and the Jacobian of frame E.

    Owns two scratch plant contexts (double and AutoDiffXd); they are
    overwritten on every call and carry no state between calls.
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        frame_E: Frame,
        robot_instance: ModelInstanceIndex | None = None,
        pinv_damping: float = 1e-3,
    ) -> None:
        """Bind to a finalized plant.

        Args:
            plant: any finalized MultibodyPlant (double).
            frame_E: the frame at which the wrench is reported (frame of plant).
            robot_instance: if given, the observer's q, v are this instance's
                only and the other bodies stay at their default positions;
                otherwise all of the plant's positions and velocities.
            pinv_damping: λ of the damped pseudo-inverse (see wrench_map).
        """
        if not isinstance(plant, MultibodyPlant):
            raise TypeError(f"plant must be a MultibodyPlant, got {type(plant).__name__}")
        if not plant.is_finalized():
            raise ValueError("plant must be finalized before building an observer")
        if not isinstance(frame_E, Frame):
            raise TypeError(f"frame_E must be a pydrake Frame, got {type(frame_E).__name__}")
        if not _same_plant(frame_E, plant):
            raise ValueError(f"frame_E {frame_E.name()!r} does not belong to plant")
        if pinv_damping < 0 or not np.isfinite(pinv_damping):
            raise ValueError(f"pinv_damping must be >= 0, got {pinv_damping!r}")
        self.plant = plant
        self.frame_E = frame_E
        self.instance = robot_instance
        self.lambda_sq = float(pinv_damping) ** 2
        self._context = plant.CreateDefaultContext()
        self._plant_ad = plant.ToAutoDiffXd()
        self._context_ad = self._plant_ad.CreateDefaultContext()
        all_v = np.arange(plant.num_velocities(), dtype=float)
        all_q = np.arange(plant.num_positions(), dtype=float)
        if robot_instance is None:
            self.v_index = all_v.astype(int)
            self.q_index = all_q.astype(int)
        else:
            self.v_index = plant.GetVelocitiesFromArray(robot_instance, all_v).astype(int)
            self.q_index = plant.GetPositionsFromArray(robot_instance, all_q).astype(int)
        self.nq = len(self.q_index)
        self.nv = len(self.v_index)
        if self.nv == 0:
            raise ValueError("the observed plant/instance has no velocities")
        self._damping = self._joint_damping()
        self._q_default = plant.GetPositions(self._context).copy()
        self._origin = np.zeros(3)

    def _joint_damping(self) -> np.ndarray:
        damping = np.zeros(self.plant.num_velocities())
        for index in self.plant.GetJointIndices():
            joint = self.plant.get_joint(index)
            if joint.num_velocities() == 0:
                continue
            start = joint.velocity_start()
            damping[start : start + joint.num_velocities()] = joint.default_damping_vector()
        return damping[self.v_index]

    def _set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        q_full = self._q_default.copy()
        v_full = np.zeros(self.plant.num_velocities())
        q_full[self.q_index] = q
        v_full[self.v_index] = v
        self.plant.SetPositions(self._context, q_full)
        self.plant.SetVelocities(self._context, v_full)

    def evaluate(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Momentum, its known drift and the wrench map at one state, in one pass.

        Ṁ comes from a central difference of M(q) along q̇ with a step of
        ``MDOT_STEP`` (rad or m) in q: two mass matrices in double instead of
        one in AutoDiffXd (≈ 10 µs instead of ≈ 150 µs on the 7-DOF arm).
        Truncation error ≈ δ²/6·‖∂³M‖ and rounding ≈ ε_mach·‖M‖·|q̇|/δ, both
        ≈ 1e-10 relative at δ = 1e-5; :meth:`mass_matrix_derivative_autodiff`
        is the exact reference the tests compare it with.

        Args:
            q: (nq,) positions (rad or m).
            v: (nv,) velocities (rad/s or m/s).

        Returns:
            (p, beta, A): (nv,) p = M·v (N·m·s or N·s); (nv,)
            β = τ_g + Ṁ·v − C·v − D·v (N·m or N), so that ṗ = τ + β + τ_ext;
            (6, nv) A = :meth:`wrench_map` at q.
        """
        plant, ctx = self.plant, self._context
        self._set_state(q, v)
        q_full = self._q_default.copy()
        q_full[self.q_index] = q
        v_full = plant.GetVelocities(ctx)
        qdot = plant.MapVelocityToQDot(ctx, v_full)
        speed = float(np.max(np.abs(qdot))) if qdot.size else 0.0
        n = plant.num_velocities()
        if speed > 0.0:
            eps = MDOT_STEP / speed
            plant.SetPositions(ctx, q_full + eps * qdot)
            m_plus = plant.CalcMassMatrix(ctx)
            plant.SetPositions(ctx, q_full - eps * qdot)
            m_minus = plant.CalcMassMatrix(ctx)
            mdot_v = (m_plus - m_minus) @ v_full / (2.0 * eps)
            plant.SetPositions(ctx, q_full)
        else:
            mdot_v = np.zeros(n)
        mass = plant.CalcMassMatrix(ctx)
        bias = plant.CalcBiasTerm(ctx)
        gravity = plant.CalcGravityGeneralizedForces(ctx)
        iv = self.v_index
        p = (mass @ v_full)[iv]
        beta = (gravity + mdot_v - bias)[iv] - self._damping * v
        return p, beta, self._wrench_map_here()

    def momentum_terms(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(p, β) of :meth:`evaluate` (see there for shapes and units)."""
        p, beta, _ = self.evaluate(q, v)
        return p, beta

    def mass_matrix_derivative_autodiff(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Exact Ṁ(q, q̇) by forward-mode AutoDiffXd along q̇ (reference; slow).

        Returns:
            (nv, nv) Ṁ restricted to the observed velocities (kg·m²/s, kg/s).
        """
        self._set_state(q, v)
        ctx = self._context
        q_full = self.plant.GetPositions(ctx)
        qdot = self.plant.MapVelocityToQDot(ctx, self.plant.GetVelocities(ctx))
        self._plant_ad.SetPositions(
            self._context_ad, InitializeAutoDiff(q_full, qdot.reshape(-1, 1))
        )
        mass_ad = self._plant_ad.CalcMassMatrix(self._context_ad)
        n = mass_ad.shape[0]
        gradient = ExtractGradient(mass_ad.reshape(-1))
        if gradient.shape[1] == 0:  # M does not depend on q (e.g. a slider)
            return np.zeros((self.nv, self.nv))
        mass_dot = gradient[:, 0].reshape(n, n)
        return mass_dot[np.ix_(self.v_index, self.v_index)]

    def default_positions(self) -> np.ndarray:
        """(nq,) the observed positions in the plant's default context (rad or m)."""
        return self._q_default[self.q_index].copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """(nv, nv) mass matrix at q (kg·m², kg), reflected rotor inertia included."""
        self._set_state(q, np.zeros(self.nv))
        mass = self.plant.CalcMassMatrix(self._context)
        return mass[np.ix_(self.v_index, self.v_index)]

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, nv) spatial-velocity Jacobian of frame E about Eo, expressed in W."""
        self._set_state(q, np.zeros(self.nv))
        return self._jacobian_here()

    def _jacobian_here(self) -> np.ndarray:
        world = self.plant.world_frame()
        jac = self.plant.CalcJacobianSpatialVelocity(
            self._context, JacobianWrtVariable.kV, self.frame_E, self._origin, world, world
        )
        return jac[:, self.v_index]

    def wrench_map(self, q: np.ndarray) -> np.ndarray:
        """Damped pseudo-inverse of Jᵀ: F_E_W = A·τ_ext with A = (J·Jᵀ + λ²I)⁻¹·J.

        A·τ minimises ‖Jᵀ·F − τ‖² + λ²‖F‖²: the least-squares wrench whose
        joint torques match τ_ext, with a Tikhonov term that keeps F bounded
        near singular J. Components of the wrench the joints cannot feel
        (outside the range of J) come out as zero. With λ ≪ σ_min(J) the
        relative bias is ≈ λ²/σ_min².

        Returns:
            (6, nv) map from joint torques (N·m, N) to the spatial force on E
            about Eo expressed in W, Drake order [τ; f].
        """
        self._set_state(q, np.zeros(self.nv))
        return self._wrench_map_here()

    def _wrench_map_here(self) -> np.ndarray:
        jac = self._jacobian_here()
        if self.lambda_sq == 0.0:
            return np.linalg.pinv(jac.T)
        gram = jac @ jac.T
        gram.flat[::7] += self.lambda_sq
        return np.linalg.solve(gram, jac)


def _same_plant(frame: Frame, plant: MultibodyPlant) -> bool:
    try:
        mine = plant.get_frame(frame.index())
    except (RuntimeError, IndexError):
        return False
    return mine.name() == frame.name() and mine.model_instance() == frame.model_instance()


def process_covariance(
    momentum_std: float, torque_std: float, nv: int, period: float
) -> np.ndarray:
    """Per-step process covariance of the [p; τ_ext] random-walk model.

    Args:
        momentum_std: momentum model-error intensity, N·m·s/√s.
        torque_std: τ_ext random-walk intensity, N·m/√s.
        nv: number of velocities.
        period: step, s.

    Returns:
        (2nv, 2nv) diagonal covariance.
    """
    diag = np.concatenate([np.full(nv, momentum_std**2), np.full(nv, torque_std**2)]) * period
    return check_covariance(np.diag(diag), 2 * nv, "process covariance", definite=False)
