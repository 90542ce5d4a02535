"""Sampled-data loop algebra: lifted ZOH plant, discrete controller, sensor path, loop breaks.

The loop that the shipped controllers close in the simulation (and on a real
robot) is sampled: the controller samples the plant at t_k = k·h, computes its
command, and the command is held (zero-order hold). In Drake, the plant step
that starts at t_k reads the controller's output *before* the controller's
update at t_k (simultaneous discrete updates), so a command computed at t_k
acts from t_k + δ on (δ the plant step): one plant step of actuation latency.
With N = h/δ plant steps per control period the plant seen by the
controller is, lifted to the period h (Φ = e^{Aδ}, Γ = ∫₀^δ e^{Aτ}dτ B):

    x_{k+1} = Φᴺ x_k + Φᴺ⁻¹Γ u_{k−1} + (Σ_{j<N−1} Φʲ) Γ u_k + Γ_w(h) w_k

with u_{k−1} kept as the plant's "held" state. The contact force (and any
sensor/observer on it) is sampled at t_k and passes through a discrete
measurement path (pure delay, Butterworth filter, first-order observer lag)
before it reaches the controller.

Every block is a named ``control.StateSpace`` (dt = h); the closed loop and the
loop gain at a named break point come from ``control.interconnect`` by signal
name. The loop gain L is defined for negative feedback (closed loop 1/(1+L)),
so python-control's margins apply directly.
"""

import math
from dataclasses import dataclass

import control as ct
import numpy as np
import scipy.linalg


@dataclass(frozen=True)
class Timing:
    """Plant step δ and controller period h = N·δ, s."""

    plant_step: float
    control_period: float

    def __post_init__(self) -> None:
        for name in ("plant_step", "control_period"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite time > 0 s, got {v!r}")
        n = self.control_period / self.plant_step
        if abs(n - round(n)) > 1e-9 * max(1.0, n) or round(n) < 1:
            raise ValueError(
                f"plant_step {self.plant_step!r} s must divide control_period "
                f"{self.control_period!r} s a whole number of times"
            )

    @property
    def substeps(self) -> int:
        """N = h/δ."""
        return int(round(self.control_period / self.plant_step))


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (Φ, Γ) of ẋ = A x + B u over dt."""
    n, m = A.shape[0], B.shape[1]
    E = np.zeros((n + m, n + m))
    E[:n, :n], E[:n, n:] = A * dt, B * dt
    F = scipy.linalg.expm(E)
    return F[:n, :n], F[:n, n:]


DISCRETIZATIONS = ("zoh", "sap")


def semi_implicit_step(
    A: np.ndarray, A_implicit: np.ndarray, B: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """One step (Φ, Γ) of Drake's discrete scheme for x = [q; v] (nq = nv = n).

    v⁺ = v + dt (a_e(q, v) + a_i(q⁺, v⁺) + B u), q⁺ = q + dt v⁺, where the
    rows of ``A_implicit`` (the contact spring and the stage's PD actuators,
    which SAP treats implicitly) give a_i and the rest of A gives a_e
    (explicit, like the actuation and the arm's own dynamics).
    """
    n = A.shape[0] // 2
    Ae, Ai = A - A_implicit, A_implicit
    Kq, Kv = Ai[n:, :n], Ai[n:, n:]
    S = np.eye(n) - dt * Kv - dt * dt * Kq
    Mq = dt * (Ae[n:, :n] + Kq)
    Mv = np.eye(n) + dt * Ae[n:, n:]
    Sinv = np.linalg.inv(S)
    Vq, Vv, Vu = Sinv @ Mq, Sinv @ Mv, Sinv @ (dt * B[n:])
    Phi = np.block([[np.eye(n) + dt * Vq, dt * Vv], [Vq, Vv]])
    Gam = np.vstack([dt * Vu, Vu])
    return Phi, Gam


def names(prefix: str, count: int) -> list[str]:
    """``[prefix[0], ..., prefix[count-1]]`` (a single name when count is 1)."""
    return [prefix] if count == 1 else [f"{prefix}[{i}]" for i in range(count)]


def sampled_plant(
    *,
    A: np.ndarray,
    B_u: np.ndarray,
    B_w: np.ndarray,
    C: np.ndarray,
    timing: Timing,
    state_names: list[str],
    input_name: str,
    disturbance_name: str,
    output_names: list[str],
    name: str = "plant",
    discretization: str = "zoh",
    A_implicit: np.ndarray | None = None,
) -> ct.StateSpace:
    """Lifted discrete plant (dt = h) with ZOH and one plant step of actuation latency.

    Args:
        A: (nx, nx) continuous plant (environment spring included).
        B_u: (nx, nu) command input (torque or servo target).
        B_w: (nx, nw) external disturbance (force on E), held over h.
        C: (ny, nx) sampled outputs.
        timing: plant step and control period.
        state_names: nx names of the continuous states.
        input_name: prefix of the nu command inputs (the command computed at t_k).
        disturbance_name: prefix of the nw disturbance inputs.
        output_names: ny names.
        discretization: "zoh" (exact: the physical continuous plant) or "sap"
            (Drake's semi-implicit step, :func:`semi_implicit_step`, implicit in
            the ``A_implicit`` terms: what the simulation integrates).
        A_implicit: (nx, nx) implicit part of A for "sap".

    Returns:
        StateSpace with states [x; u_held], inputs [u; w], outputs y = C x.
    """
    nx, nu, nw = A.shape[0], B_u.shape[1], B_w.shape[1]
    N, delta, h = timing.substeps, timing.plant_step, timing.control_period
    if discretization not in DISCRETIZATIONS:
        raise ValueError(f"discretization must be one of {DISCRETIZATIONS}, got {discretization!r}")
    if discretization == "zoh":
        Phi, Gam = zoh(A, B_u, delta)
        _, G_w = zoh(A, B_w, h)
    else:
        Ai = np.zeros_like(A) if A_implicit is None else A_implicit
        Phi, Gam = semi_implicit_step(A, Ai, B_u, delta)
        _, Gw1 = semi_implicit_step(A, Ai, B_w, delta)
        G_w = sum((np.linalg.matrix_power(Phi, j) @ Gw1 for j in range(N)), np.zeros((nx, nw)))
    Phi_h = np.linalg.matrix_power(Phi, N)
    G_held = np.linalg.matrix_power(Phi, N - 1) @ Gam
    G_new = sum((np.linalg.matrix_power(Phi, j) @ Gam for j in range(N - 1)), np.zeros((nx, nu)))
    Ad = np.block([[Phi_h, G_held], [np.zeros((nu, nx)), np.zeros((nu, nu))]])
    Bd = np.block([[G_new, G_w], [np.eye(nu), np.zeros((nu, nw))]])
    Cd = np.hstack([C, np.zeros((C.shape[0], nu))])
    Dd = np.zeros((C.shape[0], nu + nw))
    return ct.ss(
        Ad,
        Bd,
        Cd,
        Dd,
        h,
        states=list(state_names) + names(f"{input_name}_held", nu),
        inputs=names(input_name, nu) + names(disturbance_name, nw),
        outputs=list(output_names),
        name=name,
    )


def measurement_path(
    *,
    dt: float,
    delay_steps: int = 0,
    filter_tf: tuple[np.ndarray, np.ndarray] | None = None,
    input_name: str,
    output_name: str,
    name: str = "sensor",
) -> ct.StateSpace:
    """Discrete SISO path: z^-delay_steps · filter(z) (identity if neither).

    Args:
        dt: sample period, s.
        delay_steps: whole samples of latency, >= 0.
        filter_tf: (num, den) of a discrete filter in z (descending powers).
    """
    if isinstance(delay_steps, bool) or not isinstance(delay_steps, int) or delay_steps < 0:
        raise ValueError(f"delay_steps must be an integer >= 0, got {delay_steps!r}")
    path = ct.tf([1.0], [1.0], dt)
    if delay_steps:
        path = path * ct.tf([1.0], [1.0] + [0.0] * delay_steps, dt)
    if filter_tf is not None:
        path = path * ct.tf(filter_tf[0], filter_tf[1], dt)
    ss = ct.ss(path)
    return ct.ss(
        ss.A,
        ss.B,
        ss.C,
        ss.D,
        dt,
        inputs=[input_name],
        outputs=[output_name],
        states=names(f"{name}_x", ss.nstates) if ss.nstates else [],
        name=name,
    )


def breaker(
    *,
    dt: float,
    b: np.ndarray,
    c: np.ndarray,
    signal: str,
    break_name: str,
    name: str = "break",
) -> ct.StateSpace:
    """Static block opening the loop at the scalar s = c·u of a vector signal u.

    Inputs [u_in (n); s_in]; outputs [u (n) = (I − b c) u_in + b s_in; s_out = c·u_in].
    With s_in = s_out it is the identity, so the loop is unchanged when closed.

    Args:
        b: (n,) direction in which the scalar enters u (c·b must be 1).
        c: (n,) row extracting the scalar from u.
        signal: prefix of the vector signal u (n entries).
        break_name: name of the scalar; inputs ``{break_name}_in``, output ``break_name``.
    """
    b, c = np.asarray(b, dtype=float).ravel(), np.asarray(c, dtype=float).ravel()
    n = b.size
    if c.size != n or abs(float(c @ b) - 1.0) > 1e-6:
        raise ValueError(f"break directions must satisfy c·b = 1, got {float(c @ b)!r}")
    D = np.zeros((n + 1, n + 1))
    D[:n, :n] = np.eye(n) - np.outer(b, c)
    D[:n, n] = b
    D[n, :n] = c
    return ct.ss(
        np.zeros((0, 0)),
        np.zeros((0, n + 1)),
        np.zeros((n + 1, 0)),
        D,
        dt,
        inputs=names(f"{signal}_raw", n) + [f"{break_name}_in"],
        outputs=names(signal, n) + [break_name],
        name=name,
    )


def rename_inputs(sys: ct.StateSpace, mapping: dict[str, str]) -> ct.StateSpace:
    """Copy of ``sys`` with inputs renamed (signal name → new name)."""
    inputs = [mapping.get(s, s) for s in sys.input_labels]
    return ct.ss(
        sys.A,
        sys.B,
        sys.C,
        sys.D,
        sys.dt,
        inputs=inputs,
        outputs=list(sys.output_labels),
        states=list(sys.state_labels),
        name=sys.name,
    )


def rename_outputs(sys: ct.StateSpace, mapping: dict[str, str]) -> ct.StateSpace:
    """Copy of ``sys`` with outputs renamed (signal name → new name)."""
    outputs = [mapping.get(s, s) for s in sys.output_labels]
    return ct.ss(
        sys.A,
        sys.B,
        sys.C,
        sys.D,
        sys.dt,
        inputs=list(sys.input_labels),
        outputs=outputs,
        states=list(sys.state_labels),
        name=sys.name,
    )


def spectral_radius(sys: ct.StateSpace) -> float:
    """max |eig(A)| of a discrete system (0 for a static one)."""
    return float(np.abs(np.linalg.eigvals(sys.A)).max()) if sys.nstates else 0.0


@dataclass
class Margins:
    """Classical margins of a SISO loop gain L (negative feedback).

    Attributes:
        gain_margin_db: 20 log10 of the smallest gain factor > 1 that makes
            the loop marginal (None: no phase crossover); negative when the
            loop at gain 1 is already beyond it.
        phase_margin_deg: 180° + ∠L at the gain crossover, degrees (None: no crossover).
        gain_crossover_rad_s: ω at |L| = 1, rad/s.
        phase_crossover_rad_s: ω at ∠L = −180°, rad/s.
        stability_margin: min |1 + L(e^{jωh})| (distance to −1).
    """

    gain_margin_db: float | None
    phase_margin_deg: float | None
    gain_crossover_rad_s: float | None
    phase_crossover_rad_s: float | None
    stability_margin: float | None


def _finite(x) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def frequency_response(L: ct.StateSpace, omegas: np.ndarray) -> np.ndarray:
    """(k,) complex L(e^{jωh}) (discrete) or L(jω) (continuous) of a SISO state space."""
    omegas = np.asarray(omegas, dtype=float)
    s = np.exp(1j * omegas * L.dt) if L.isdtime(strict=True) else 1j * omegas
    n = L.nstates
    D = complex(np.asarray(L.D)[0, 0])
    if n == 0:
        return np.full(omegas.shape, D)
    A, B, C = (np.asarray(m, dtype=complex) for m in (L.A, L.B, L.C))
    M = s[:, None, None] * np.eye(n)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B, (s.size, n, 1)))
    return (C[None] @ X)[:, 0, 0] + D


def _refine(f, a: float, b: float) -> float:
    from scipy.optimize import brentq

    return float(brentq(f, a, b, xtol=1e-12 * max(b, 1.0), maxiter=200))


def loop_margins(L: ct.StateSpace, *, points: int = 6000, omega_min: float = 1e-4) -> Margins:
    """Margins of a SISO loop gain L (negative feedback), from a dense frequency grid.

    Every gain crossover (|L| = 1) and phase crossover (∠L = −180°) between
    ``omega_min`` and Nyquist π/h (discrete; 1e6 rad/s continuous) is located on
    a log grid and refined by Brent's method; a discrete L(−1) < 0 counts as a
    phase crossover at Nyquist. Phase margin: the smallest
    180° + ∠L over the gain crossovers. Gain margin: at the phase crossovers
    with −1 < Re L < 0, the smallest factor −1/Re L > 1 (upward margin);
    where there is none but some crossover has Re L < −1, the largest factor
    below 1 (negative dB: the gain must drop by that much to reach the
    stability boundary); None when L never crosses −180°.
    """
    if L.ninputs != 1 or L.noutputs != 1:
        raise ValueError(f"loop gain must be SISO, got {L.noutputs}x{L.ninputs}")
    w_hi = math.pi / L.dt * (1 - 1e-9) if L.isdtime(strict=True) else 1e6
    w = np.geomspace(omega_min, w_hi, points)
    g = frequency_response(L, w)
    logmag = np.log(np.maximum(np.abs(g), 1e-300))

    def f_mag(x):
        return float(np.log(max(abs(frequency_response(L, [x])[0]), 1e-300)))

    def f_im(x):
        return float(frequency_response(L, [x])[0].imag)

    gain_x = [_refine(f_mag, w[i], w[i + 1]) for i in np.flatnonzero(np.diff(np.sign(logmag)))]
    im = g.imag
    phase_x = [
        _refine(f_im, w[i], w[i + 1])
        for i in np.flatnonzero(np.diff(np.sign(im)) != 0)
        if (g[i].real + g[i + 1].real) < 0
    ]
    if L.isdtime(strict=True):  # L(e^{jπ}) = L(−1) is real: a phase crossover if negative
        nyq = frequency_response(L, [math.pi / L.dt])[0]
        if nyq.real < 0 and abs(nyq.imag) <= 1e-9 * max(abs(nyq.real), 1e-300):
            phase_x.append(math.pi / L.dt)
    pm, wgc = None, None
    for x in gain_x:
        v = frequency_response(L, [x])[0]
        margin = 180.0 + math.degrees(math.atan2(v.imag, v.real))
        margin = (margin + 180.0) % 360.0 - 180.0
        if pm is None or abs(margin) < abs(pm):
            pm, wgc = margin, x
    up, down = [], []
    for x in phase_x:
        re = frequency_response(L, [x])[0].real
        if -1.0 < re < 0.0:
            up.append((-1.0 / re, x))
        elif re <= -1.0:
            down.append((-1.0 / re, x))
    gm, wpc = min(up) if up else (max(down) if down else (None, None))
    return Margins(
        gain_margin_db=None if gm is None else 20.0 * math.log10(gm),
        phase_margin_deg=pm,
        gain_crossover_rad_s=wgc,
        phase_crossover_rad_s=wpc,
        stability_margin=float(np.abs(1.0 + g).min()),
    )
