"""Shared machinery of the torque-level arm controllers (impedance, hybrid).

A subclass supplies ``_task_torque(context, terms, q, v) -> (n,)``; this base
adds posture (null space), Coriolis and gravity terms, limits and allocation,
and keeps the last command (and the saturation flag) as discrete state,
updated once per control period. The OSQP allocator's warm start lives in
the Context too (the previous torque and a discrete group with the box
duals of the previous solve), so a simulation is a function of its Context
alone. An OSQP failure does not raise: the clipped unconstrained torque is
used and the ``allocation_failed`` output counts it (discrete group [flag of
the last update, number of failed updates since the Context was set]).
The output port reads that state: a zero-order hold with one control period
of latency, like a real controller.

Cost per update: one evaluation of the arm's terms (J, M, C v, τ_g, Λ, J̄:
:class:`ArmModel`), the null-space term applied as τ₀ − Jᵀ(J̄ᵀ τ₀) without
forming the projector, OSQP only when the unconstrained torque leaves the
limit box, and a modal damping matrix that is cached in the Context (a
discrete state group [q at which D was computed; D row-major]) and refreshed
once the robot moved more than ``gains.damping_refresh_tolerance``.
"""

import copy
import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex
from pydrake.systems.framework import BasicVector, LeafSystem

from precise_insert.controllers.allocation import TorqueAllocator
from precise_insert.controllers.arm_model import ArmModel, ArmTerms
from precise_insert.controllers.limits import torque_bounds

_CACHE_KEY = "damping_cache"
_ALLOCATION_KEY = "allocation"


def _vector(name: str, value, size: int) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (size,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be {size} finite values, got {value!r}")
    return v


class ArmTorqueController(LeafSystem):
    """Base LeafSystem; see subclasses for the port table.

    Subclasses set ``_GAINS_TYPE`` to the gains dataclass they accept.

    Args:
        plant: finalized MultibodyPlant holding the robot (its own context is
            used for J, M, C v and gravity).
        frame_E: controlled frame.
        model_instance: robot instance (None: whole plant).
        control_period: s, > 0.
        gains: ImpedanceGains or HybridGains (validated).
        q_posture: (n,) null-space posture, rad; None = plant default.
        prefix: dotted config name used in error messages.
    """

    _GAINS_TYPE: type = object

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        frame_E: Frame,
        model_instance: ModelInstanceIndex | None,
        control_period: float,
        gains,
        q_posture: np.ndarray | None,
        prefix: str,
    ) -> None:
        super().__init__()
        if not (isinstance(control_period, (int, float)) and 0 < control_period < math.inf):
            raise ValueError(f"control_period must be > 0 s, got {control_period!r}")
        if not isinstance(gains, self._GAINS_TYPE):
            raise TypeError(
                f"gains must be a {self._GAINS_TYPE.__name__} ({prefix}), "
                f"got {type(gains).__name__}"
            )
        gains.validate(prefix)
        self._prefix = prefix
        self._gains = gains
        self._h = float(control_period)
        self._arm = ArmModel(plant, frame_E, model_instance)
        n = self._n = self._arm.nv
        self._q_posture = (
            self._arm.default_positions()
            if q_posture is None
            else _vector("q_posture", q_posture, n)
        )
        limit = (
            np.asarray(gains.torque_limit, dtype=float)
            if len(gains.torque_limit)
            else self._arm.effort_limits()
        )
        if limit.shape != (n,):
            raise ValueError(
                f"{prefix}.torque_limit must have {n} entries, got {gains.torque_limit!r}"
            )
        self._limit = limit
        self._allocator = TorqueAllocator(n) if gains.allocation == "qp" else None
        self._damping_tol = float(gains.damping_refresh_tolerance)
        self._cache_index = None

        self._state_port = self.DeclareVectorInputPort("robot_state_measured", 2 * n)
        self._X_des_port = self.DeclareAbstractInputPort(
            "X_WE_desired", AbstractValue.Make(RigidTransform())
        )
        self._V_des_port = self.DeclareVectorInputPort("V_WE_desired", 6)
        q0 = self._arm.default_positions()
        tau0 = np.clip(-self._arm.terms(q0, np.zeros(n)).tau_g, -limit, limit)
        self._tau_index = self.DeclareDiscreteState(BasicVector(tau0))
        self._sat_index = self.DeclareDiscreteState(1)
        self._dual_index = self.DeclareDiscreteState(n)  # OSQP box duals (warm start)
        self._fail_index = self.DeclareDiscreteState(2)  # [failed last update, count]
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self.calc_discrete_update)
        self.DeclareStateOutputPort("arm_torque_commanded", self._tau_index)
        self.DeclareStateOutputPort("torque_saturated", self._sat_index)
        self.DeclareStateOutputPort("allocation_failed", self._fail_index)

    # ------------------------------------------------------------------ helpers
    @property
    def num_joints(self) -> int:
        """Number of robot joints n."""
        return self._n

    @property
    def gains(self):
        """A copy of the validated gains (ImpedanceGains or HybridGains)."""
        return copy.deepcopy(self._gains)

    @property
    def arm_model(self) -> ArmModel:
        """The kinematics/dynamics helper (private plant context)."""
        return self._arm

    @property
    def control_period(self) -> float:
        """Update period h, s."""
        return self._h

    @property
    def torque_state_index(self):
        """Discrete state group holding the commanded torque (n,), N·m (the output's value)."""
        return self._tau_index

    def _declare_damping_cache(self) -> None:
        """Subclasses with a state-dependent (modal) damping call this once."""
        if self._damping_tol > 0:
            # NaN q: the first update always computes D.
            self._cache_index = self.DeclareDiscreteState(
                BasicVector(np.full(self._n + 36, np.nan))
            )

    def _cached_damping(self, context, terms: ArmTerms, compute) -> np.ndarray:
        """(6, 6) damping: from the Context's cache while the robot stays within tolerance.

        ``compute(terms)`` gives the exact matrix; a freshly computed one is
        left in ``terms.extras`` for ``calc_discrete_update`` to store.
        """
        if self._cache_index is None or terms.q is None:
            return compute(terms)
        n = self._n
        cache = context.get_discrete_state(self._cache_index).get_value()
        if np.abs(terms.q - cache[:n]).max() <= self._damping_tol:  # False while NaN
            return cache[n:].reshape(6, 6)
        D = compute(terms)
        terms.extras[_CACHE_KEY] = np.concatenate([terms.q, D.ravel()])
        return D

    def _non_finite_inputs(self, context) -> str:
        """``"; non-finite input(s): a, b"`` naming the connected inputs holding NaN/inf."""
        bad = []
        for i in range(self.num_input_ports()):
            port = self.get_input_port(i)
            if not port.HasValue(context):
                continue
            value = port.Eval(context)
            if isinstance(value, RigidTransform):
                value = value.GetAsMatrix4()
            if not np.isfinite(np.asarray(value, dtype=float)).all():
                bad.append(port.get_name())
        return f"; non-finite input(s): {', '.join(bad)}" if bad else ""

    def _read_state(self, context) -> tuple[np.ndarray, np.ndarray]:
        x = self._state_port.Eval(context)
        return x[: self._n], x[self._n :]

    def _read_V_des(self, context) -> np.ndarray:
        return self._V_des_port.Eval(context) if self._V_des_port.HasValue(context) else np.zeros(6)

    def _posture_torque(self, terms: ArmTerms, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        g = self._gains
        tau0 = -g.nullspace_stiffness * (q - self._q_posture) - g.nullspace_damping * v
        return terms.project_nullspace(tau0)

    def _task_torque(self, context, terms: ArmTerms, q, v) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def _extra_update(self, context, discrete_state, terms, q, v, saturated) -> None:
        """Hook for subclasses with more state (the hybrid integrator)."""

    # ------------------------------------------------------------------ update
    def compute_torque(self, context) -> tuple[np.ndarray, bool, ArmTerms, np.ndarray, np.ndarray]:
        """Desired torque from the inputs and the previous command in ``context``.

        Returns:
            (u (n,) N·m within the limits, saturated, terms, q, v); the
            allocation details of the last call are in ``terms.extras``
            (key "allocation": :class:`~.allocation.Allocation` or None).
        """
        x = self._state_port.Eval(context)
        n = self._n
        q, v = x[:n], x[n:]
        if not np.isfinite(x).all():  # Drake would abort the process on a NaN state
            raise RuntimeError(f"{self._prefix}: robot_state_measured is not finite: {x!r}")
        terms = self._arm.terms_from_state(x)
        u_des = (
            self._task_torque(context, terms, q, v)
            + self._posture_torque(terms, q, v)
            + terms.Cv
            - terms.tau_g
        )
        if not np.isfinite(u_des).all():
            raise RuntimeError(
                f"{self._prefix}: non-finite torque {u_des!r} at q={q!r}"
                f"{self._non_finite_inputs(context)}"
            )
        tau_prev = context.get_discrete_state(self._tau_index).get_value()
        lo, hi = torque_bounds(self._limit, tau_prev, self._gains.torque_rate_limit, self._h)
        if ((u_des >= lo) & (u_des <= hi)).all():
            return u_des, False, terms, q, v
        if self._allocator is None:
            return np.clip(u_des, lo, hi), True, terms, q, v
        y_prev = context.get_discrete_state(self._dual_index).get_value()
        result = self._allocator.solve(u_des, terms.J_bar, lo, hi, tau_prev, y_prev)
        terms.extras[_ALLOCATION_KEY] = result
        return result.u, result.saturated, terms, q, v

    def calc_discrete_update(self, context, discrete_state) -> None:
        """The periodic update handler: the next discrete state of this controller.

        What the Simulator runs every period; public so that its cost can be
        timed in isolation. Writes into ``discrete_state`` (from
        ``AllocateDiscreteVariables()``); ``context`` is this system's Context.
        """
        u, saturated, terms, q, v = self.compute_torque(context)
        discrete_state.get_mutable_vector(self._tau_index).SetFromVector(u)
        discrete_state.get_mutable_vector(self._sat_index).SetAtIndex(0, float(saturated))
        result = terms.extras.get(_ALLOCATION_KEY)
        failed = result is not None and result.failed
        fail = discrete_state.get_mutable_vector(self._fail_index)
        if failed or fail.GetAtIndex(0) != 0.0:
            fail.SetFromVector([float(failed), fail.GetAtIndex(1) + float(failed)])
        duals = discrete_state.get_mutable_vector(self._dual_index)
        if result is not None:
            duals.SetFromVector(result.y)
        elif duals.get_value().any():  # limits no longer bind: the next QP starts from y = 0
            duals.SetZero()
        fresh = terms.extras.get(_CACHE_KEY)
        if fresh is not None:
            discrete_state.get_mutable_vector(self._cache_index).SetFromVector(fresh)
        self._extra_update(context, discrete_state, terms, q, v, saturated)
