"""Kinematics and dynamics of one robot model instance, from the controller's own context.

The controllers compute J, M, C(q, v)v and the gravity torque on a context of
the plant they are given (usually the station's plant, so the welded part's
mass is part of the model); this context is private to the controller and
holds nothing between calls: every call sets q and v from the measured state.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable, ModelInstanceIndex

_RANK_TOL = 1e-9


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
    """

    X_WE: RigidTransform
    J: np.ndarray
    V_WE: np.ndarray
    M: np.ndarray
    Cv: np.ndarray
    tau_g: np.ndarray
    Lambda: np.ndarray
    J_bar: np.ndarray

    def nullspace_projector(self) -> np.ndarray:
        """(n, n) torque null-space projector I − Jᵀ J̄ᵀ."""
        n = self.J.shape[1]
        return np.eye(n) - self.J.T @ self.J_bar.T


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
        if not plant.is_finalized():
            raise ValueError("plant must be finalized before adding a controller")
        self.plant = plant
        self.frame_E = frame_E
        self.instance = model_instance
        self._context = plant.CreateDefaultContext()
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
        if self.instance is None:
            self.plant.SetPositions(self._context, q)
            self.plant.SetVelocities(self._context, v)
        else:
            self.plant.SetPositions(self._context, self.instance, q)
            self.plant.SetVelocities(self._context, self.instance, v)

    def terms(self, q: np.ndarray, v: np.ndarray) -> ArmTerms:
        """All dynamics terms at (q, v); see :class:`ArmTerms` for shapes."""
        plant, ctx, idx = self.plant, self._context, self._v_idx
        self.set_state(q, v)
        world = plant.world_frame()
        X_WE = plant.CalcRelativeTransform(ctx, world, self.frame_E)
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, self.frame_E, np.zeros(3), world, world
        )[:, idx]
        M = plant.CalcMassMatrix(ctx)[np.ix_(idx, idx)]
        Cv = plant.CalcBiasTerm(ctx)[idx]
        tau_g = plant.CalcGravityGeneralizedForces(ctx)[idx]
        M_inv_Jt = np.linalg.solve(M, J.T)
        Lambda_inv = J @ M_inv_Jt
        if (
            np.linalg.matrix_rank(Lambda_inv, tol=_RANK_TOL * max(1.0, np.abs(Lambda_inv).max()))
            < 6
        ):
            raise ValueError(f"Jacobian of frame {self.frame_E.name()!r} is singular at q={q!r}")
        Lambda = np.linalg.inv(Lambda_inv)
        Lambda = 0.5 * (Lambda + Lambda.T)
        return ArmTerms(X_WE, J, J @ v, M, Cv, tau_g, Lambda, M_inv_Jt @ Lambda)
