"""Contact-wrench observers from joint measurements: momentum observer and EKF.

Both observers use the momentum balance of :mod:`precise_insert.estimation.dynamics`,
ṗ = τ + β(q, v) + τ_ext, discretised with the observer period h as

    p_k = p_{k-1} + h·(τ_{k-1} + β_{k-1} + τ_ext),

which matches Drake's discrete plant when h equals the plant step (the
actuation sampled at t_{k-1} acts over [t_{k-1}, t_k]). They report the
external joint torque τ_ext and the spatial force on frame E about Eo,
expressed in W, F_E_W = (J·Jᵀ + λ²I)⁻¹·J·τ_ext (damped pseudo-inverse of Jᵀ,
see :meth:`RigidBodyTerms.wrench_map`).

Measurement faults: when q, v or τ carries a NaN or inf, the observer does no
correction. It keeps τ_ext and F_E_W, advances its momentum prediction with
the last good input, raises entry 0 of ``observer_status_estimated`` and counts
the event in entry 1. It never emits NaN.
"""

import copy

import numpy as np
import scipy.linalg
from filterpy.kalman import ExtendedKalmanFilter
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from precise_insert.configs.estimation import ObserverConfig
from precise_insert.estimation._common import check_covariance
from precise_insert.estimation.dynamics import RigidBodyTerms, process_covariance


class _ContactObserver(LeafSystem):
    """Ports, fault handling and wrench mapping shared by both observers.

    Subclasses declare their own state in ``_declare_filter_state`` and
    implement ``_initialize``, ``_correct`` and ``_predict_only``.
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        frame_E: Frame,
        config: ObserverConfig | None,
        robot_instance: ModelInstanceIndex | None,
    ) -> None:
        super().__init__()
        config = copy.deepcopy(config) if config is not None else ObserverConfig()
        if not isinstance(config, ObserverConfig):
            raise TypeError(f"config must be an ObserverConfig, got {type(config).__name__}")
        config.validate("observer")
        self._config = config
        self._terms = RigidBodyTerms(
            plant=plant,
            frame_E=frame_E,
            robot_instance=robot_instance,
            pinv_damping=config.pinv_damping,
        )
        nq, nv = self._terms.nq, self._terms.nv
        self._nq, self._nv = nq, nv
        self._state_input = self.DeclareVectorInputPort("robot_state_measured", nq + nv)
        self._torque_input = self.DeclareVectorInputPort("joint_torque_measured", nv)
        self._tau_index = self.DeclareDiscreteState(nv)
        self._wrench_index = self.DeclareDiscreteState(6)
        self._u_index = self.DeclareDiscreteState(nv)
        # status: [last measurement rejected, rejected count, initialised]
        self._status_index = self.DeclareDiscreteState(3)
        self._declare_filter_state()
        self.DeclarePeriodicDiscreteUpdateEvent(config.period, 0.0, self._update)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("tau_ext_estimated", nv, self._calc_tau_ext_estimated, ticket)
        self.DeclareVectorOutputPort("F_E_W_estimated", 6, self._calc_F_E_W_estimated, ticket)
        self.DeclareVectorOutputPort(
            "observer_status_estimated", 3, self._calc_observer_status_estimated, ticket
        )

    # ----------------------------------------------------------- subclass API

    def _declare_filter_state(self) -> None:
        raise NotImplementedError

    def _initialize(self, ds: DiscreteValues, p: np.ndarray, A: np.ndarray) -> None:
        raise NotImplementedError

    def _correct(
        self, ctx: Context, ds: DiscreteValues, p: np.ndarray, u: np.ndarray, A: np.ndarray
    ) -> np.ndarray:
        """One predict + update; u is the previous input, A the (6, nv) wrench map."""
        raise NotImplementedError

    def _predict_only(self, ctx: Context, ds: DiscreteValues, u: np.ndarray) -> None:
        raise NotImplementedError

    # ----------------------------------------------------------- common

    @property
    def config(self) -> ObserverConfig:
        """A copy of the observer parameters."""
        return copy.deepcopy(self._config)

    @property
    def terms(self) -> RigidBodyTerms:
        """The rigid-body model the observer predicts with."""
        return self._terms

    @property
    def num_velocities(self) -> int:
        """Number of observed generalised velocities nv."""
        return self._nv

    def _update(self, ctx: Context, ds: DiscreteValues) -> None:
        x = np.asarray(self._state_input.Eval(ctx), dtype=float)
        tau = np.asarray(self._torque_input.Eval(ctx), dtype=float)
        status = ctx.get_discrete_state(self._status_index).CopyToVector()
        u_prev = ctx.get_discrete_state(self._u_index).CopyToVector()
        initialised = status[2] > 0.5
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(tau))):
            self._reject(ctx, ds, status, u_prev, initialised)
            return
        q, v = x[: self._nq], x[self._nq :]
        p, beta, A = self._terms.evaluate(q, v)
        u = tau + beta
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(u))):
            self._reject(ctx, ds, status, u_prev, initialised)
            return
        if initialised:
            tau_ext = self._correct(ctx, ds, p, u_prev, A)
        else:
            self._initialize(ds, p, A)
            tau_ext = np.zeros(self._nv)
        wrench = A @ tau_ext
        if not (np.all(np.isfinite(tau_ext)) and np.all(np.isfinite(wrench))):
            raise RuntimeError(f"observer diverged: tau_ext = {tau_ext!r}")
        ds.get_mutable_vector(self._tau_index).SetFromVector(tau_ext)
        ds.get_mutable_vector(self._wrench_index).SetFromVector(wrench)
        ds.get_mutable_vector(self._u_index).SetFromVector(u)
        ds.get_mutable_vector(self._status_index).SetFromVector([0.0, status[1], 1.0])

    def _reject(
        self,
        ctx: Context,
        ds: DiscreteValues,
        status: np.ndarray,
        u_prev: np.ndarray,
        initialised: bool,
    ) -> None:
        if initialised:
            self._predict_only(ctx, ds, u_prev)
        ds.get_mutable_vector(self._status_index).SetFromVector([1.0, status[1] + 1.0, status[2]])

    def _calc_tau_ext_estimated(self, ctx: Context, output: BasicVector) -> None:
        output.SetFromVector(ctx.get_discrete_state(self._tau_index).get_value())

    def _calc_F_E_W_estimated(self, ctx: Context, output: BasicVector) -> None:
        output.SetFromVector(ctx.get_discrete_state(self._wrench_index).get_value())

    def _calc_observer_status_estimated(self, ctx: Context, output: BasicVector) -> None:
        output.SetFromVector(ctx.get_discrete_state(self._status_index).get_value())


class MomentumObserver(_ContactObserver):
    """First-order generalised-momentum observer (De Luca's residual), gain K_O.

    .. pydrake_system::

        name: MomentumObserver
        input_ports:
        - robot_state_measured
        - joint_torque_measured
        output_ports:
        - tau_ext_estimated
        - F_E_W_estimated
        - observer_status_estimated

    Discrete law (h = period, K = K_O):

        p̂_k = p̂_{k-1} + h·(u_{k-1} + r_{k-1}),   r_k = K·(p_k − p̂_k),

    with u = τ + β. For a constant τ_ext the residual obeys
    r_k = r_{k-1} + K·h·(τ_ext − r_{k-1}): a first-order lag with pole 1 − K·h
    (time constant ≈ 1/K). Inputs: ``robot_state_measured`` [q; v] (nq + nv),
    ``joint_torque_measured`` τ (nv, N·m or N). Outputs: ``tau_ext_estimated``
    (nv), ``F_E_W_estimated`` (6, Drake order, about Eo, in W),
    ``observer_status_estimated`` [rejected flag, rejected count, initialised].
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        frame_E: Frame,
        config: ObserverConfig | None = None,
        robot_instance: ModelInstanceIndex | None = None,
    ) -> None:
        """See the class docstring; ``config.momentum_gain`` is K_O in 1/s."""
        super().__init__(plant=plant, frame_E=frame_E, config=config, robot_instance=robot_instance)

    def _declare_filter_state(self) -> None:
        self._p_hat_index = self.DeclareDiscreteState(self._nv)

    def _initialize(self, ds: DiscreteValues, p: np.ndarray, A: np.ndarray) -> None:
        ds.get_mutable_vector(self._p_hat_index).SetFromVector(p)

    def _correct(
        self, ctx: Context, ds: DiscreteValues, p: np.ndarray, u: np.ndarray, A: np.ndarray
    ) -> np.ndarray:
        self._predict_only(ctx, ds, u)
        p_hat = ds.get_vector(self._p_hat_index).CopyToVector()
        return self._config.momentum_gain * (p - p_hat)

    def _predict_only(self, ctx: Context, ds: DiscreteValues, u: np.ndarray) -> None:
        p_hat = ctx.get_discrete_state(self._p_hat_index).CopyToVector()
        r = ctx.get_discrete_state(self._tau_index).CopyToVector()
        p_hat = p_hat + self._config.period * (u + r)
        ds.get_mutable_vector(self._p_hat_index).SetFromVector(p_hat)
