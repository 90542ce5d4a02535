"""Nominal controller and decaying blend (seed 002, eqs 7–8).

    a_ct = P_t + clip(P_gc − P_t)                     (eq 8)
    a′_t = (1 − λ_t) a_t + λ_t a_ct,  λ_t = max(0, (T − t)/T)   (eq 7)

P_t is the measured position of E, P_gc the assumed goal, a_t the residual
(learned) action, a′_t the reference sent to the impedance controller. The
paper works in the hanger frame; here every position is in W (pass a goal
guess in W) and the clip acts along the desired orientation's axes R_WD,
which the wiring sets to the hole frame's (lateral, lateral, approach).
With ``BlendConfig.horizon_steps`` = T > 0 (seed 002: "reduced at each time
step linearly", T = 100 actions at 15 Hz) t counts actions:
λ_k = max(0, 1 − k/T) for the k-th action, held over that action; with
``horizon_steps`` = 0, t counts seconds from the episode start, sampled at the
control period, and λ falls from 1 to 0 over ``horizon`` s.
"""

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from precise_insert.configs.controllers import BlendConfig


def hole_axes(R_WH: RotationMatrix | None) -> np.ndarray | None:
    """R_WH as a (3, 3) array for :func:`nominal_action`, or None when it is the identity."""
    if R_WH is None:
        return None
    R = np.array(R_WH.matrix(), dtype=float)
    return None if np.array_equal(R, np.eye(3)) else R


def nominal_action(p_t: np.ndarray, p_goal: np.ndarray, clip: np.ndarray,
                   R_WH: np.ndarray | None = None) -> np.ndarray:
    """Eq 8: P_t + clip(P_gc − P_t, −clip, clip); all (3,), m, in W.

    The clip acts along the hole frame's axes (lateral, lateral, approach):
    ``R_WH`` is H's orientation in W as :func:`hole_axes` gives it, computed
    once by the caller (None = W's axes, the unrotated frame of every preset);
    the error is clipped in H and mapped back.
    """
    clip = np.asarray(clip, dtype=float)
    if R_WH is None:
        return p_t + np.clip(p_goal - p_t, -clip, clip)
    return p_t + R_WH @ np.clip(R_WH.T @ (p_goal - p_t), -clip, clip)


def blend_weight(t: float, horizon: float) -> float:
    """λ_t = max(0, (T − t)/T) (eq 7), t and T in s."""
    if horizon <= 0:
        raise ValueError(f"horizon must be > 0 s, got {horizon!r}")
    return max(0.0, (horizon - t) / horizon)


def step_blend_weight(t: float, action_period: float, horizon_steps: int) -> float:
    """λ_k = max(0, 1 − k/T) for the action k = ⌊t / action_period⌋ running at t.

    Args:
        t: time since the episode start, s (>= 0).
        action_period: duration of one action, s (> 0).
        horizon_steps: T, actions (>= 1).
    """
    if not action_period > 0:
        raise ValueError(f"action_period must be > 0 s, got {action_period!r}")
    if isinstance(horizon_steps, bool) or not isinstance(horizon_steps, int) or horizon_steps < 1:
        raise ValueError(f"horizon_steps must be an integer >= 1, got {horizon_steps!r}")
    # The blend updates on control ticks, which land on action boundaries up to
    # rounding: a tick within 1e-6 of a period belongs to the action it starts.
    k = math.floor(t / action_period + 1e-6)
    return max(0.0, 1.0 - k / horizon_steps)


def blended_action(a_t: np.ndarray, a_ct: np.ndarray, t: float, horizon: float) -> np.ndarray:
    """Eq 7: (1 − λ_t) a_t + λ_t a_ct."""
    lam = blend_weight(t, horizon)
    return (1.0 - lam) * np.asarray(a_t, dtype=float) + lam * np.asarray(a_ct, dtype=float)


def _goal_vector(p_goal, name: str = "p_goal") -> np.ndarray:
    try:
        goal = np.asarray(p_goal, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be 3 numbers (m), got {p_goal!r}") from None
    if goal.shape != (3,) or not np.all(np.isfinite(goal)):
        raise ValueError(f"{name} must be 3 finite values (m), got {p_goal!r}")
    return goal


class DecayingBlend(LeafSystem):
    """Nominal controller + decaying blend as a Drake system.

    .. pydrake_system::

        name: DecayingBlend
        input_ports:
        - X_WE_measured
        - residual_desired (optional)
        output_ports:
        - X_WE_desired
        - blend_weight_commanded

    ``X_WE_measured``: abstract RigidTransform (P_t = its translation, m).
    ``residual_desired``: 3, the residual action a_t, a position in W, m;
    unconnected = a_ct (the blend then returns the nominal action).
    ``X_WE_desired``: abstract RigidTransform with translation a′_t and the
    fixed rotation ``R_WD``. ``blend_weight_commanded``: 1, λ_t. Both are
    held in the Context's discrete state, updated every control period.

    The assumed goal P_gc is a numeric Parameter of the Context (3, m, in W),
    so an environment re-samples it per episode with :meth:`set_goal`
    without rebuilding the diagram; the value given at construction is the
    default. :meth:`set_reference` starts the held ``X_WE_desired`` at a
    given position (e.g. the measured P_t at reset, so the first control
    period does not pull toward the default goal).

    Args:
        config: BlendConfig (goal_guess must be set, or pass ``p_goal``).
        control_period: s.
        R_WD: desired orientation of E.
        p_goal: (3,) default goal guess P_gc in W, m; overrides ``config.goal_guess``.
        t0: episode start time, s.
    """

    def __init__(
        self,
        *,
        config: BlendConfig,
        control_period: float,
        R_WD: RotationMatrix,
        p_goal=None,
        t0: float = 0.0,
    ) -> None:
        super().__init__()
        if not isinstance(config, BlendConfig):
            raise TypeError(f"config must be a BlendConfig, got {type(config).__name__}")
        config.validate()
        if config.decay and config.horizon_steps > 0 and not config.action_period > 0:
            raise ValueError(
                "controller.blend.action_period must be > 0 s when horizon_steps > 0 "
                f"(an env fills it in with its policy period), got {config.action_period!r}"
            )
        goal = _goal_vector(config.goal_guess if p_goal is None else p_goal)
        if not (isinstance(control_period, (int, float)) and 0 < control_period < np.inf):
            raise ValueError(f"control_period must be > 0 s, got {control_period!r}")
        if not isinstance(R_WD, RotationMatrix):
            raise TypeError(f"R_WD must be a RotationMatrix, got {type(R_WD).__name__}")
        if not (isinstance(t0, (int, float)) and np.isfinite(t0)):
            raise ValueError(f"t0 must be a finite time, s, got {t0!r}")
        self._cfg, self._R, self._t0 = config, R_WD, float(t0)
        self._clip_axes = hole_axes(R_WD)  # R_WD = R_WH (wiring): eq 8 clips along H
        self._clip = np.asarray(config.clip, dtype=float)
        self._X_port = self.DeclareAbstractInputPort(
            "X_WE_measured", AbstractValue.Make(RigidTransform())
        )
        self._a_port = self.DeclareVectorInputPort("residual_desired", 3)
        self._goal_index = self.DeclareNumericParameter(BasicVector(goal.copy()))
        self._p_index = self.DeclareDiscreteState(BasicVector(goal.copy()))
        self._lam_index = self.DeclareDiscreteState(BasicVector([1.0]))
        self.DeclarePeriodicDiscreteUpdateEvent(control_period, 0.0, self._update)
        self.DeclareAbstractOutputPort(
            "X_WE_desired",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_X_WE_desired,
            prerequisites_of_calc={self.discrete_state_ticket(self._p_index)},
        )
        self.DeclareStateOutputPort("blend_weight_commanded", self._lam_index)

    def get_goal(self, context) -> np.ndarray:
        """(3,) assumed goal P_gc in W held in ``context`` (this system's context), m."""
        return context.get_numeric_parameter(self._goal_index).get_value().copy()

    def set_goal(self, context, p_goal) -> None:
        """Set the assumed goal P_gc (3, m, in W) in ``context`` (this system's context).

        Raises:
            ValueError: ``p_goal`` is not 3 finite values.
        """
        goal = _goal_vector(p_goal)
        context.get_mutable_numeric_parameter(self._goal_index).SetFromVector(goal)

    def set_reference(self, context, p_WE) -> None:
        """Set the held desired position a′ (3, m, in W) in ``context``."""
        context.SetDiscreteState(self._p_index, _goal_vector(p_WE, "p_WE"))

    def _update(self, context, discrete_state) -> None:
        p_t = self._X_port.Eval(context).translation()
        goal = context.get_numeric_parameter(self._goal_index).get_value()
        a_ct = nominal_action(p_t, goal, self._clip, self._clip_axes)
        a_t = self._a_port.Eval(context) if self._a_port.HasValue(context) else a_ct
        for name, value in (("X_WE_measured", p_t), ("residual_desired", a_t)):
            if not np.isfinite(value).all():  # stop with the reason; never pass NaN on
                raise RuntimeError(f"decaying blend: {name} is not finite: {value!r}")
        t = context.get_time() - self._t0
        cfg = self._cfg
        if not cfg.decay:
            lam = 0.0
        elif cfg.horizon_steps > 0:
            lam = step_blend_weight(t, cfg.action_period, cfg.horizon_steps)
        else:
            lam = blend_weight(t, cfg.horizon)
        discrete_state.get_mutable_vector(self._p_index).SetFromVector(
            (1.0 - lam) * np.asarray(a_t, dtype=float) + lam * a_ct  # eq 7
        )
        discrete_state.get_mutable_vector(self._lam_index).SetFromVector([lam])

    def _calc_X_WE_desired(self, context, output) -> None:
        p = context.get_discrete_state(self._p_index).get_value()
        output.set_value(RigidTransform(self._R, p))


def add_decaying_blend(
    *,
    builder: DiagramBuilder,
    config: BlendConfig,
    control_period: float,
    R_WD: RotationMatrix,
    p_goal=None,
    t0: float = 0.0,
) -> DecayingBlend:
    """Add a :class:`DecayingBlend` to ``builder`` (ports unconnected)."""
    return builder.AddSystem(
        DecayingBlend(config=config, control_period=control_period, R_WD=R_WD, p_goal=p_goal, t0=t0)
    )
