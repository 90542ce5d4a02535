"""Controller analysis: Drake linearisation, python-control margins, passivity, CasADi design.

Analysis model (not the simulation model): Drake cannot linearise through SAP
contact, so contact is replaced by a linear environment spring of stiffness
``k_env`` acting on Eo along world z (with a preload for the hybrid case, the
force the controller pushes with). The arm is a continuous-time plant,
linearised with Drake's ``Linearize`` about the equilibrium; the shipped
controller's own law (``compute_torque`` of the LeafSystem) and the spring's
generalized force are linearised by central differences; the loop is closed
in state space and analysed with python-control. Results carry this note
under ``"model"``.

Units: rad/s, s, N, N/m, dB, degrees.
"""

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame, JacobianWrtVariable
from pydrake.systems.primitives import Linearize

from precise_insert.configs.controllers import HybridGains, ImpedanceGains
from precise_insert.controllers.hybrid import HybridForceImpedanceController
from precise_insert.controllers.impedance import CartesianImpedanceController
from precise_insert.controllers.limits import MAX_DAMPING_H_OVER_I, MAX_OMEGA_H

MODEL_NOTE = (
    "analysis model: continuous-time arm, contact replaced by a linear spring k_env on Eo "
    "along world z (Drake cannot linearise through SAP contact); plant linearised with "
    "Drake Linearize, controller law and spring by central differences; limits inactive"
)
_EPS = 1e-6


@dataclass
class AnalysisModel:
    """A finalized continuous plant, the controlled frame and the equilibrium.

    Attributes:
        plant: continuous MultibodyPlant (time_step 0).
        frame_E: controlled frame (+z along the tool axis, away from the part).
        instance: robot model instance.
        q0: (n,) equilibrium configuration, rad / m.
    """

    plant: MultibodyPlant
    frame_E: object
    instance: object
    q0: np.ndarray


def arm_analysis_model() -> AnalysisModel:
    """The shipped 7-DOF arm at ``ARM_HOME_Q``; E on ``ft_sensor`` flipped so +z points up."""
    from precise_insert import models_sdf

    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    models_sdf.add_models_package(parser)
    (robot,) = parser.AddModels(url=models_sdf.ARM_URL)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("arm_link0", robot))
    sensor = plant.GetFrameByName("ft_sensor", robot)
    frame_E = plant.AddFrame(
        FixedOffsetFrame(
            "analysis_E", sensor, RigidTransform(RotationMatrix.MakeXRotation(math.pi))
        )
    )
    plant.Finalize()
    q0 = np.asarray(models_sdf.ARM_HOME_Q, dtype=float)
    plant.SetDefaultPositions(robot, q0)
    return AnalysisModel(plant, frame_E, robot, q0)


def _analysis_gains(gains, n: int):
    return dataclasses.replace(
        gains, torque_limit=[1e9] * n, torque_rate_limit=0.0, allocation="clip"
    )


class _Loop:
    """Closed-loop linearisation about q0 (v = 0) of plant + controller + spring."""

    def __init__(self, model: AnalysisModel, ctrl, k_env: float, preload: float) -> None:
        self.m, self.ctrl, self.k_env, self.preload = model, ctrl, float(k_env), float(preload)
        plant = model.plant
        self.n = plant.num_velocities(model.instance)
        self.pctx = plant.CreateDefaultContext()
        plant.SetPositions(self.pctx, model.instance, model.q0)
        self.z0 = self._p_WE(model.q0)[2]
        self.cctx = ctrl.CreateDefaultContext()
        self.X_WE0 = plant.CalcRelativeTransform(self.pctx, plant.world_frame(), model.frame_E)
        ctrl.GetInputPort("X_WE_desired").FixValue(self.cctx, self.X_WE0)

    def _p_WE(self, q):
        self.m.plant.SetPositions(self.pctx, self.m.instance, q)
        return self.m.plant.CalcRelativeTransform(
            self.pctx, self.m.plant.world_frame(), self.m.frame_E
        ).translation()

    def spring_F(self, q) -> np.ndarray:
        """(6,) spring spatial force on E at Eo in W, Drake order."""
        F = np.zeros(6)
        F[5] = self.preload - self.k_env * (self._p_WE(q)[2] - self.z0)
        return F

    def spring_tau(self, q) -> np.ndarray:
        plant = self.m.plant
        self._p_WE(q)
        J = plant.CalcJacobianSpatialVelocity(
            self.pctx,
            JacobianWrtVariable.kV,
            self.m.frame_E,
            np.zeros(3),
            plant.world_frame(),
            plant.world_frame(),
        )
        return J.T @ self.spring_F(q)

    def u(self, x: np.ndarray) -> np.ndarray:
        """Controller torque at state x = [q, v] (and the hybrid integral, if any)."""
        n, ctrl, ctx = self.n, self.ctrl, self.cctx
        ctrl.GetInputPort("robot_state_measured").FixValue(ctx, x[: 2 * n])
        if isinstance(ctrl, HybridForceImpedanceController):
            ctrl.GetInputPort("F_E_W_measured").FixValue(ctx, self.spring_F(x[:n]))
            xi = np.zeros(6)
            xi[5] = x[2 * n]
            ctx.SetDiscreteState(ctrl._xi_index, xi)
        return ctrl.compute_torque(ctx)[0]

    def matrices(self):
        """(A_cl, B_f, C_z, J_z): B_f inputs a world-z force on Eo, C_z reads its z speed."""
        n, plant = self.n, self.m.plant
        hybrid = isinstance(self.ctrl, HybridForceImpedanceController)
        nx = 2 * n + (1 if hybrid else 0)
        x0 = np.concatenate([self.m.q0, np.zeros(n), np.zeros(nx - 2 * n)])
        u0 = self.u(x0) + self.spring_tau(self.m.q0)
        ctx = plant.CreateDefaultContext()
        plant.SetPositions(ctx, self.m.instance, self.m.q0)
        plant.get_actuation_input_port().FixValue(ctx, u0)
        lin = Linearize(
            plant,
            ctx,
            plant.get_actuation_input_port().get_index(),
            plant.get_state_output_port().get_index(),
            equilibrium_check_tolerance=1e-6 * (1 + np.abs(u0).max()),
        )
        A, B = lin.A(), lin.B()
        K = np.zeros((n, nx))
        for i in range(nx):
            dx = np.zeros(nx)
            step = _EPS * (1.0 if i < 2 * n else 1e3)
            dx[i] = step
            du = self.u(x0 + dx) - self.u(x0 - dx)
            if i < n:
                du += self.spring_tau(x0[:n] + dx[:n]) - self.spring_tau(x0[:n] - dx[:n])
            K[:, i] = du / (2 * step)
        A_cl = np.zeros((nx, nx))
        A_cl[: 2 * n, : 2 * n] = A
        A_cl[: 2 * n, :] += B @ K
        J = plant.CalcJacobianSpatialVelocity(
            ctx,
            JacobianWrtVariable.kV,
            self.m.frame_E,
            np.zeros(3),
            plant.world_frame(),
            plant.world_frame(),
        )
        Jz = J[5]
        if hybrid:  # İ = k_i (f_ref − f_app), f_app = −F_z = k_env Δz − preload (E up = W up)
            g = self.ctrl._gains
            A_cl[2 * n, :n] = -g.force_ki * self.k_env * Jz
        B_f = np.zeros((nx, 1))
        B_f[: 2 * n, 0] = B @ Jz
        C_z = np.zeros((1, nx))
        C_z[0, n : 2 * n] = Jz
        return A_cl, B_f, C_z, Jz


def damping_of(poles: np.ndarray) -> np.ndarray:
    """Damping ratio of each pole (−Re/|p|; 1 for a pole at 0)."""
    mag = np.abs(poles)
    return np.where(mag > 0, -poles.real / np.where(mag > 0, mag, 1.0), 1.0)


def passivity_check(A, B, C, omegas) -> dict:
    """Positive-realness of Y(jω) = C (jωI − A)⁻¹ B on a grid (driving-point admittance).

    Returns:
        {"passive": bool, "worst_frequency": rad/s, "min_real_part": (m/s)/N}.
    """
    n = A.shape[0]
    re = np.array([(C @ np.linalg.solve(1j * w * np.eye(n) - A, B))[0, 0].real for w in omegas])
    i = int(np.argmin(re))
    tol = 1e-9 * max(1.0, np.abs(re).max())
    return {
        "passive": bool(re[i] >= -tol),
        "worst_frequency": float(omegas[i]),
        "min_real_part": float(re[i]),
    }


def force_loop(m_z: float, k_env: float, gains: HybridGains, h: float):
    """Force PI loop along z (1-DOF reduction) with a one-period delay (Padé) and ZOH.

    Plant f_app/f_cmd = k_env/(m s² + d_f s + k_env); controller k_p + k_i/s.

    Returns:
        (L continuous loop transfer function, discrete closed loop at h).
    """
    import control

    P = control.tf([k_env], [m_z, gains.force_damping, k_env])
    C = control.tf([gains.force_kp, gains.force_ki], [1.0, 0.0])
    num, den = control.pade(h, 3)
    L = C * P * control.tf(num, den)
    Pd = control.c2d(P, h, "zoh")
    Cd = control.c2d(C, h, "tustin")
    delay = control.tf([1.0], [1.0, 0.0], h)
    cl_d = control.feedback(Cd * Pd * delay, 1)
    return L, cl_d


def _discrete_check(A_cl: np.ndarray, h: float, nv: int) -> dict:
    """ω·h bound from the fastest closed-loop pole and the discrete map's spectral radius."""
    import scipy.linalg

    poles = np.linalg.eigvals(A_cl)
    omega_h = float(np.abs(poles).max() * h)
    rho = float(np.abs(np.linalg.eigvals(scipy.linalg.expm(A_cl * h))).max())
    return {
        "omega_h_max": omega_h,
        "omega_h_bound": MAX_OMEGA_H,
        "damping_h_over_inertia_bound": MAX_DAMPING_H_OVER_I,
        "spectral_radius_at_h": rho,
        "ok": bool(omega_h <= MAX_OMEGA_H and rho <= 1.0 + 1e-12),
    }


def analyze_impedance(
    model: AnalysisModel, gains: ImpedanceGains, *, k_env: float, control_period: float
) -> dict:
    """Closed-loop poles, damping, passivity and discrete check of the impedance controller."""
    _check_k_env(k_env)
    n = model.plant.num_velocities(model.instance)
    ctrl = CartesianImpedanceController(
        plant=model.plant,
        frame_E=model.frame_E,
        gains=_analysis_gains(gains, n),
        control_period=control_period,
        model_instance=model.instance,
        q_posture=model.q0,
    )
    loop = _Loop(model, ctrl, k_env, 0.0)
    A, B, C, _ = loop.matrices()
    poles = np.linalg.eigvals(A)
    free = _Loop(model, ctrl, 0.0, 0.0).matrices()
    omegas = np.logspace(-1, math.log10(math.pi / control_period), 400)
    result = _pole_report(poles)
    result.update(passivity_check(*free[:3], omegas))
    result["discrete"] = _discrete_check(A, control_period, n)
    result.update(
        {
            "k_env": k_env,
            "model": MODEL_NOTE,
            "gain_margin_db": None,
            "phase_margin_deg": None,
            "_ss": (A, B, C),
        }
    )
    return result


def analyze_hybrid(
    model: AnalysisModel, gains: HybridGains, *, k_env: float, control_period: float
) -> dict:
    """Hybrid loop poles against the spring, force-loop margins, passivity, discrete check."""
    import control

    _check_k_env(k_env)
    n = model.plant.num_velocities(model.instance)
    ctrl = HybridForceImpedanceController(
        plant=model.plant,
        frame_E=model.frame_E,
        gains=_analysis_gains(gains, n),
        control_period=control_period,
        model_instance=model.instance,
        q_posture=model.q0,
    )
    loop = _Loop(model, ctrl, k_env, -gains.force_reference)
    A, B, C, Jz = loop.matrices()
    poles = np.linalg.eigvals(A)
    terms = ctrl.arm_model.terms(model.q0, np.zeros(n))
    # Apparent mass along z with the other task directions free: 1 / (J M⁻¹ Jᵀ)_zz.
    m_z = float(1.0 / np.linalg.inv(terms.Lambda)[5, 5])
    L, cl_d = force_loop(m_z, k_env, gains, control_period)
    gm, pm, _, _ = control.margin(L)
    result = _pole_report(poles)
    # Out of contact the force axis is not at rest (it pushes f_ref), so passivity is checked
    # at the interaction port of the loop in contact (robot + controller + spring).
    omegas = np.logspace(-1, math.log10(math.pi / control_period), 400)
    result.update(passivity_check(A, B, C, omegas))
    result["passivity_port"] = "external world-z force on Eo -> z velocity, in contact"
    d_poles = np.asarray(control.poles(cl_d))
    result["discrete"] = _discrete_check(A, control_period, n)
    result["discrete"]["force_loop_max_abs_pole"] = float(np.abs(d_poles).max())
    result["discrete"]["ok"] = bool(result["discrete"]["ok"] and np.abs(d_poles).max() < 1.0)
    result.update(
        {
            "k_env": k_env,
            "model": MODEL_NOTE,
            "task_mass_z": m_z,
            "gain_margin_db": _db(gm),
            "phase_margin_deg": _finite(pm),
            "_ss": (A, B, C),
            "_L": L,
        }
    )
    return result


def _check_k_env(k_env: float) -> None:
    if not (isinstance(k_env, (int, float)) and math.isfinite(k_env) and k_env >= 0):
        raise ValueError(f"k_env must be a finite stiffness >= 0 N/m, got {k_env!r}")


def _db(gm) -> float | None:
    return 20.0 * math.log10(gm) if gm is not None and math.isfinite(gm) and gm > 0 else None


def _finite(x) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def _pole_report(poles: np.ndarray) -> dict:
    order = np.argsort(np.abs(poles))
    poles = poles[order]
    return {
        "stable": bool(np.all(poles.real < 0)),
        "poles": [[float(p.real), float(p.imag)] for p in poles],
        "damping_ratios": [float(z) for z in damping_of(poles)],
        "min_damping_ratio": float(damping_of(poles).min()),
    }


def save_plots(result: dict, directory, prefix: str) -> list[str]:
    """Bode (loop or driving-point admittance) and step response PNGs; returns the paths."""
    import os
    from pathlib import Path

    import control
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    A, B, C = result["_ss"]
    sys = control.ss(A, B, C, np.zeros((1, 1)))
    paths = []
    omegas = np.logspace(-1, 3.5, 300)
    L = result.get("_L", sys)
    mag, phase, w = control.frequency_response(L, omegas)[:3]
    fig, ax = plt.subplots(2, 1, sharex=True)
    ax[0].semilogx(w, 20 * np.log10(np.abs(mag)))
    ax[0].set_ylabel("magnitude, dB")
    ax[1].semilogx(w, np.degrees(phase))
    ax[1].set_ylabel("phase, deg")
    ax[1].set_xlabel("ω, rad/s")
    ax[0].set_title(f"{prefix}: {'force loop L(jω)' if '_L' in result else 'admittance ż/F'}")
    paths.append(_save(fig, out / f"{prefix}_bode.png", plt, os))
    t = np.linspace(0, 1.0, 1000)
    resp = control.step_response(control.ss(A, B, _position_row(C, A), np.zeros((1, 1))), t)
    fig, ax = plt.subplots()
    ax.plot(resp.time, np.squeeze(resp.outputs))
    ax.set_xlabel("t, s")
    ax.set_ylabel("z of E per unit force, m/N")
    ax.set_title(f"{prefix}: step response to an external force on E")
    paths.append(_save(fig, out / f"{prefix}_step.png", plt, os))
    return paths


def _position_row(C_vel: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Row reading z of Eo from the state [q, v(, ξ)]: the velocity row moved onto q."""
    nx = A.shape[0]
    nv = nx // 2  # nx = 2n or 2n + 1 (hybrid integrator)
    row = np.zeros((1, nx))
    row[0, :nv] = C_vel[0, nv : 2 * nv]
    return row


def _save(fig, path, plt, os) -> str:
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=90)
    plt.close(fig)
    os.replace(tmp, path)
    return str(path)


def design_gains(
    *,
    m_z: float,
    k_env_range: tuple[float, float],
    control_period: float,
    max_overshoot: float = 0.05,
    max_peak_force: float = 30.0,
    approach_step: float = 1e-3,
) -> dict:
    """CasADi gain design over an environment stiffness range (1-DOF reduction along z).

    Impedance (k, d): mode ω_e = √((k + k_env)/m), ζ_e = d / (2√((k + k_env) m)) for every
    k_env sample; settling time modelled smoothly as 4(1/ζ_e + ζ_e)/ω_e (≥ 4/(ζω) when
    underdamped, ~ the slow pole when overdamped; the certificate reports the simulated
    2 % settling time); overshoot exp(−πζ/√(1−ζ²)) ≤ ``max_overshoot`` (ζ_e ≥ ζ_min, ≤ 5);
    peak contact force of a position step
    ``approach_step`` into the environment, k k_env/(k + k_env)·Δ·(1 + max_overshoot) ≤
    ``max_peak_force``; discrete bounds ω_e h ≤ MAX_OMEGA_H and d h/m ≤ MAX_DAMPING_H_OVER_I.
    Force PI (k_p, k_i) with damping d_f = d on m s³ + d s² + k_env(1+k_p) s + k_env k_i:
    Routh-Hurwitz stable with a factor-2 margin (k_i ≤ d (1+k_p) / (2 m)), ω h bound on
    √(k_env (1+k_p)/m); force settling ≈ 4 (1+k_p)/k_i. Minimises the worst impedance plus
    force settling time.

    Returns:
        {"gains": {...}, "predicted": {...}, "solver": status}.
    """
    import casadi as ca

    lo, hi = (float(k) for k in k_env_range)
    if not (0 < lo <= hi and math.isfinite(hi)):
        raise ValueError(f"k_env_range must be 0 < low <= high, got {k_env_range!r}")
    if not m_z > 0:
        raise ValueError(f"m_z must be > 0 kg, got {m_z!r}")
    h = float(control_period)
    zeta_min = -math.log(max_overshoot) / math.sqrt(math.pi**2 + math.log(max_overshoot) ** 2)
    envs = np.geomspace(lo, hi, 5)
    opti = ca.Opti()
    k, d, kp, ki, T = (opti.variable() for _ in range(5))
    opti.subject_to([k >= 1.0, d >= 0.1, kp >= 0.0, ki >= 1e-3])
    for ke in envs:
        w = ca.sqrt((k + ke) / m_z)
        z = d / (2 * ca.sqrt((k + ke) * m_z))
        opti.subject_to([z >= zeta_min, z <= 5.0, w * h <= MAX_OMEGA_H])
        # ζ ≥ ζ_min bounds the overshoot by max_overshoot: a smooth, conservative peak bound.
        opti.subject_to(k * ke / (k + ke) * approach_step * (1 + max_overshoot) <= max_peak_force)
        opti.subject_to(ca.sqrt(ke * (1 + kp) / m_z) * h <= MAX_OMEGA_H)
        opti.subject_to(4 * (1 / z + z) / w + 4 * (1 + kp) / ki <= T)
    opti.subject_to(d * h / m_z <= MAX_DAMPING_H_OVER_I)
    opti.subject_to(ki <= d * (1 + kp) / (2 * m_z))
    opti.minimize(T)
    opti.set_initial(k, 100.0)
    opti.set_initial(d, 2 * math.sqrt(100.0 * m_z))
    opti.set_initial(kp, 0.1)
    opti.set_initial(ki, 1.0)
    opti.set_initial(T, 100.0)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"})
    sol = opti.solve()
    kv, dv, kpv, kiv = (float(sol.value(x)) for x in (k, d, kp, ki))
    return {
        "gains": {"stiffness_z": kv, "damping_z": dv, "force_kp": kpv, "force_ki": kiv},
        "predicted": _certificate(kv, dv, kpv, kiv, m_z, envs, h, approach_step),
        "solver": str(sol.stats().get("return_status", "unknown")),
    }


def _certificate(k, d, kp, ki, m, envs, h, step) -> dict:
    """Evaluate the designed gains on every environment sample (worst case figures)."""
    import control

    rows = []
    for ke in (float(e) for e in envs):
        w = math.sqrt((k + ke) / m)
        z = d / (2 * math.sqrt((k + ke) * m))
        os_ = math.exp(-math.pi * z / math.sqrt(max(1 - z**2, 1e-12))) if z < 1 else 0.0
        imp = control.tf([1.0], [m, d, k + ke])
        force = control.feedback(control.tf([kp, ki], [1, 0]) * control.tf([ke], [m, d, ke]), 1)
        info = control.step_info(control.tf([k + ke], [m, d, k + ke]))
        rows.append(
            {
                "k_env": float(ke),
                "overshoot": os_,
                "damping_ratio": z,
                "settling_time_simulated": float(info["SettlingTime"]),
                "peak_force": float(k * ke / (k + ke) * step * (1 + os_)),
                "force_loop_stable": bool(np.all(np.real(control.poles(force)) < 0)),
                "impedance_stable": bool(np.all(np.real(control.poles(imp)) < 0)),
                "omega_h": w * h,
            }
        )
    worst = {
        "overshoot": max(r["overshoot"] for r in rows),
        "settling_time": max(r["settling_time_simulated"] for r in rows),
        "peak_force": max(r["peak_force"] for r in rows),
        "stable": all(r["force_loop_stable"] and r["impedance_stable"] for r in rows),
    }
    return {"worst": worst, "per_environment": rows}
