"""Admittance (position-based impedance) for the 6-axis micro stage.

A virtual mass–spring–damper per stage joint (x, y, z in m; rx, ry, rz in rad):

    M ẍ + D ẋ + K (x − x_desired) = f_ext

(``gains.reference`` "spring"; with "feedforward" the command is
x_desired + e and the same law acts on the compliant offset e alone,
M ë + D ė + K e = f_ext, so a target step is executed at once and the
command's displacement per period is bounded by ``max_speed``·h),
advanced once per control period h, with the speed clamped to ``max_speed``
and the command quantised to the stage resolution (seed 000: 1 µm, 0.02°).
``gains.discretization`` picks the step:

- "semi_implicit": symplectic Euler, ẋ⁺ = ẋ + h/M·(f − Dẋ − K(x − x_d)),
  x⁺ = x + h·ẋ⁺; stable in free space only for ω·h and d·h/M below the
  bounds of :mod:`.limits` (checked at construction);
- "exact": zero-order hold on f_ext and x_d over the period, so
  [e; ẋ]⁺ = Φ [e; ẋ] + Γ f with e = x − x_d, Φ = exp(A h) and
  Γ = ∫₀ʰ exp(A s) ds·B for A = [[0, 1], [−K/M, −D/M]], B = [0; 1/M] per
  joint (one matrix exponential per joint, computed once per gains and
  period). Exact in free space at any h; the contact loop (f_ext fed back
  through the part's stiffness) still bounds h — see ``precise-insert
  analyze admittance``. The speed clamp bounds both |ẋ⁺| and the command's
  displacement |x⁺ − x| ≤ max_speed·h, as the Euler step does;
- "implicit": backward Euler with f_ext and x_d held,
  ẋ⁺ = (M ẋ + h (f − K (x − x_d))) / (M + h D + h² K), x⁺ = x + h·ẋ⁺
  (speed clamp on ẋ⁺ as in the Euler step); unconditionally stable and
  dissipative in free space, the contact loop bounds h as for "exact".

Measured (issue 14, ``analysis_validate.admittance_case``: pressing the top
face with a 1 N push): the contact loop, not the free-space step, sets the
period. With the shipped gains the linear contact loop is unstable at every
period from 1 ms (the sim holds a limit cycle through the speed clamp and
the 1 µm quantum); its tail force swing is 0.4 N peak to peak for
semi_implicit and implicit at 2 ms, but 4.7–6 N for exact at 2 ms and
6–19 N for exact or implicit at 5–10 ms. Longer periods need the loop gain
k·h²/M kept (a larger virtual mass), not another step.
 f_ext is the contact wrench on the part mapped to the stage
joints as [f_x, f_y, f_z, τ_x, τ_y, τ_z] (forces in W; torques about Eo in
W: the stage's rotation axes pass near the part, so moment arms are
neglected, a documented approximation).
"""

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem

from precise_insert.configs.controllers import AdmittanceGains
from precise_insert.controllers.limits import MAX_DAMPING_H_OVER_I, MAX_OMEGA_H


def quantize(x: np.ndarray, resolution: np.ndarray) -> np.ndarray:
    """Round each joint command to its resolution (same units as x)."""
    return np.round(x / resolution) * resolution


def exact_coefficients(gains: AdmittanceGains, h: float) -> np.ndarray:
    """Per-joint zero-order-hold transition of the virtual mass–spring–damper.

    With e = x − x_d and A = [[0, 1], [−K/M, −D/M]], B = [0, 1/M]ᵀ, the
    block exponential exp([[A, B], [0, 0]]·h) = [[Φ, Γ], [0, 1]] gives
    [e; ẋ](t + h) = Φ [e; ẋ](t) + Γ f for f and x_d held over [t, t + h).

    Args:
        gains: AdmittanceGains (mass, stiffness, damping used).
        h: period, s (> 0).

    Returns:
        (6, 6) array, one row per joint: [Φ₁₁, Φ₁₂, Φ₂₁, Φ₂₂, Γ₁, Γ₂]
        (Φ₁₂ in s, Φ₂₁ in 1/s, Γ₁ in m/N or rad/(N·m), Γ₂ in m/(N·s) or
        rad/(N·m·s)).
    """
    from scipy.linalg import expm

    M, K, D = (np.asarray(getattr(gains, n), dtype=float) for n in ("mass", "stiffness", "damping"))
    out = np.empty((6, 6))
    for j in range(6):
        F = np.array([[0.0, 1.0, 0.0], [-K[j] / M[j], -D[j] / M[j], 1.0 / M[j]], [0.0, 0.0, 0.0]])
        E = expm(F * h)
        out[j] = [E[0, 0], E[0, 1], E[1, 0], E[1, 1], E[0, 2], E[1, 2]]
    return out


def admittance_step(
    x: np.ndarray,
    xd: np.ndarray,
    f_ext: np.ndarray,
    x_des: np.ndarray,
    gains: AdmittanceGains,
    h: float,
) -> tuple[np.ndarray, np.ndarray]:
    """One step of the virtual dynamics per ``gains.discretization`` (the analysis linearises it).

    Args:
        x: (6,) virtual position, m / rad.
        xd: (6,) virtual velocity, m/s / rad/s.
        f_ext: (6,) external joint-space force [f; τ], N / N·m.
        x_des: (6,) desired stage position.
        gains: AdmittanceGains.
        h: period, s.

    Returns:
        (x_next, xd_next), each (6,).
    """
    vmax = np.asarray(gains.max_speed, dtype=float)
    if gains.discretization == "exact":
        return _exact_step(x, xd, f_ext, x_des, exact_coefficients(gains, h), vmax, h)
    M, K, D = (np.asarray(getattr(gains, n), dtype=float) for n in ("mass", "stiffness", "damping"))
    if gains.discretization == "implicit":
        return _implicit_step(x, xd, f_ext, x_des, h / (M + h * D + h * h * K), M, K, vmax, h)
    return _step(x, xd, f_ext, x_des, h / M, K, D, vmax, h)


def _step(x, xd, f_ext, x_des, h_over_m, K, D, vmax, h):
    xd_next = np.clip(xd + h_over_m * (f_ext - D * xd - K * (x - x_des)), -vmax, vmax)
    return x + h * xd_next, xd_next


def _implicit_step(x, xd, f_ext, x_des, h_over_den, M, K, vmax, h):
    # h_over_den = h / (M + h D + h² K); M ẋ / (…) = h_over_den · (M/h) ẋ
    xd_next = h_over_den * (M / h * xd + f_ext - K * (x - x_des))
    xd_next = np.clip(xd_next, -vmax, vmax)
    return x + h * xd_next, xd_next


def _exact_step(x, xd, f_ext, x_des, c, vmax, h):
    e = x - x_des
    e_next = c[:, 0] * e + c[:, 1] * xd + c[:, 4] * f_ext
    xd_next = c[:, 2] * e + c[:, 3] * xd + c[:, 5] * f_ext
    step = vmax * h
    dx = np.clip(e_next - e, -step, step)
    return x + dx, np.clip(xd_next, -vmax, vmax)


class StageAdmittanceController(LeafSystem):
    """Stage admittance: measured contact wrench → commanded stage position.

    .. pydrake_system::

        name: StageAdmittanceController
        input_ports:
        - F_E_W_measured
        - stage_position_desired (optional)
        output_ports:
        - stage_position_commanded

    ``F_E_W_measured``: 6, contact spatial force on the part about Eo in W,
    Drake order [τ; f] (N·m, N). ``stage_position_desired``: 6 joint targets
    (m, rad); unconnected = ``q0``. ``stage_position_commanded``: 6, the
    quantised virtual position, held over each period. State (Context): the
    virtual position and velocity, and the held command.

    Args:
        gains: AdmittanceGains.
        control_period: s.
        q0: (6,) initial stage position, m / rad.

    Raises:
        ValueError: bad gains or q0, or (semi_implicit only) ω·h / d·h/m above
            the discrete bound.
    """

    def __init__(self, *, gains: AdmittanceGains, control_period: float, q0) -> None:
        super().__init__()
        if not isinstance(gains, AdmittanceGains):
            raise TypeError(f"gains must be an AdmittanceGains, got {type(gains).__name__}")
        gains.validate()
        if not (isinstance(control_period, (int, float)) and 0 < control_period < np.inf):
            raise ValueError(f"control_period must be > 0 s, got {control_period!r}")
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (6,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"q0 must be 6 finite values, got {q0!r}")
        M = np.asarray(gains.mass, dtype=float)
        omega_h = float(np.max(np.sqrt(np.asarray(gains.stiffness) / M)) * control_period)
        dhm = float(np.max(np.asarray(gains.damping) / M) * control_period)
        # The exact and implicit steps are stable in free space at any period:
        # the Euler bounds are reported but not enforced (the contact loop
        # bounds the period instead).
        enforce = gains.discretization == "semi_implicit"
        if enforce and omega_h > MAX_OMEGA_H:
            raise ValueError(
                f"controller.admittance.stiffness violates the discrete-time bound: "
                f"ω·h = {omega_h:.3g} > {MAX_OMEGA_H} (semi_implicit step; "
                f"'exact' and 'implicit' have no free-space bound)"
            )
        if enforce and dhm > MAX_DAMPING_H_OVER_I:
            raise ValueError(
                f"controller.admittance.damping violates the discrete-time bound: "
                f"d·h/m = {dhm:.3g} > {MAX_DAMPING_H_OVER_I} (semi_implicit step; "
                f"'exact' and 'implicit' have no free-space bound)"
            )
        self.discrete_bound = {
            "omega_h": omega_h,
            "damping_h_over_inertia": dhm,
            "enforced": enforce,
        }
        self._gains, self._h, self._q0 = gains, float(control_period), q0
        self._res = np.asarray(gains.resolution, dtype=float)
        # Gains as arrays once (the update runs every period).
        self._disc = gains.discretization
        self._exact = exact_coefficients(gains, self._h) if self._disc == "exact" else None
        self._h_over_m = self._h / M
        self._K = np.asarray(gains.stiffness, dtype=float)
        self._Dv = np.asarray(gains.damping, dtype=float)
        self._vmax = np.asarray(gains.max_speed, dtype=float)
        self._M = M
        self._h_over_den = self._h / (M + self._h * self._Dv + self._h**2 * self._K)
        self._F_port = self.DeclareVectorInputPort("F_E_W_measured", 6)
        self._des_port = self.DeclareVectorInputPort("stage_position_desired", 6)
        self._feedforward = gains.reference == "feedforward"
        # spring: the virtual state [x, ẋ]; feedforward: the compliant offset [e, ė]
        self._x_index = self.DeclareDiscreteState(BasicVector(self._rest_state(q0)))
        self._out_index = self.DeclareDiscreteState(BasicVector(quantize(q0, self._res)))
        self.DeclarePeriodicDiscreteUpdateEvent(self._h, 0.0, self.calc_discrete_update)
        self.DeclareStateOutputPort("stage_position_commanded", self._out_index)

    def set_initial_state(self, context: Context, q0: np.ndarray) -> None:
        """Start at rest at ``q0`` in this system's ``context``.

        Sets the virtual position to ``q0`` with zero velocity and the held
        command to ``q0`` quantised to the stage resolution.

        Args:
            context: this system's Context (``GetMyMutableContextFromRoot``).
            q0: (6,) stage joint positions, m / rad.
        """
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (6,) or not np.all(np.isfinite(q0)):
            raise ValueError(f"q0 must be 6 finite values, got {q0!r}")
        context.SetDiscreteState(self._x_index, self._rest_state(q0))
        context.SetDiscreteState(self._out_index, quantize(q0, self._res))

    def _rest_state(self, q0: np.ndarray) -> np.ndarray:
        return np.zeros(12) if self._feedforward else np.concatenate([q0, np.zeros(6)])

    def calc_discrete_update(self, context, discrete_state) -> None:
        """The periodic update handler: the next virtual state and held command.

        What the Simulator runs every period; public so that its cost can be
        timed in isolation. Writes into ``discrete_state`` (from
        ``AllocateDiscreteVariables()``); ``context`` is this system's Context.
        """
        s = context.get_discrete_state(self._x_index).get_value()
        F = self._F_port.Eval(context)
        f_ext = F[[3, 4, 5, 0, 1, 2]]
        x_des = self._des_port.Eval(context) if self._des_port.HasValue(context) else self._q0
        for name, value in (("F_E_W_measured", F), ("stage_position_desired", x_des)):
            if not np.isfinite(value).all():  # stop with the reason; never pass NaN on
                raise RuntimeError(f"stage admittance: {name} is not finite: {value!r}")
        target = np.zeros(6) if self._feedforward else x_des  # the offset relaxes to 0
        if self._disc == "exact":
            x, xd = _exact_step(s[:6], s[6:], f_ext, target, self._exact, self._vmax, self._h)
        elif self._disc == "implicit":
            x, xd = _implicit_step(
                s[:6], s[6:], f_ext, target, self._h_over_den, self._M, self._K, self._vmax, self._h
            )
        else:
            x, xd = _step(
                s[:6], s[6:], f_ext, target, self._h_over_m, self._K, self._Dv, self._vmax, self._h
            )
        state = np.concatenate([x, xd])
        if not np.isfinite(state).all():
            raise RuntimeError(f"admittance state became non-finite: {x!r}")
        command = x
        if self._feedforward:  # x_d + e, moving at most max_speed·h per period
            held = context.get_discrete_state(self._out_index).get_value()
            step = self._vmax * self._h
            command = held + np.clip(x_des + x - held, -step, step)
        discrete_state.get_mutable_vector(self._x_index).SetFromVector(state)
        discrete_state.get_mutable_vector(self._out_index).SetFromVector(
            quantize(command, self._res))


def add_stage_admittance_controller(
    *, builder: DiagramBuilder, gains: AdmittanceGains, control_period: float, q0
) -> StageAdmittanceController:
    """Add a :class:`StageAdmittanceController` to ``builder`` (ports unconnected)."""
    return builder.AddSystem(
        StageAdmittanceController(gains=gains, control_period=control_period, q0=q0)
    )
