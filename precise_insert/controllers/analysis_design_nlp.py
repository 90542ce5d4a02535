"""Robust gain design as a CasADi NLP (IPOPT): a sensitivity-peak bound over stiffness, frequency.

The sampled-data loop gain L(e^{jωh}; g, k) of :mod:`.analysis_loop` is a
smooth function of the controller gains g at a fixed frequency ω and contact
stiffness k. Only the controller depends on g: the lifted plant, the force
path and the break directions are built numerically once per stiffness
(:func:`loop_case`), the controller's discrete law is a CasADi expression of
the searched gains (:func:`symbolic_law`), and the loop-gain matrices are
composed symbolically (:func:`loop_matrices`). L(e^{jωh}) comes from the real
2N×2N solve [[cI − A, −sI], [sI, cI − A]] [x_r; x_i] = [B; 0] (z = c + js),
so IPOPT gets exact derivatives by algorithmic differentiation.

The NLP (Åström–Hägglund's MIGO, with the loop's own sampled plant):

    minimise    J(p)                       p = log g (decision variables in log space)
    subject to  log |1 + L(e^{jω_i h}; g, k_j)|² ≥ −2 log M_s   every ω_i, k_j
                log g_lo ≤ p ≤ log g_hi    (:data:`~.analysis_design.BOUNDS`)
                semi-implicit admittance: ω_z·h ≤ 0.3, d_z·h/m_z ≤ 0.5 (its LeafSystem's bound)

with J = Σ (p − log g_shipped)² ("distance", default) or J = −log of the
performance figure ("performance": the hybrid's force-loop integral gain
k_i; the admittance's force-to-velocity gain 1/d_z, i.e. the force loop's
integral gain k_env/d_z; the impedance's stiffness S_zz), plus 1e-4 × the
distance to make the optimum unique in the gains the figure does not name.
|S| ≤ M_s at every frequency gives GM ≥ 20 log₁₀(M_s/(M_s − 1)) and
PM ≥ 2 asin(1/(2 M_s)) (M_s = 1.3: 12.7 dB and 45.2°).

The frequency grid is refined by constraint generation: after each solve the
sensitivity is evaluated on a dense grid and the frequencies where it
exceeds M_s are added (a few rounds). A smooth sensitivity bound does not
imply stability (Nyquist needs the encirclement count, and the loop gain
itself may be unstable), so IPOPT starts from an *admissible* point (closed
loop and loop gain stable at every stiffness: the shipped gains if they are,
else the best of seeded log-uniform draws), and every result is checked by
the exact sampled-data analysis (:meth:`~.analysis_design._Evaluator.rows`:
spectral radius < 1, loop gain stable, PM ≥ 45° and GM ≥ 6 dB at every
stiffness). A result that fails the check is reported with ``found: false``
and ``gains: None``; its values are kept under ``rejected``.

The controller laws (deviation variables, the notation of
:mod:`.analysis_linearize`):

- admittance: per joint, the step that ``gains.discretization`` selects
  (semi-implicit Euler, backward Euler, or the exact ZOH with a closed-form
  2×2 matrix exponential), written out in CasADi; the z joint's mass,
  damping and stiffness are the searched gains;
- hybrid: exactly affine in (k_p, d_f) in u and linear in k_i in the
  integrator update (ξ⁺ = ξ + h k_i e_f, unsaturated; the impedance axes'
  modal damping does not involve the searched gains), so the law is
  D(g) = D₀ + (k_p − k_p0) D_kp + (d_f − d_f0) D_df, B(g) = (k_i/k_i0) B₀,
  with the coefficient matrices taken from the LeafSystem's own numerical
  linearisation at the shipped gains and at two perturbed ones;
- impedance: u = −Jᵀ(S e + D_m V) + …; S_zz enters the q columns as
  −S_zz J_z Jᵀ_z and the z_des column as S_zz J_z; the modal damping
  D_m = 2ζ Λ^{1/2} sqrtm(Λ^{−1/2} S Λ^{−1/2}) Λ^{1/2} enters the v columns
  as −Jᵀ D_m J, the matrix square root by a Denman–Beavers iteration
  unrolled in CasADi (converged to rounding).

Tests check these symbolic matrices against :mod:`.analysis_linearize` at
several gains, and the composed L against :func:`~.analysis_loop.build_loop`.

Units: rad/s, s, N, N/m, kg; gains in the SI units of their dataclasses.
"""

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from precise_insert.controllers.analysis import SCENARIO_DISCRETIZATION, _task_force_dirs
from precise_insert.controllers.analysis_design import (
    BOUNDS,
    _Evaluator,
    _worst,
    gains_values,
    gains_with,
)
from precise_insert.controllers.analysis_linearize import (
    linearize_admittance,
    linearize_arm_controller,
)
from precise_insert.controllers.analysis_loop import loop_plant
from precise_insert.controllers.analysis_result import (
    REQUIRED_GAIN_MARGIN_DB,
    REQUIRED_PHASE_MARGIN_DEG,
)
from precise_insert.controllers.analysis_sampled import DISCRETIZATIONS, measurement_path
from precise_insert.controllers.limits import MAX_DAMPING_H_OVER_I, MAX_OMEGA_H

OBJECTIVES = ("distance", "performance")

#: Performance figure per controller: (gain, +1 to maximise it / −1 to maximise its inverse).
PERFORMANCE = {
    "hybrid": ("force_ki", 1.0, "force-loop integral gain k_i, 1/s"),
    "admittance": ("damping_z", -1.0, "force-to-velocity gain 1/d_z, m/(N·s)"),
    "impedance": ("stiffness_z", 1.0, "task stiffness S_zz, N/m"),
}
_BREAK = {"impedance": "command_z", "hybrid": "force_measured_z", "admittance": "force_measured_z"}
_REG = 1e-4  # weight of the distance term under the "performance" objective
_DB_ITERATIONS = 30  # Denman–Beavers iterations of the impedance's matrix square root


# --------------------------------------------------------------------------- controller laws
@dataclass
class SymbolicLaw:
    """A discrete controller law u = C ξ + D r, ξ⁺ = A ξ + B r as a CasADi function of gains.

    Attributes:
        names: searched gain names, the order of ``function``'s input vector.
        function: ca.Function g (len(names),) → (A, B, C, D), the matrices of
            :class:`~.analysis_linearize.LinearController`.
        input_names: signal names of r.
        uses_force: whether the law reads the measured force.
    """

    names: list[str]
    function: ca.Function
    input_names: list[str]
    uses_force: bool

    def numeric(self, values: dict) -> tuple[np.ndarray, ...]:
        """(A, B, C, D) as arrays at the gains ``values`` (name → value)."""
        g = [float(values[n]) for n in self.names]
        return tuple(np.array(m.full()) for m in self.function(g))


def _expm_2x2_terms(a, w2, h):
    """(e^{−ah} c, e^{−ah} s) with c = cosh(βh), s = sinh(βh)/β, β² = a² − ω² (any sign).

    The overdamped branch uses the two real roots (no overflow of cosh·e^{−ah});
    near β = 0 a Taylor series avoids the cancellation of sinh(βh)/β.
    """
    b2 = a * a - w2
    E = ca.exp(-a * h)
    x = b2 * h * h
    taylor_c = E * (1 + x / 2 + x * x / 24 + x * x * x / 720)
    taylor_s = E * h * (1 + x / 6 + x * x / 120 + x * x * x / 5040)
    beta = ca.sqrt(ca.fmax(b2, 1e-300))
    r1 = -w2 / (a + beta)  # slow root, −a + β computed without cancellation
    r2 = -(a + beta)
    over_c = 0.5 * (ca.exp(r1 * h) + ca.exp(r2 * h))
    over_s = (ca.exp(r1 * h) - ca.exp(r2 * h)) / (2 * beta)
    gam = ca.sqrt(ca.fmax(-b2, 1e-300))
    under_c = E * ca.cos(gam * h)
    under_s = E * ca.sin(gam * h) / gam
    small = ca.fabs(x) < 1e-6
    c = ca.if_else(small, taylor_c, ca.if_else(b2 > 0, over_c, under_c))
    s = ca.if_else(small, taylor_s, ca.if_else(b2 > 0, over_s, under_s))
    return c, s


def admittance_joint_step(m, d, k, h: float, discretization: str):
    """Coefficients of one joint's linear step: x⁺ = a11 x + a12 v + bf1 f + bz1 x_d, v⁺ = a21 ….

    Args:
        m, d, k: virtual mass, damping, stiffness (floats or CasADi SX).
        h: control period, s.
        discretization: ``AdmittanceGains.discretization``.

    Returns:
        (a11, a12, a21, a22, bf1, bf2, bz1, bz2): the law of
        :func:`~.admittance.admittance_step` without the speed clamp and quantum.
    """
    if discretization == "semi_implicit":
        a21, a22, bf2, bz2 = -h * k / m, 1 - h * d / m, h / m, h * k / m
        return 1 + h * a21, h * a22, a21, a22, h * bf2, bf2, h * bz2, bz2
    if discretization == "implicit":
        den = m + h * d + h * h * k
        a21, a22, bf2, bz2 = -h * k / den, m / den, h / den, h * k / den
        return 1 + h * a21, h * a22, a21, a22, h * bf2, bf2, h * bz2, bz2
    if discretization == "exact":
        a, w2 = d / (2 * m), k / m
        Ec, Es = _expm_2x2_terms(a, w2, h)
        p11, p12, p21, p22 = Ec + a * Es, Es, -w2 * Es, Ec - a * Es
        g1 = (-2 * a * p12 - (p22 - 1)) / (w2 * m)  # Γ = A⁻¹ (Φ − I) [0; 1/m]
        g2 = p12 / m
        return p11, p12, p21, p22, g1, g2, 1 - p11, -p21
    raise ValueError(f"discretization must be semi_implicit|implicit|exact, got {discretization!r}")


def admittance_law(lp, gains, control_period: float) -> SymbolicLaw:
    """The stage admittance's law (state [x_v; ẋ_v], output the next x_v), z joint searched."""
    gains.validate()
    names = list(BOUNDS["admittance"])
    g = ca.SX.sym("g", len(names))
    h, disc = float(control_period), gains.discretization
    M, K, Dv = (
        np.asarray(getattr(gains, f), dtype=float) for f in ("mass", "stiffness", "damping")
    )
    A = ca.SX.zeros(12, 12)
    BF = ca.SX.zeros(12, 1)
    Bz = ca.SX.zeros(12, 1)
    for j in range(6):
        if j == 2:
            m, d, k = g[0], g[1], g[2]
        else:
            m, d, k = ca.SX(M[j]), ca.SX(Dv[j]), ca.SX(K[j])
        a11, a12, a21, a22, bf1, bf2, bz1, bz2 = admittance_joint_step(m, d, k, h, disc)
        A[j, j], A[j, 6 + j], A[6 + j, j], A[6 + j, 6 + j] = a11, a12, a21, a22
        if j == 2:
            BF[j], BF[6 + j], Bz[j], Bz[6 + j] = bf1, bf2, bz1, bz2
    nx = lp.A.shape[0]
    B = ca.horzcat(ca.SX.zeros(12, nx), BF, Bz)
    C = A[:6, :]
    D = B[:6, :]
    fn = ca.Function("admittance_law", [g], [A, B, C, D])
    inputs = [f"y_{s}" for s in lp.state_names] + ["F_meas", "z_des"]
    return SymbolicLaw(names, fn, inputs, True)


def hybrid_law(model, lp, gains, control_period: float, *, preload: float) -> SymbolicLaw:
    """The hybrid's law, affine in (k_p, d_f) and linear in k_i (see the module docstring)."""
    names = list(BOUNDS["hybrid"])
    kp0, ki0, df0 = (float(getattr(gains, n)) for n in names)
    for n, v in zip(names, (kp0, ki0, df0), strict=True):
        if not v > 0:
            raise ValueError(f"controller.hybrid.{n} must be > 0 for the NLP design, got {v!r}")
    h = float(control_period)
    lc0 = linearize_arm_controller(model, lp, gains, h, preload=preload)
    f = 0.8  # perturbations toward smaller gains stay inside the LeafSystem's discrete bound
    lc_kp = linearize_arm_controller(
        model, lp, _replace(gains, force_kp=f * kp0), h, preload=preload
    )
    lc_df = linearize_arm_controller(
        model, lp, _replace(gains, force_damping=f * df0), h, preload=preload
    )
    D_kp = (lc_kp.D - lc0.D) / ((f - 1) * kp0)
    D_df = (lc_df.D - lc0.D) / ((f - 1) * df0)
    g = ca.SX.sym("g", 3)
    D = ca.DM(lc0.D) + (g[0] - kp0) * ca.DM(D_kp) + (g[2] - df0) * ca.DM(D_df)
    B = ca.DM(lc0.B) * (g[1] / ki0)
    fn = ca.Function("hybrid_law", [g], [ca.SX(ca.DM(lc0.A)), B, ca.SX(ca.DM(lc0.C)), D])
    return SymbolicLaw(names, fn, list(lc0.input_names), True)


def _replace(gains, **kw):
    import dataclasses

    return dataclasses.replace(gains, **kw)


def _sym_sqrt_inv(M: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w, V = np.linalg.eigh(0.5 * (M + M.T))
    return (V * np.sqrt(w)) @ V.T, (V / np.sqrt(w)) @ V.T


def sqrtm_spd(P, scale: float, iterations: int = _DB_ITERATIONS):
    """Principal square root of an SPD CasADi matrix by the Denman–Beavers iteration.

    ``scale`` (> 0, a number near the geometric mean of P's eigenvalues)
    conditions the start: sqrtm(P) = √scale · sqrtm(P/scale).
    """
    n = P.shape[0]
    eye = ca.SX.eye(n) if isinstance(P, ca.SX) else ca.DM.eye(n)
    Y, Z = P / scale, eye
    for _ in range(iterations):
        Yi, Zi = ca.solve(Y, eye), ca.solve(Z, eye)
        Y, Z = 0.5 * (Y + Zi), 0.5 * (Z + Yi)
    return math.sqrt(scale) * 0.5 * (Y + Y.T)


def impedance_law(model, lp, gains, control_period: float) -> SymbolicLaw:
    """The impedance's static law u = D r with S_zz and ζ symbolic (see the module docstring)."""
    if len(gains.damping):
        raise ValueError(
            "controller.impedance.damping must be empty (modal damping from damping_ratio) "
            f"for the NLP design, got {gains.damping!r}"
        )
    names = list(BOUNDS["impedance"])
    lc0 = linearize_arm_controller(model, lp, gains, float(control_period), preload=0.0)
    n = lp.B_u.shape[1]
    J = np.asarray(lp.J, dtype=float)
    Lam = np.linalg.inv(J @ np.linalg.solve(lp.M, J.T))
    Lh, Lih = _sym_sqrt_inv(Lam)
    S0 = np.array(gains.stiffness, dtype=float)
    s0, z0 = float(S0[5, 5]), float(gains.damping_ratio)
    P_rest = Lih @ (S0 - s0 * np.outer(np.eye(6)[5], np.eye(6)[5])) @ Lih
    w = Lih[:, 5]
    scale = float(np.exp(np.mean(np.log(np.linalg.eigvalsh(Lih @ S0 @ Lih)))))
    g = ca.SX.sym("g", 2)

    def modal(s, zeta):
        P = ca.SX(ca.DM(P_rest)) + s * ca.SX(ca.DM(np.outer(w, w)))
        return 2 * zeta * ca.mtimes([ca.DM(Lh), sqrtm_spd(P, scale), ca.DM(Lh)])

    J5 = J[5]
    D = ca.SX(ca.DM(lc0.D))
    iz = lc0.input_names.index("z_des")
    dDm = modal(ca.SX(s0), ca.SX(z0)) - modal(g[0], g[1])
    Dv = ca.mtimes([ca.DM(J.T), dDm, ca.DM(J)])
    D[:, n : 2 * n] = D[:, n : 2 * n] + Dv
    D[:, :n] = D[:, :n] - (g[0] - s0) * ca.DM(np.outer(J5, J5))
    D[:, iz] = D[:, iz] + (g[0] - s0) * ca.DM(J5)
    m = lc0.A.shape[0]
    fn = ca.Function(
        "impedance_law",
        [g],
        [ca.SX.zeros(m, m), ca.SX.zeros(m, D.shape[1]), ca.SX.zeros(n, m), D],
    )
    return SymbolicLaw(names, fn, list(lc0.input_names), False)


def symbolic_law(target: str, model, lp, gains, control_period: float, *, preload: float = 0.0):
    """The :class:`SymbolicLaw` of ``target`` about the scenario's equilibrium."""
    if target == "admittance":
        return admittance_law(lp, gains, control_period)
    if target == "hybrid":
        return hybrid_law(model, lp, gains, control_period, preload=preload)
    if target == "impedance":
        return impedance_law(model, lp, gains, control_period)
    raise ValueError(f"target must be one of {tuple(BOUNDS)}, got {target!r}")


def numeric_law(target: str, model, lp, gains, control_period: float, *, preload: float = 0.0):
    """The numerical linearisation of :mod:`.analysis_linearize` (what the symbolic law matches)."""
    if target == "admittance":
        return linearize_admittance(lp, gains, control_period)
    return linearize_arm_controller(model, lp, gains, control_period, preload=preload)


# --------------------------------------------------------------------------- loop composition
@dataclass
class LoopCase:
    """The gain-independent part of one sampled-data loop (one stiffness).

    Attributes:
        Ap, Bu: lifted plant (states [x; u_held]) and its command input.
        Cy: (2n, np) rows of the sampled plant state the law reads.
        Cf: (1, np) row of the contact force f_contact.
        sensor: (As, Bs, Cs, Ds) of the force path f_contact → F_meas, or None.
        break_point: "force_measured_z" or "command_z".
        b, c: break directions for "command_z" (else None).
        h: control period, s.
        k_env: stiffness, N/m.
    """

    Ap: np.ndarray
    Bu: np.ndarray
    Cy: np.ndarray
    Cf: np.ndarray
    sensor: tuple | None
    break_point: str
    b: np.ndarray | None
    c: np.ndarray | None
    h: float
    k_env: float = 0.0


def loop_case(
    lp, timing, *, uses_force: bool, measurement, break_point: str, break_dirs, discretization: str
) -> LoopCase:
    """Numerical plant, sensor and break of :func:`~.analysis_loop.build_loop` for ``lp``."""
    h = timing.control_period
    plant = loop_plant(lp, timing, discretization)
    nu = lp.B_u.shape[1]
    Ap, Bu, Cp = np.asarray(plant.A), np.asarray(plant.B)[:, :nu], np.asarray(plant.C)
    n2 = lp.A.shape[0]
    sensor = None
    if uses_force:
        s = measurement_path(
            dt=h,
            delay_steps=measurement.delay_steps,
            filter_tf=measurement.filter_tf,
            input_name="f_contact",
            output_name="F_meas",
        )
        sensor = tuple(np.asarray(m, dtype=float) for m in (s.A, s.B, s.C, s.D))
    b, c = (None, None) if break_dirs is None else (np.asarray(break_dirs[0]), break_dirs[1])
    return LoopCase(
        Ap=Ap,
        Bu=Bu,
        Cy=Cp[:n2],
        Cf=Cp[lp.output_names.index("f_contact")][None, :],
        sensor=sensor,
        break_point=break_point,
        b=b,
        c=None if c is None else np.asarray(c),
        h=h,
    )


def loop_matrices(case: LoopCase, law: SymbolicLaw, Ac, Bc, Cc, Dc):
    """(A_L, B_L, C_L, D_L) of the loop gain L (negative feedback) for CasADi or numeric laws.

    States [x_plant; ξ; sensor], as :func:`~.analysis_loop.build_loop` connects them.
    """
    names = law.input_names
    iy = [i for i, s in enumerate(names) if s.startswith("y_")]
    iF = names.index("F_meas") if "F_meas" in names else None
    npl, m = case.Ap.shape[0], Ac.shape[0]
    Ap, Bu, Cy, Cf = (ca.DM(x) for x in (case.Ap, case.Bu, case.Cy, case.Cf))
    if case.sensor is not None:
        As, Bs, Cs, Ds = (ca.DM(x) for x in case.sensor)
    else:
        As, Bs, Cs, Ds = ca.DM(0, 0), ca.DM(0, 1), ca.DM(1, 0), ca.DM(1, 1)
    ns = As.shape[0]
    Dcy, Bcy = Dc[:, iy], Bc[:, iy]
    z = ca.DM.zeros
    if case.break_point == "force_measured_z":
        if iF is None or case.sensor is None:
            raise ValueError("break_point 'force_measured_z' needs a law that reads a force")
        DcF, BcF = Dc[:, iF], Bc[:, iF]
        A = ca.vertcat(
            ca.horzcat(Ap + ca.mtimes([Bu, Dcy, Cy]), ca.mtimes(Bu, Cc), z(npl, ns)),
            ca.horzcat(ca.mtimes(Bcy, Cy), Ac, z(m, ns)),
            ca.horzcat(ca.mtimes(Bs, Cf), z(ns, m), As),
        )
        B = ca.vertcat(ca.mtimes(Bu, DcF), BcF, z(ns, 1))
        C = -ca.horzcat(ca.mtimes(Ds, Cf), z(1, m), Cs)
        return A, B, C, ca.DM.zeros(1, 1)
    if case.b is None:
        raise ValueError("break_point 'command_z' needs break directions (b, c)")
    b, c = ca.DM(case.b), ca.DM(case.c).T
    P = ca.DM.eye(Bu.shape[1]) - ca.mtimes(b, c)
    if iF is not None and case.sensor is not None:
        DcF, BcF = Dc[:, iF], Bc[:, iF]
        Kx = ca.mtimes(Dcy, Cy) + ca.mtimes([DcF, Ds, Cf])
        Ks = ca.mtimes(DcF, Cs)
        Bx = ca.mtimes(Bcy, Cy) + ca.mtimes([BcF, Ds, Cf])
        Bs_x = ca.mtimes(BcF, Cs)
    else:
        Kx, Ks = ca.mtimes(Dcy, Cy), z(Bu.shape[1], ns)
        Bx, Bs_x = ca.mtimes(Bcy, Cy), z(m, ns)
    BuP = ca.mtimes(Bu, P)
    A = ca.vertcat(
        ca.horzcat(Ap + ca.mtimes(BuP, Kx), ca.mtimes(BuP, Cc), ca.mtimes(BuP, Ks)),
        ca.horzcat(Bx, Ac, Bs_x),
        ca.horzcat(ca.mtimes(Bs, Cf), z(ns, m), As),
    )
    B = ca.vertcat(ca.mtimes(Bu, b), z(m, 1), z(ns, 1))
    C = -ca.mtimes(c, ca.horzcat(Kx, Cc, Ks))
    return A, B, C, ca.DM.zeros(1, 1)


def frequency_response_real(A, B, C, D, omegas, h: float):
    """(Re L, Im L) at z = e^{jωh} as CasADi expressions (real 2N×2N solves)."""
    N = A.shape[0]
    eye = ca.DM.eye(N)
    re, im = [], []
    for w in np.asarray(omegas, dtype=float):
        cz, sz = math.cos(w * h), math.sin(w * h)
        Mz = cz * eye - A
        M = ca.vertcat(ca.horzcat(Mz, -sz * eye), ca.horzcat(sz * eye, Mz))
        X = ca.solve(M, ca.vertcat(B, ca.DM.zeros(N, 1)), "lapacklu", {})
        re.append(ca.mtimes(C, X[:N]) + D)
        im.append(ca.mtimes(C, X[N:]))
    return ca.vertcat(*re), ca.vertcat(*im)


def numeric_response(A, B, C, D, omegas, h: float) -> np.ndarray:
    """(k,) complex L(e^{jωh}) of numeric loop matrices (batched complex solve)."""
    A, B, C = (np.asarray(x, dtype=float) for x in (A, B, C))
    zs = np.exp(1j * np.asarray(omegas, dtype=float) * h)
    N = A.shape[0]
    M = zs[:, None, None] * np.eye(N)[None] - A[None]
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (zs.size, N, 1)))
    return (C[None] @ X)[:, 0, 0] + float(np.asarray(D).ravel()[0])


# --------------------------------------------------------------------------- the NLP
@dataclass
class MsProblem:
    """A sensitivity-bounded design problem over loops that are CasADi functions of the gains.

    Attributes:
        names: gain names.
        lower, upper: (n,) gain bounds (> 0; the decision variables are log g).
        loops: one callable per loop (stiffness): gains MX (n,) → (A_L, B_L,
            C_L, D_L) of the discrete loop gain at period ``h``.
        h: sample period, s.
        objective: callable of the log-gains MX (n,) → scalar MX to minimise.
        linear: optional (G, ub): G @ log g ≤ ub.
        omega_min: lowest frequency of the grids, rad/s.
    """

    names: list[str]
    lower: np.ndarray
    upper: np.ndarray
    loops: list[Callable]
    h: float
    objective: Callable
    linear: tuple | None = None
    omega_min: float = 1e-4
    _numeric: list = field(default_factory=list, repr=False)

    def numeric_loops(self) -> list[ca.Function]:
        """One ca.Function gains → (A, B, C, D) per loop (built once)."""
        if not self._numeric:
            g = ca.MX.sym("g", len(self.names))
            self._numeric = [
                ca.Function(f"loop{i}", [g], list(f(g))) for i, f in enumerate(self.loops)
            ]
        return self._numeric

    def dense_grid(self, points: int = 4000) -> np.ndarray:
        """The check grid: log-spaced from ``omega_min`` to Nyquist π/h."""
        return np.geomspace(self.omega_min, math.pi / self.h, points)

    def nlp_grid(self, points: int) -> np.ndarray:
        """The starting grid of the NLP (log-spaced, Nyquist included)."""
        return np.geomspace(max(self.omega_min, 1e-5 * math.pi / self.h), math.pi / self.h, points)


def sensitivity_constraints(problem: MsProblem, grids: list[np.ndarray]) -> ca.Function:
    """ca.Function p = log g → g (Σ len(grids),): log |1 + L(e^{jωh})|² per grid frequency."""
    p = ca.MX.sym("p", len(problem.names))
    gains = ca.exp(p)
    out = []
    for f, grid in zip(problem.loops, grids, strict=True):
        A, B, C, D = f(gains)
        re, im = frequency_response_real(A, B, C, D, grid, problem.h)
        out.append(ca.log((1 + re) ** 2 + im**2))
    return ca.Function("sensitivity", [p], [ca.vertcat(*out)])


def loop_status(problem: MsProblem, gains: np.ndarray) -> dict:
    """Numeric: closed-loop and loop-gain spectral radii and min |1 + L| on the dense grid."""
    w = problem.dense_grid()
    rho_cl, rho_l, smin, worst = [], [], [], []
    for fn in problem.numeric_loops():
        A, B, C, D = (np.array(m.full()) for m in fn(gains))
        d = float(D.ravel()[0])
        Acl = A - B @ C / (1.0 + d)
        rho_cl.append(float(np.abs(np.linalg.eigvals(Acl)).max()) if A.size else 0.0)
        rho_l.append(float(np.abs(np.linalg.eigvals(A)).max()) if A.size else 0.0)
        r = np.abs(1.0 + numeric_response(A, B, C, D, w, problem.h))
        smin.append(float(r.min()))
        worst.append(r)
    return {"rho_closed": rho_cl, "rho_loop": rho_l, "min_return": smin, "_dense": worst}


def admissible(status: dict) -> bool:
    """Closed loop stable and loop gain stable (integrators allowed) at every loop."""
    return all(r < 1.0 - 1e-9 for r in status["rho_closed"]) and all(
        r < 1.0 + 1e-9 for r in status["rho_loop"]
    )


def solve_ms(
    problem: MsProblem,
    start: np.ndarray,
    *,
    ms: float = 1.3,
    grid_points: int = 40,
    rounds: int = 6,
    max_iter: int = 200,
) -> dict:
    """Solve the MIGO-type NLP from ``start`` (gains) with constraint generation on the grid.

    Returns:
        {"gains" (n,), "status", "success", "iterations" (IPOPT, summed over
        rounds), "objective", "rounds", "grid_sizes", "max_sensitivity" (dense
        grid, per loop), "wall_time_s"}.
    """
    t0 = time.perf_counter()
    lo, hi = np.log(problem.lower), np.log(problem.upper)
    p0 = np.clip(np.log(np.asarray(start, dtype=float)), lo, hi)
    grids = [problem.nlp_grid(grid_points) for _ in problem.loops]
    bound = -2.0 * math.log(ms)
    p = ca.MX.sym("p", len(problem.names))
    iterations, status, success, fval = 0, "not run", False, math.nan
    dense = problem.dense_grid()
    done = 0
    for _ in range(rounds):
        done += 1
        g_fn = sensitivity_constraints(problem, grids)
        g = g_fn(p)
        lbg = [bound] * g.shape[0]
        ubg = [math.inf] * g.shape[0]
        if problem.linear is not None:
            G, ub = problem.linear
            g = ca.vertcat(g, ca.mtimes(ca.DM(G), p))
            lbg += [-math.inf] * len(ub)
            ubg += list(ub)
        solver = ca.nlpsol(
            "ms_design",
            "ipopt",
            {"x": p, "f": problem.objective(p), "g": g},
            {
                "ipopt.print_level": 0,
                "print_time": False,
                "ipopt.sb": "yes",
                "ipopt.max_iter": max_iter,
                "ipopt.tol": 1e-9,
                "ipopt.constr_viol_tol": 1e-9,
                "ipopt.hessian_approximation": "limited-memory",
            },
        )
        sol = solver(x0=p0, lbx=lo, ubx=hi, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        iterations += int(stats.get("iter_count", 0))
        status, success = str(stats.get("return_status")), bool(stats.get("success"))
        fval = float(sol["f"])
        p0 = np.clip(np.array(sol["x"]).ravel(), lo, hi)
        st = loop_status(problem, np.exp(p0))
        added = False
        for i, r in enumerate(st["_dense"]):
            viol = np.flatnonzero(r < (1.0 / ms) * (1 - 1e-7))
            if viol.size:
                # the local minima of |1 + L| among the violating points
                idx = [
                    j
                    for j in viol
                    if (j == 0 or r[j] <= r[j - 1]) and (j == r.size - 1 or r[j] <= r[j + 1])
                ]
                near = np.clip(
                    np.concatenate([np.array(idx) + d for d in (-1, 0, 1)]), 0, r.size - 1
                )
                grids[i] = np.unique(np.concatenate([grids[i], dense[near]]))
                added = True
        if not added:
            break
    st = loop_status(problem, np.exp(p0))
    return {
        "gains": np.exp(p0),
        "status": status,
        "success": success,
        "iterations": iterations,
        "objective": fval,
        "rounds": done,
        "grid_sizes": [int(gr.size) for gr in grids],
        "max_sensitivity": [1.0 / s for s in st["min_return"]],
        "admissible": admissible(st),
        "wall_time_s": time.perf_counter() - t0,
    }


# --------------------------------------------------------------------------- scenarios
def _check_args(
    target, k_nominal, factor, samples, ms, objective, discretization, starts, grid_points
):
    if target not in BOUNDS:
        raise ValueError(f"target must be one of {tuple(BOUNDS)}, got {target!r}")
    if not (isinstance(k_nominal, (int, float)) and math.isfinite(k_nominal) and k_nominal > 0):
        raise ValueError(f"k_nominal must be a finite stiffness > 0 N/m, got {k_nominal!r}")
    if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor >= 1):
        raise ValueError(f"factor must be >= 1, got {factor!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples must be an integer >= 1, got {samples!r}")
    if not (isinstance(ms, (int, float)) and math.isfinite(ms) and ms > 1):
        raise ValueError(f"ms must be a finite sensitivity peak > 1, got {ms!r}")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {OBJECTIVES}, got {objective!r}")
    if discretization not in DISCRETIZATIONS:
        raise ValueError(f"discretization must be one of {DISCRETIZATIONS}, got {discretization!r}")
    if isinstance(starts, bool) or not isinstance(starts, int) or starts < 0:
        raise ValueError(f"starts must be an integer >= 0, got {starts!r}")
    if isinstance(grid_points, bool) or not isinstance(grid_points, int) or grid_points < 2:
        raise ValueError(f"grid_points must be an integer >= 2, got {grid_points!r}")


def design_problem(scenario, target: str, ks, discretization: str, objective: str):
    """(MsProblem, _Evaluator, SymbolicLaw) of ``target`` on the scenario at stiffnesses ``ks``."""
    ev = _Evaluator(scenario, target, ks, discretization)
    base = getattr(scenario.controller, target)
    lp0 = next(iter(ev.plants.values()))
    law = symbolic_law(target, ev.model, lp0, base, ev.h, preload=ev.preload)
    brk = _BREAK[target]
    cases = []
    for k, lp in ev.plants.items():
        case = loop_case(
            lp,
            ev.timing,
            uses_force=law.uses_force,
            measurement=ev.meas,
            break_point=brk,
            break_dirs=_task_force_dirs(lp) if brk == "command_z" else None,
            discretization=discretization,
        )
        case.k_env = float(k)
        cases.append(case)

    def make(case):
        return lambda g: loop_matrices(case, law, *law.function(g))

    names = law.names
    bounds = BOUNDS[target]
    v0 = gains_values(target, base)
    logv0 = np.log([max(v0[n], 1e-300) for n in names])
    perf_name, sign, _ = PERFORMANCE[target]
    ip = names.index(perf_name)

    def distance(p):
        return ca.sumsqr(p - ca.DM(logv0))

    if objective == "distance":
        obj = distance
    else:

        def obj(p):
            return -sign * p[ip] + _REG * distance(p)

    linear = None
    if target == "admittance" and base.discretization == "semi_implicit":
        # ω_z h ≤ 0.3 and d_z h/m_z ≤ 0.5 (StageAdmittanceController's bound), in log g
        im, idd, ik = (names.index(n) for n in ("mass_z", "damping_z", "stiffness_z"))
        G = np.zeros((2, 3))
        G[0, ik], G[0, im] = 0.5, -0.5
        G[1, idd], G[1, im] = 1.0, -1.0
        tight = math.log(1 - 1e-6)
        ub = [math.log(MAX_OMEGA_H / ev.h) + tight, math.log(MAX_DAMPING_H_OVER_I / ev.h) + tight]
        linear = (G, ub)
    problem = MsProblem(
        names=names,
        lower=np.array([bounds[n][0] for n in names]),
        upper=np.array([bounds[n][1] for n in names]),
        loops=[make(c) for c in cases],
        h=ev.h,
        objective=obj,
        linear=linear,
    )
    return problem, ev, law


def _linear_ok(problem: MsProblem, gains) -> bool:
    if problem.linear is None:
        return True
    G, ub = problem.linear
    return bool(np.all(G @ np.log(gains) <= np.asarray(ub)))


def design_nlp(
    scenario,
    target: str,
    *,
    k_nominal: float,
    factor: float = 10.0,
    samples: int = 5,
    ms: float = 1.3,
    objective: str = "distance",
    discretization: str = SCENARIO_DISCRETIZATION,
    starts: int = 40,
    seed: int = 0,
    grid_points: int = 40,
) -> dict:
    """Robust gains for ``target`` over [k/factor, k·factor] by the NLP of the module docstring.

    Args:
        scenario: a validated Scenario.
        target: "impedance" | "hybrid" | "admittance".
        k_nominal: centre of the stiffness interval (geometric), N/m.
        factor: the interval is [k_nominal/factor, k_nominal·factor], >= 1.
        samples: log-spaced stiffnesses of the interval.
        ms: bound on the sensitivity peak |1 + L|⁻¹, > 1.
        objective: "distance" (log-distance to the shipped gains) or
            "performance" (maximise the figure of :data:`PERFORMANCE`).
        discretization: "zoh" or "sap" (the plant between samples).
        starts: seeded log-uniform draws tried for an admissible start when the
            shipped gains are not admissible (0: the shipped gains only).
        seed: seed of those draws.
        grid_points: frequencies per stiffness in the first NLP round.

    Returns:
        JSON-ready dict shaped like :func:`~.analysis_design.design_robust`'s
        (found, gains — None unless found —, shipped gains and rows,
        per-stiffness rows of the result), plus "method": "nlp", "ms",
        "objective", "objective_value", "performance", "solver" (IPOPT
        status, iterations, wall time, rounds, grid sizes) and "start".
    """
    _check_args(
        target, k_nominal, factor, samples, ms, objective, discretization, starts, grid_points
    )
    t0 = time.perf_counter()
    ks = np.geomspace(k_nominal / factor, k_nominal * factor, samples)
    problem, ev, law = design_problem(scenario, target, ks, discretization, objective)
    base = getattr(scenario.controller, target)
    v0 = gains_values(target, base)
    names = law.names
    shipped = np.array([v0[n] for n in names])
    lo, hi = problem.lower, problem.upper
    candidates = []  # admissible starts: (objective at start, source, gains)
    p_sym = ca.MX.sym("p", len(names))
    obj_fn = ca.Function("obj", [p_sym], [problem.objective(p_sym)])
    g_ship = np.clip(shipped, lo, hi)
    if admissible(loop_status(problem, g_ship)) and _linear_ok(problem, g_ship):
        candidates.append((float(obj_fn(np.log(g_ship))), "shipped gains", g_ship))
    else:
        rng = np.random.default_rng(seed)
        for i in range(starts):
            g = np.exp(rng.uniform(np.log(lo), np.log(hi)))
            if _linear_ok(problem, g) and admissible(loop_status(problem, g)):
                candidates.append((float(obj_fn(np.log(g))), f"draw {i} (seed {seed})", g))
    candidates.sort(key=lambda c: c[0])
    attempts, result, rows, found = [], None, [], False
    for _, source, g_start in candidates[:3]:
        sol = solve_ms(problem, g_start, ms=ms, grid_points=grid_points)
        values = {n: float(v) for n, v in zip(names, sol["gains"], strict=True)}
        r = ev.rows(gains_with(target, base, values))
        ok = bool(r and _worst(r) >= 0)
        attempts.append(
            {
                "start": source,
                "start_gains": dict(zip(names, g_start.tolist(), strict=True)),
                "status": sol["status"],
                "iterations": sol["iterations"],
                "meets": ok,
            }
        )
        if result is None or ok:
            result, rows, found, start = (sol, values), r, ok, source
        if ok:
            break
    shipped_rows = ev.rows(base)
    perf_name, sign, perf_text = PERFORMANCE[target]
    out = {
        "target": target,
        "method": "nlp",
        "found": found,
        "requirement": (
            f"sampled-data loop stable, PM >= {REQUIRED_PHASE_MARGIN_DEG:g} deg and GM >= "
            f"{REQUIRED_GAIN_MARGIN_DB:g} dB at every k_env of the interval (checked by the "
            f"exact analysis); NLP constraint |1 + L|^-1 <= M_s = {ms:g} on the frequency grid"
        ),
        "k_env_interval": [float(ks[0]), float(ks[-1])],
        "k_env_samples": ks.tolist(),
        "gains": None,
        "shipped_gains": v0,
        "shipped_meets": bool(shipped_rows and _worst(shipped_rows) >= 0),
        "per_stiffness": rows,
        "shipped_per_stiffness": shipped_rows,
        "bounds": {n: list(BOUNDS[target][n]) for n in names},
        "ms": float(ms),
        "objective": objective,
        "objective_value": None,
        "performance": {"gain": perf_name, "description": perf_text, "value": None},
        "discretization": discretization,
        "starts": starts,
        "seed": seed,
        "start": None,
        "attempts": attempts,
        "solver": None,
        "rejected": None,
    }
    if result is None:
        out["solver"] = {
            "status": "no admissible start",
            "iterations": 0,
            "wall_time_s": time.perf_counter() - t0,
        }
        return out
    sol, values = result
    perf = values[perf_name] if sign > 0 else 1.0 / values[perf_name]
    out.update(
        {
            "objective_value": sol["objective"],
            "performance": {"gain": perf_name, "description": perf_text, "value": perf},
            "start": start,
            "solver": {
                "name": "ipopt",
                "status": sol["status"],
                "success": sol["success"],
                "iterations": sol["iterations"],
                "rounds": sol["rounds"],
                "grid_sizes": sol["grid_sizes"],
                "max_sensitivity": sol["max_sensitivity"],
                "wall_time_s": time.perf_counter() - t0,
            },
        }
    )
    if found:
        out["gains"] = values
    else:
        out["rejected"] = {"gains": values, "per_stiffness": rows}
    return out
