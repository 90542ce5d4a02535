"""Contact-wrench observers from joint measurements: momentum observer and EKF.

Both observers use the momentum balance of :mod:`precise_insert.estimation.dynamics`,
ṗ = τ + β(q, v) + τ_ext, discretised with the observer period h as

    p_k = p_{k-1} + h·(τ_{k-1} + β_{k-1} + τ_ext),

which matches Drake's discrete plant when h equals the plant step (the
actuation sampled at t_{k-1} acts over [t_{k-1}, t_k]). So h defaults to the
plant's step (``ObserverConfig.period = 0``, see :func:`resolve_period`);
``config.period`` of a built observer is the resolved h. They report the
external joint torque τ_ext and the spatial force on frame E about Eo,
expressed in W, F_E_W = (J·Jᵀ + λ²I)⁻¹·J·τ_ext (damped pseudo-inverse of Jᵀ,
see :meth:`RigidBodyTerms.wrench_map`).

Measurement faults: when q, v or τ carries a NaN or inf, the observer does no
correction. It keeps τ_ext and F_E_W, advances its momentum prediction with
the last good input, raises entry 0 of ``observer_status_estimated`` and counts
the event in entry 1. It never emits NaN.

Joint friction: when ``ObserverConfig.friction_viscous``/``friction_coulomb``
are set (identified by :mod:`precise_insert.estimation.friction_id`), both
observers add the model τ_f(v) = −(b·v + f_c·tanh(v/v_s)) at the measured v
to the known input, u = τ + β(q, v) + τ_f(v), so that τ_ext is what is left.
"""

import copy
import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, ModelInstanceIndex
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from precise_insert.configs.estimation import ObserverConfig
from precise_insert.estimation._common import check_covariance
from precise_insert.estimation.dynamics import RigidBodyTerms, process_covariance
from precise_insert.estimation.ekf_model import (
    NonlinearPredictEkf,
    model_matrices,
    steady_state_posterior,
)
from precise_insert.estimation.friction_id import friction_torque


def resolve_period(config: ObserverConfig, plant_step: float) -> float:
    """The update period (s) an observer with ``config`` runs at on a plant of step h.

    ``config.period`` 0 means the plant step. The discrete momentum balance
    p_k = p_{k-1} + h·(u_{k-1} + τ_ext) is Drake's discrete plant only at its
    own step: an observer faster than the plant sees the held state not move
    on the updates in between (and reads −u as a wrench there); one that is
    not a whole multiple drifts against the plant's samples. Both raise.

    Args:
        config: the observer parameters (validated).
        plant_step: the plant's ``time_step()``, s (0 for a continuous plant).

    Raises:
        ValueError: naming ``observer.period`` and the bad value.
    """
    period = float(config.period)
    if plant_step <= 0:
        if period <= 0:
            raise ValueError(
                f"observer.period must be > 0 s on a continuous plant, got {config.period!r}"
            )
    elif period <= 0:
        period = float(plant_step)
    else:
        ratio = period / plant_step
        if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"observer.period must be a whole multiple (>= 1) of the plant step "
                f"{plant_step!r} s, got {config.period!r}"
            )
    config.check_gain_at(period, "observer")
    return period


def _finite(values: np.ndarray) -> bool:
    """True when every entry is finite (a NaN or ±inf makes the sum non-finite)."""
    return math.isfinite(float(np.sum(values)))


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
        self._terms = RigidBodyTerms(
            plant=plant,
            frame_E=frame_E,
            robot_instance=robot_instance,
            pinv_damping=config.pinv_damping,
        )
        config.period = resolve_period(config, plant.time_step())
        self._config = config
        nq, nv = self._terms.nq, self._terms.nv
        self._nq, self._nv = nq, nv
        self._friction = None
        if config.friction_viscous:
            if len(config.friction_viscous) != nv:
                raise ValueError(
                    f"observer.friction_viscous must have {nv} entries (one per velocity), "
                    f"got {config.friction_viscous!r}"
                )
            self._friction = (
                np.asarray(config.friction_viscous, dtype=float),
                np.asarray(config.friction_coulomb, dtype=float),
                float(config.friction_stribeck_velocity),
            )
        self._state_input = self.DeclareVectorInputPort("robot_state_measured", nq + nv)
        self._torque_input = self.DeclareVectorInputPort("joint_torque_measured", nv)
        self._tau_index = self.DeclareDiscreteState(nv)
        self._wrench_index = self.DeclareDiscreteState(6)
        self._u_index = self.DeclareDiscreteState(nv)
        # status: [last measurement rejected, rejected count, initialised]
        self._status_index = self.DeclareDiscreteState(3)
        self._declare_filter_state()
        self.DeclarePeriodicDiscreteUpdateEvent(config.period, 0.0, self.calc_discrete_update)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("tau_ext_estimated", nv, self._calc_tau_ext_estimated, ticket)
        self.DeclareVectorOutputPort("F_E_W_estimated", 6, self._calc_F_E_W_estimated, ticket)
        self.DeclareVectorOutputPort(
            "observer_status_estimated", 3, self._calc_observer_status_estimated, ticket
        )

    # ----------------------------------------------------------- subclass API

    def _declare_filter_state(self) -> None:
        raise NotImplementedError

    def _initialize(self, ds: DiscreteValues, p: np.ndarray, A: np.ndarray, q: np.ndarray) -> None:
        raise NotImplementedError

    def _correct(
        self,
        ctx: Context,
        ds: DiscreteValues,
        p: np.ndarray,
        u: np.ndarray,
        A: np.ndarray,
        q: np.ndarray,
    ) -> np.ndarray:
        """One predict + update; u is the previous input, A the (6, nv) wrench map,
        q the measured positions (nq)."""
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

    def calc_discrete_update(self, ctx: Context, ds: DiscreteValues) -> None:
        """The periodic update handler: the next discrete state of this observer.

        What the Simulator runs every period; public so that its cost can be
        timed in isolation. Writes into ``ds`` (from
        ``AllocateDiscreteVariables()``); ``ctx`` is this system's Context.
        """
        x = np.asarray(self._state_input.Eval(ctx), dtype=float)
        tau = np.asarray(self._torque_input.Eval(ctx), dtype=float)
        status = ctx.get_discrete_state(self._status_index).CopyToVector()
        u_prev = ctx.get_discrete_state(self._u_index).CopyToVector()
        initialised = status[2] > 0.5
        if not (_finite(x) and _finite(tau)):
            self._reject(ctx, ds, status, u_prev, initialised)
            return
        q, v = x[: self._nq], x[self._nq :]
        p, beta, A = self._terms.evaluate(q, v)
        u = tau + beta
        if self._friction is not None:
            u = u + friction_torque(v, *self._friction)
        if not (_finite(p) and _finite(u)):
            self._reject(ctx, ds, status, u_prev, initialised)
            return
        if initialised:
            tau_ext = self._correct(ctx, ds, p, u_prev, A, q)
        else:
            self._initialize(ds, p, A, q)
            tau_ext = np.zeros(self._nv)
        wrench = A @ tau_ext
        if not (_finite(tau_ext) and _finite(wrench)):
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

    def _initialize(self, ds: DiscreteValues, p: np.ndarray, A: np.ndarray, q: np.ndarray) -> None:
        ds.get_mutable_vector(self._p_hat_index).SetFromVector(p)

    def _correct(
        self,
        ctx: Context,
        ds: DiscreteValues,
        p: np.ndarray,
        u: np.ndarray,
        A: np.ndarray,
        q: np.ndarray,
    ) -> np.ndarray:
        self._predict_only(ctx, ds, u)
        p_hat = ds.get_vector(self._p_hat_index).CopyToVector()
        return self._config.momentum_gain * (p - p_hat)

    def _predict_only(self, ctx: Context, ds: DiscreteValues, u: np.ndarray) -> None:
        p_hat = ctx.get_discrete_state(self._p_hat_index).CopyToVector()
        r = ctx.get_discrete_state(self._tau_index).CopyToVector()
        p_hat = p_hat + self._config.period * (u + r)
        ds.get_mutable_vector(self._p_hat_index).SetFromVector(p_hat)


class EkfContactWrenchObserver(_ContactObserver):
    """Kalman contact-wrench observer with τ_ext as a random walk (Wahrburg et al.).

    .. pydrake_system::

        name: EkfContactWrenchObserver
        input_ports:
        - robot_state_measured
        - joint_torque_measured
        output_ports:
        - tau_ext_estimated
        - F_E_W_estimated
        - observer_status_estimated
        - tau_ext_covariance_estimated
        - F_E_W_covariance_estimated

    State x = [p; τ_ext] (2·nv) or, with ``ekf_use_positions`` (default),
    x = [p; τ_ext; q] (3·nv, needs nq = nv). Prediction over one period h with
    the plant's own M(q), C(q, v)·v, τ_g(q) and joint damping
    (:mod:`precise_insert.estimation.ekf_model`):

        p⁻ = p + h·(u + τ_ext),   τ_ext⁻ = τ_ext + w,   q⁻ = q + h·M(q)⁻¹·p⁻,

    with u = τ + β(q, v). Measurements: z = M(q)·v = p + n from the measured
    velocity, and the measured positions z_q = q + n_q. Why positions: the
    velocity noise seen through M(q) is what limits τ_ext's noise at a given
    bandwidth; the positions pin down the integral of v = M⁻¹·p, so the
    momentum drifts less between samples and τ_ext = ṗ − u is less noisy.

    Noise, from the measurement noise of the robot (defaults: the validation
    plant's σ_τ = 0.02 N·m, σ_v = 1e-3 rad/s and its 20-bit encoders):

    - momentum process noise per step Q_p = (h·σ_τm)²·I + σ_p²·h·I: the
      measured torque's noise integrated over one step, plus a model-error
      floor σ_p (``ekf_momentum_process_std``);
    - τ_ext random walk per step Q_τ = h·(σ_τ²·I + J₀ᵀ·W·J₀): a contact
      wrench on E that random-walks with intensities W = diag(σ_m² ×3,
      σ_f² ×3) (``ekf_moment_process_std``, ``ekf_force_process_std``), seen
      through the Jacobian J₀ at the start pose, plus a joint-space floor σ_τ
      (``ekf_torque_process_std``). σ_f sets the estimate's bandwidth;
    - position process noise per step σ_qp²·h·I (``ekf_position_process_std``);
    - measurement noise R = blockdiag(σ_v²·M₀·M₀ᵀ + σ_z²·I, σ_q²·I): the
      velocity noise seen through M₀ (start pose) plus a floor σ_z
      (``ekf_measurement_std``), and the position noise σ_q
      (``ekf_position_noise_std``).

    ``process_covariance``/``measurement_covariance`` replace Q/R (checked for
    symmetry and (semi-)definiteness).

    Start and cost: at the first valid measurement x = [M(q)·v; 0; (q)] and
    P is the steady-state posterior P∞ of (F, H, Q, R) (discrete algebraic
    Riccati equation), so the gain starts at its steady value. F, H, Q and R
    are constant (the position row's Jacobian uses M₀), so P stays at P∞ and
    the gain at K∞ = P⁻∞Hᵀ(HP⁻∞Hᵀ + R)⁻¹: while a flag in the Context says
    so, an update is x⁺ = f(x, u) + K∞·(z − H·f(x, u)) with no covariance
    algebra. A rejected measurement (NaN/inf) predicts only, which grows P:
    the flag drops and filterpy's ``ExtendedKalmanFilter`` (one object, mean
    and covariance restored from the Context before and written back after
    each step; its mean prediction is f) runs the full predict/update until P
    is back within 1e-9 (relative) of P∞. Extra outputs: the covariance of
    τ_ext (nv·nv, row-major) and of F_E_W (36, row-major, A·Σ_τ·Aᵀ with A the
    damped pseudo-inverse).
    """

    def __init__(
        self,
        *,
        plant: MultibodyPlant,
        frame_E: Frame,
        config: ObserverConfig | None = None,
        robot_instance: ModelInstanceIndex | None = None,
        process_covariance: np.ndarray | None = None,
        measurement_covariance: np.ndarray | None = None,
    ) -> None:
        """See the class docstring.

        Args:
            plant: finalized MultibodyPlant whose model the filter predicts with.
            frame_E: frame where the wrench is reported.
            config: periods, noise levels, pinv damping.
            robot_instance: restrict q, v to this model instance.
            process_covariance: optional (n, n) per-step Q, PSD (n = state size).
            measurement_covariance: optional (m, m) R, positive definite
                (m = nv, or 2·nv with positions).
        """
        self._Q_override = process_covariance
        self._R_override = measurement_covariance
        super().__init__(plant=plant, frame_E=frame_E, config=config, robot_instance=robot_instance)
        nv = self._nv
        F, B, self._H = model_matrices(nv, self._config.period, self._M0_inv)
        self._n = F.shape[0]
        self._ekf = NonlinearPredictEkf(self._n, self._H.shape[0], self._predict_mean)
        self._ekf.F, self._ekf.B = F, B
        self._ekf.Q = self._Q
        self._ekf.R = self._R
        self._P0 = steady_state_posterior(F, self._H, self._Q, self._R)
        prior = F @ self._P0 @ F.T + self._Q
        innovation = self._H @ prior @ self._H.T + self._R
        self._K_ss = np.linalg.solve(innovation, self._H @ prior).T
        self._cov_tau_ss = self._P0[nv : 2 * nv, nv : 2 * nv].copy()
        self._P0_tol = 1e-9 * float(np.max(np.abs(self._P0)))
        H = self._H
        self._H_of = lambda _x: H
        self._h_of = lambda x: H @ x
        self.DeclareVectorOutputPort(
            "tau_ext_covariance_estimated",
            nv * nv,
            self._calc_tau_ext_covariance_estimated,
            {self.xd_ticket()},
        )
        self.DeclareVectorOutputPort(
            "F_E_W_covariance_estimated",
            36,
            self._calc_F_E_W_covariance_estimated,
            {self.xd_ticket()},
        )

    @property
    def uses_positions(self) -> bool:
        """True when q is part of the state and the measurement."""
        return self._M0_inv is not None

    @property
    def steady_state_gain(self) -> np.ndarray:
        """(n, m) Kalman gain K∞ at the steady-state covariance."""
        return self._K_ss.copy()

    @property
    def steady_state_covariance(self) -> np.ndarray:
        """(n, n) steady-state posterior covariance P∞."""
        return self._P0.copy()

    @property
    def noise_covariances(self) -> tuple[np.ndarray, np.ndarray]:
        """(Q (n, n) per step, R (m, m)) the filter uses."""
        return self._Q.copy(), self._R.copy()

    @property
    def model(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, B, H) of the covariance propagation (see :mod:`.ekf_model`)."""
        return self._ekf.F.copy(), self._ekf.B.copy(), self._H.copy()

    def _declare_filter_state(self) -> None:
        nv, c = self._nv, self._config
        q0 = self._terms.default_positions()
        M0 = self._terms.mass_matrix(q0)
        self._M0_inv = None
        if c.ekf_use_positions:
            if self._nq != nv:
                raise ValueError(
                    f"observer.ekf_use_positions needs nq == nv, got nq = {self._nq}, nv = {nv}"
                )
            self._M0_inv = np.linalg.inv(M0)
        m = nv if c.ekf_use_positions else 0
        n = 2 * nv + m
        if self._Q_override is None:
            Q = np.zeros((n, n))
            Q[: 2 * nv, : 2 * nv] = process_covariance(
                c.ekf_momentum_process_std, c.ekf_torque_process_std, nv, c.period
            )
            Q[:nv, :nv] += (c.period * c.ekf_torque_noise_std) ** 2 * np.eye(nv)
            J0 = self._terms.jacobian(q0)
            W = np.array([c.ekf_moment_process_std**2] * 3 + [c.ekf_force_process_std**2] * 3)
            Q[nv : 2 * nv, nv : 2 * nv] += c.period * (J0.T * W) @ J0
            Q[2 * nv :, 2 * nv :] += c.period * c.ekf_position_process_std**2 * np.eye(m)
            self._Q = 0.5 * (Q + Q.T)
        else:
            self._Q = check_covariance(self._Q_override, n, "process_covariance", definite=False)
        if self._R_override is None:
            R = np.zeros((nv + m, nv + m))
            R[:nv, :nv] = c.ekf_velocity_noise_std**2 * (M0 @ M0.T)
            R[:nv, :nv] += c.ekf_measurement_std**2 * np.eye(nv)
            R[nv:, nv:] = c.ekf_position_noise_std**2 * np.eye(m)
            self._R = 0.5 * (R + R.T)
        else:
            self._R = check_covariance(
                self._R_override, nv + m, "measurement_covariance", definite=True
            )
        self._x_index = self.DeclareDiscreteState(n)
        self._P_index = self.DeclareDiscreteState(n * n)
        # Covariance of the wrench, updated with the mean (needs J at the update's q).
        self._wrench_cov_index = self.DeclareDiscreteState(36)
        # 1.0 while P equals the steady-state P∞ (the fast update applies).
        self._steady_index = self.DeclareDiscreteState(1)

    def _predict_mean(self, x: np.ndarray, u_and_q) -> np.ndarray:
        """x⁻ = f(x, u) (see the class docstring).

        Args:
            x: (n,) state.
            u_and_q: (u (nv,), q_m (nq,) or None): the input and the positions
                the mass matrix of the q row is evaluated at. Drake's discrete
                plant steps q_k = q_{k-1} + h·v_k with p_k = M(q_k)·v_k, so the
                measured q_k of the update is the right one; without one (a
                rejected sample) the filter's own q̂ is used.
        """
        u, q_m = u_and_q
        nv, h = self._nv, self._config.period
        x = x.copy()
        x[:nv] += h * (np.ravel(u) + x[nv : 2 * nv])
        if self._M0_inv is not None:
            q = x[2 * nv :]
            mass = self._terms.mass_matrix(q if q_m is None else q_m)
            x[2 * nv :] = q + h * np.linalg.solve(mass, x[:nv])
        return x

    def _measurement(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return p if self._M0_inv is None else np.concatenate([p, q])

    def _restore(self, ctx: Context) -> None:
        n = self._n
        self._ekf.x = ctx.get_discrete_state(self._x_index).CopyToVector().reshape(n, 1)
        self._ekf.P = ctx.get_discrete_state(self._P_index).CopyToVector().reshape(n, n)

    def _store(self, ds: DiscreteValues) -> None:
        ds.get_mutable_vector(self._x_index).SetFromVector(self._ekf.x.ravel())
        P = 0.5 * (self._ekf.P + self._ekf.P.T)
        steady = float(np.max(np.abs(P - self._P0))) <= self._P0_tol
        if steady:
            P = self._P0
        ds.get_mutable_vector(self._P_index).SetFromVector(P.ravel())
        ds.get_mutable_vector(self._steady_index).SetAtIndex(0, 1.0 if steady else 0.0)

    def _initialize(self, ds: DiscreteValues, p: np.ndarray, A: np.ndarray, q: np.ndarray) -> None:
        x = np.concatenate([p, np.zeros(self._nv)])
        if self._M0_inv is not None:
            x = np.concatenate([x, q])
        ds.get_mutable_vector(self._x_index).SetFromVector(x)
        ds.get_mutable_vector(self._P_index).SetFromVector(self._P0.ravel())
        ds.get_mutable_vector(self._steady_index).SetAtIndex(0, 1.0)
        ds.get_mutable_vector(self._wrench_cov_index).SetFromVector(
            (A @ self._cov_tau_ss @ A.T).ravel()
        )

    def _correct(
        self,
        ctx: Context,
        ds: DiscreteValues,
        p: np.ndarray,
        u: np.ndarray,
        A: np.ndarray,
        q: np.ndarray,
    ) -> np.ndarray:
        nv = self._nv
        z = self._measurement(p, q)
        if ctx.get_discrete_state(self._steady_index).GetAtIndex(0) > 0.5:
            x = self._predict_mean(ctx.get_discrete_state(self._x_index).CopyToVector(), (u, q))
            x += self._K_ss @ (z - self._H @ x)
            ds.get_mutable_vector(self._x_index).SetFromVector(x)
            cov_tau = self._cov_tau_ss
        else:
            self._restore(ctx)
            self._ekf.predict((u, q))
            self._ekf.update(z.reshape(-1, 1), self._H_of, self._h_of)
            self._store(ds)
            x = self._ekf.x.ravel()
            cov_tau = self._ekf.P[nv : 2 * nv, nv : 2 * nv]
        ds.get_mutable_vector(self._wrench_cov_index).SetFromVector((A @ cov_tau @ A.T).ravel())
        return x[nv : 2 * nv].copy()

    def _predict_only(self, ctx: Context, ds: DiscreteValues, u: np.ndarray) -> None:
        self._restore(ctx)
        self._ekf.predict((u, None))
        self._store(ds)

    def _calc_tau_ext_covariance_estimated(self, ctx: Context, output: BasicVector) -> None:
        nv, n = self._nv, self._n
        P = ctx.get_discrete_state(self._P_index).get_value().reshape(n, n)
        output.SetFromVector(P[nv : 2 * nv, nv : 2 * nv].ravel())

    def _calc_F_E_W_covariance_estimated(self, ctx: Context, output: BasicVector) -> None:
        output.SetFromVector(ctx.get_discrete_state(self._wrench_cov_index).get_value())
