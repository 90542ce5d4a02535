"""Kinematics and dynamics of one robot model instance, from the controller's own context.

The controllers compute J, M, C(q, v)v and the gravity torque on a context of
the plant they are given (usually the station's plant, so the welded part's
mass is part of the model); this context is private to the controller and
holds nothing between calls: every call sets q and v from the measured state.

Speed (this runs once per control period): the plant is queried once per
update (pose, Jacobian, M, C v, τ_g), M is factored by Cholesky and
Λ⁻¹ = J M⁻¹ Jᵀ by a symmetric eigendecomposition, both through LAPACK
directly (``scipy.linalg.lapack``: no argument checking per call). The
eigendecomposition serves the rank test (eigenvalues of an SPD matrix are its
singular values) and Λ = V diag(1/w) Vᵀ at once. ``tests/controllers``
cross-checks every term against ``numpy.linalg`` / ``scipy.linalg``.
"""

from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable, ModelInstanceIndex
from scipy.linalg import lapack

_RANK_TOL = 1e-9
_ZERO3 = np.zeros(3)


@dataclass
class ArmTerms:
    """Terms of the arm's dynamics at one state (n = robot DOFs).

    Attributes:
        X_WE: pose of E in W.
        J: (6, n) spatial-velocity Jacobian of E's origin in W, Drake order [ω; v].
        V_WE: (6,) spatial velocity of E in W, Drake order, rad/s and m/s.
        M: (n, n) mass matrix, kg·m² / kg.
        Cv: (n,) Coriolis/centrifugal term C(q, v)v, N·m.
        tau_g: (n,) generalized gravity force (M v̇ + C v = tau_g + u), N·m.
        Lambda: (6, 6) task-space inertia (J M⁻¹ Jᵀ)⁻¹.
        J_bar: (n, 6) dynamically consistent generalized inverse M⁻¹ Jᵀ Λ.
        T_WE: (4, 4) homogeneous matrix of X_WE (R_WE = T_WE[:3, :3]).
        q: (n,) robot positions these terms were evaluated at, rad or m.
        extras: per-update scratch of the controller that computed these terms
            (e.g. the damping it used); not part of the dynamics.
    """

    X_WE: RigidTransform
    J: np.ndarray
    V_WE: np.ndarray
    M: np.ndarray
    Cv: np.ndarray
    tau_g: np.ndarray
    Lambda: np.ndarray
    J_bar: np.ndarray
    T_WE: np.ndarray | None = None
    q: np.ndarray | None = None
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.T_WE is None:
            self.T_WE = self.X_WE.GetAsMatrix4()

    def nullspace_projector(self) -> np.ndarray:
        """(n, n) torque null-space projector I − Jᵀ J̄ᵀ."""
        n = self.J.shape[1]
        return np.eye(n) - self.J.T @ self.J_bar.T

    def project_nullspace(self, tau: np.ndarray) -> np.ndarray:
        """(n,) (I − Jᵀ J̄ᵀ) τ without forming the n×n projector, N·m."""
        return tau - self.J.T @ (self.J_bar.T @ tau)


def singular_jacobian_message(frame_E: Frame, q) -> str:
    """Error text used when J M⁻¹ Jᵀ is rank deficient."""
    return f"Jacobian of frame {frame_E.name()!r} is singular at q={q!r}"


class ArmModel:
    """Evaluates :class:`ArmTerms` of ``model_instance`` on a private plant context.

    Args:
        plant: a finalized MultibodyPlant (continuous or discrete).
        frame_E: the controlled frame (its origin is the controlled point).
        model_instance: the robot instance whose q, v the controller reads
            and whose joints it actuates; None = all of the plant's DOFs.

    Raises:
        ValueError: the plant is not finalized, or the instance has fewer than
            6 velocities, or it has actuators not one per velocity.
    """

    def __init__(
        self,
        plant: MultibodyPlant,
        frame_E: Frame,
        model_instance: ModelInstanceIndex | None = None,
    ) -> None:
        if not isinstance(plant, MultibodyPlant):
            raise TypeError(f"plant must be a MultibodyPlant, got {type(plant).__name__}")
        if not isinstance(frame_E, Frame):
            raise TypeError(f"frame_E must be a Frame, got {type(frame_E).__name__}")
        if not plant.is_finalized():
            raise ValueError("plant must be finalized before adding a controller")
        self.plant = plant
        self.frame_E = frame_E
        self.instance = model_instance
        self._context = plant.CreateDefaultContext()
        self._world = plant.world_frame()
        if model_instance is None:
            self.nq, self.nv = plant.num_positions(), plant.num_velocities()
            self._v_idx = np.arange(self.nv)
        else:
            self.nq = plant.num_positions(model_instance)
            self.nv = plant.num_velocities(model_instance)
            self._v_idx = np.asarray(
                plant.GetVelocitiesFromArray(model_instance, np.arange(plant.num_velocities())),
                dtype=int,
            )
        if self.nq != self.nv:
            raise ValueError(
                f"robot must have nq == nv (no quaternion joints), got nq={self.nq}, nv={self.nv}"
            )
        if self.nv < 6:
            raise ValueError(f"Cartesian control needs >= 6 robot DOFs, got nv={self.nv}")
        # The robot owns every velocity of the plant (the station's case): no slicing.
        self._all = self.nv == plant.num_velocities()
        self._ix = np.ix_(self._v_idx, self._v_idx)

    @property
    def context(self):
        """The private plant context (q, v as last set)."""
        return self._context

    def default_positions(self) -> np.ndarray:
        """(n,) the plant's default positions of the robot, rad or m."""
        if self.instance is None:
            return self.plant.GetPositions(self._context).copy()
        return self.plant.GetPositions(self._context, self.instance).copy()

    def effort_limits(self) -> np.ndarray:
        """(n,) effort limit per robot velocity, N·m (inf where none)."""
        limits = np.full(self.nv, np.inf)
        full = np.full(self.plant.num_velocities(), np.inf)
        for index in self.plant.GetJointActuatorIndices():
            actuator = self.plant.get_joint_actuator(index)
            joint = actuator.joint()
            full[joint.velocity_start() : joint.velocity_start() + joint.num_velocities()] = (
                actuator.effort_limit()
            )
        limits[:] = full[self._v_idx]
        return limits

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Write the robot's q (n,) and v (n,) into the private context."""
        self._set_x(np.concatenate([q, v]))

    def _set_x(self, x: np.ndarray) -> None:
        if self.instance is None:
            self.plant.SetPositionsAndVelocities(self._context, x)
        else:
            self.plant.SetPositionsAndVelocities(self._context, self.instance, x)

    def terms(self, q: np.ndarray, v: np.ndarray) -> ArmTerms:
        """All dynamics terms at (q, v); see :class:`ArmTerms` for shapes."""
        return self.terms_from_state(np.concatenate([q, v]))

    def terms_from_state(self, x: np.ndarray) -> ArmTerms:
        """All dynamics terms at the robot state x = [q; v] (2n,).

        Raises:
            ValueError: M is not positive definite or J M⁻¹ Jᵀ is rank deficient.
        """
        plant, ctx, world, frame_E = self.plant, self._context, self._world, self.frame_E
        self._set_x(x)
        X_WE = plant.CalcRelativeTransform(ctx, world, frame_E)
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, frame_E, _ZERO3, world, world
        )
        M = plant.CalcMassMatrix(ctx)
        Cv = plant.CalcBiasTerm(ctx)
        tau_g = plant.CalcGravityGeneralizedForces(ctx)
        if not self._all:
            idx = self._v_idx
            J, M, Cv, tau_g = J[:, idx], M[self._ix], Cv[idx], tau_g[idx]
        chol, info = lapack.dpotrf(M, lower=1, clean=0)
        if info != 0:
            raise ValueError(f"mass matrix is not positive definite at q={x[: self.nv]!r}")
        M_inv_Jt, _ = lapack.dpotrs(chol, J.T, lower=1)
        Lambda_inv = J @ M_inv_Jt
        w, V, info = lapack.dsyevd(Lambda_inv)
        tol = _RANK_TOL * max(1.0, float(np.abs(Lambda_inv).max()))
        if info != 0 or w[0] <= tol:  # eigenvalues ascending; SPD: σ = λ
            raise ValueError(singular_jacobian_message(frame_E, x[: self.nv]))
        Lambda = (V / w) @ V.T
        return ArmTerms(
            X_WE,
            J,
            J @ x[self.nv :],
            M,
            Cv,
            tau_g,
            Lambda,
            M_inv_Jt @ Lambda,
            X_WE.GetAsMatrix4(),
            x[: self.nv],
        )
