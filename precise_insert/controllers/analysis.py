"""Controller analysis: the sampled-data loop of each shipped controller on its scenario.

The loop analysed is the one the simulation closes: the controller samples the
plant every control period h and holds its command (ZOH); the command acts one
plant step after its sample (Drake's simultaneous discrete updates); the
measured force passes through the scenario's force path (true wrench, F/T
sensor with latency and Butterworth filter, or observer lag). Stability is
that of this discrete closed loop (spectral radius < 1); margins are those of
a named SISO loop gain (:mod:`.analysis_loop`). The plant is the scenario's
robot with its part at the start pose (:mod:`.analysis_model`), contact is a
linear spring of stiffness k_env on Eo along world z — by default the
stiffness identified from the scenario's own simulation
(:mod:`.contact_stiffness`). The continuous idealisation (no sampling, no
latency) is still reported as ``continuous_stable`` for comparison.

Units: rad/s, s, N, N/m, dB, degrees.
"""

import math

import control as ct
import numpy as np

from precise_insert.configs.controllers import AdmittanceGains, HybridGains, ImpedanceGains
from precise_insert.controllers.analysis_linearize import (
    LinearController,
    linearize_admittance,
    linearize_arm_controller,
)
from precise_insert.controllers.analysis_loop import (
    TRUE_FORCE,
    MeasurementModel,
    build_loop,
    measurement_model,
)
from precise_insert.controllers.analysis_model import (
    AnalysisModel,
    LinearPlant,
    linear_plant,
    scenario_analysis_model,
)
from precise_insert.controllers.analysis_result import LoopAnalysis, bode_figure
from precise_insert.controllers.analysis_sampled import Timing, loop_margins, spectral_radius

MODEL_NOTE = (
    "analysis model: the scenario's robot and part at the start pose, continuous, linearised "
    "with Drake Linearize; contact replaced by a linear spring k_env on Eo along world z "
    "(Drake cannot linearise through SAP contact); controller law linearised through its own "
    "discrete update by central differences, limits inactive; loop sampled at the control "
    "period with ZOH and one plant step of actuation latency"
)

__all__ = [
    "AnalysisModel",
    "LoopAnalysis",
    "MODEL_NOTE",
    "analyze_admittance",
    "analyze_hybrid",
    "analyze_impedance",
    "analyze_loop",
    "analyze_scenario",
    "damping_of",
    "passivity_check",
    "scenario_analysis_model",
]


#: |z| − 1 below which a pole of the opened loop counts as marginal (an integrator), not unstable.
MARGINAL_POLE_TOL = 1e-6

#: What ``analyze_scenario`` integrates between samples by default: Drake's SAP step, implicit in
#: the contact spring and the stage's PD actuators, i.e. the loop the simulation closes.
SCENARIO_DISCRETIZATION = "sap"


def damping_of(poles: np.ndarray) -> np.ndarray:
    """Damping ratio of each continuous pole (−Re/|p|; 1 for a pole at 0)."""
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


def _timing(control_period: float, plant_step: float | None) -> Timing:
    return Timing(
        plant_step=control_period if plant_step is None else plant_step,
        control_period=control_period,
    )


def _continuous_idealisation(lp: LinearPlant, lc: LinearController, h: float) -> np.ndarray:
    """A of the loop with the law applied continuously (ξ̇ = (ξ⁺ − ξ)/h), true force."""
    nx, m = lp.A.shape[0], lc.A.shape[0]
    n_in = len(lc.input_names)
    R = np.zeros((n_in, nx))  # r = R x (references zero)
    for i, name in enumerate(lc.input_names):
        if name in lp.output_names:
            R[i] = lp.C[lp.output_names.index(name)]
        elif name == "F_meas":
            R[i] = lp.C[lp.output_names.index("f_contact")]
    A = np.zeros((nx + m, nx + m))
    A[:nx, :nx] = lp.A + lp.B_u @ lc.D @ R
    A[:nx, nx:] = lp.B_u @ lc.C
    A[nx:, :nx] = lc.B @ R / h
    A[nx:, nx:] = (lc.A - np.eye(m)) / h
    return A


def _loop_text(timing, measurement, k_env: float, uses_force: bool, discretization: str):
    h, d = timing.control_period, timing.plant_step
    plant = (
        "exact continuous plant between samples"
        if discretization == "zoh"
        else "plant integrated by Drake's semi-implicit step (implicit contact and stage PD)"
    )
    text = (
        f"sampled-data closed loop: controller every h = {h * 1e3:g} ms with zero-order hold, "
        f"plant step {d * 1e3:g} ms ({plant}), command acting one plant step after its sample; "
        f"contact spring k_env = {k_env:.4g} N/m on Eo along world z"
    )
    return text + (f"; force path: {measurement.description}" if uses_force else "")


def analyze_loop(
    controller: str,
    lp: LinearPlant,
    lc: LinearController,
    timing: Timing,
    *,
    measurement: MeasurementModel = TRUE_FORCE,
    break_point: str,
    break_dirs,
    k_env: float,
    k_env_source: str = "given",
    description: str = "user plant",
    discretization: str = "zoh",
) -> LoopAnalysis:
    """Analyse the sampled-data loop of a linear plant and a discrete law (any plant).

    Args:
        controller: label of the law.
        lp: continuous plant with the spring inside (``J`` may be None: no passivity).
        lc: discrete law.
        timing: plant step and control period.
        measurement: force path (used when the law reads a force).
        break_point, break_dirs: see :func:`~.analysis_loop.build_loop`.
        k_env: stiffness in ``lp``, N/m (for the record).
        description: what the plant is.
        discretization: "zoh" (exact continuous plant between samples) or "sap"
            (Drake's semi-implicit step, implicit in contact and stage PD).
    """
    loops = build_loop(
        lp,
        lc,
        timing,
        measurement=measurement,
        break_point=break_point,
        break_dirs=break_dirs,
        discretization=discretization,
    )
    poles = np.linalg.eigvals(loops.closed_loop.A)
    poles = poles[np.argsort(np.abs(poles))]
    rho = spectral_radius(loops.closed_loop)
    A_c = _continuous_idealisation(lp, lc, timing.control_period)
    passivity = None
    if lp.J is not None:
        n = lp.B_u.shape[1]
        v_row = np.zeros((1, A_c.shape[0]))
        v_row[0, n : 2 * n] = lp.J[5]
        B_w = np.zeros((A_c.shape[0], 1))
        B_w[: lp.A.shape[0]] = lp.B_w
        omegas = np.logspace(-1, math.log10(math.pi / timing.control_period), 300)
        passivity = passivity_check(A_c, B_w, v_row, omegas)
        passivity["port"] = "world-z force on Eo -> z velocity of Eo, continuous idealisation"
    result = LoopAnalysis(
        controller=controller,
        loop=_loop_text(timing, measurement, k_env, lc.uses_force, discretization),
        break_point=break_point,
        k_env=float(k_env),
        k_env_source=k_env_source,
        control_period=timing.control_period,
        plant_step=timing.plant_step,
        stable=bool(rho < 1.0 - 1e-9),
        spectral_radius=rho,
        continuous_stable=bool(np.all(np.linalg.eigvals(A_c).real < 0)),
        margins=loop_margins(loops.loop_gain),
        poles=poles,
        plant=loops.plant,
        controller_model=loops.controller,
        sensor=loops.sensor,
        loop_gain=loops.loop_gain,
        closed_loop=loops.closed_loop,
        model=description,
        measurement=measurement.description if lc.uses_force else "no force feedback",
        passivity=passivity,
    )
    # An integrator in the law (the hybrid's force PI) puts a pole of the opened loop on the
    # unit circle; central-difference linearisation moves it by ~1e-8. Such a marginal pole is
    # the classical type-1 loop, whose margins are read as usual (Nyquist with indentation).
    result.extras["loop_gain_stable"] = bool(
        spectral_radius(loops.loop_gain) < 1.0 + MARGINAL_POLE_TOL
    )
    result.extras["discretization"] = discretization
    return result


def _task_force_dirs(lp: LinearPlant) -> tuple[np.ndarray, np.ndarray]:
    """(b, c) of the task-space world-z force in the torque command: b = J_zᵀ, c = (Λ J M⁻¹)_z."""
    Minv = np.linalg.inv(lp.M)
    Lam = np.linalg.inv(lp.J @ Minv @ lp.J.T)
    return lp.J[5].copy(), (Lam @ lp.J @ Minv)[5]


def _servo_dirs(lp: LinearPlant) -> tuple[np.ndarray, np.ndarray]:
    """(b, c) of the z displacement commanded to a position servo: c = J_z, b = c/|c|²."""
    c = lp.J[5].copy()
    return c / float(c @ c), c


def task_mass_z(lp: LinearPlant) -> float:
    """Apparent mass of Eo along world z, 1/(J M⁻¹ Jᵀ)_zz, kg."""
    return float(1.0 / (lp.J @ np.linalg.inv(lp.M) @ lp.J.T)[5, 5])


def analyze_impedance(
    model: AnalysisModel,
    gains: ImpedanceGains,
    *,
    k_env: float,
    control_period: float,
    plant_step: float | None = None,
    k_env_source: str = "given",
    discretization: str = "zoh",
) -> LoopAnalysis:
    """Impedance controller against the spring; L broken at the task-space z force command."""
    if not isinstance(gains, ImpedanceGains):
        raise TypeError(f"gains must be ImpedanceGains, got {type(gains).__name__}")
    timing = _timing(control_period, plant_step)
    lp = linear_plant(model, k_env=k_env, preload=0.0)
    lc = linearize_arm_controller(model, lp, gains, control_period, preload=0.0)
    res = analyze_loop(
        "impedance",
        lp,
        lc,
        timing,
        description=f"{MODEL_NOTE}; {model.description}",
        measurement=TRUE_FORCE,
        break_point="command_z",
        break_dirs=_task_force_dirs(lp),
        k_env=k_env,
        k_env_source=k_env_source,
        discretization=discretization,
    )
    res.extras["task_mass_z"] = task_mass_z(lp)
    res.figures["bode"] = bode_figure(res)
    return res


def analyze_hybrid(
    model: AnalysisModel,
    gains: HybridGains,
    *,
    k_env: float,
    control_period: float,
    plant_step: float | None = None,
    measurement: MeasurementModel = TRUE_FORCE,
    k_env_source: str = "given",
    discretization: str = "zoh",
) -> LoopAnalysis:
    """Hybrid controller in contact (preload −force_reference); L broken at the measured force."""
    if not isinstance(gains, HybridGains):
        raise TypeError(f"gains must be HybridGains, got {type(gains).__name__}")
    if not k_env > 0:
        raise ValueError(f"k_env must be > 0 N/m for the force loop in contact, got {k_env!r}")
    timing = _timing(control_period, plant_step)
    preload = -float(gains.force_reference)
    lp = linear_plant(model, k_env=k_env, preload=preload)
    lc = linearize_arm_controller(model, lp, gains, control_period, preload=preload)
    res = analyze_loop(
        "hybrid",
        lp,
        lc,
        timing,
        description=f"{MODEL_NOTE}; {model.description}",
        measurement=measurement,
        break_point="force_measured_z",
        break_dirs=None,
        k_env=k_env,
        k_env_source=k_env_source,
        discretization=discretization,
    )
    res.extras["task_mass_z"] = task_mass_z(lp)
    res.figures["bode"] = bode_figure(res)
    return res


def analyze_admittance(
    model: AnalysisModel,
    gains: AdmittanceGains,
    *,
    k_env: float,
    control_period: float,
    plant_step: float | None = None,
    measurement: MeasurementModel = TRUE_FORCE,
    k_env_source: str = "given",
    discretization: str = "zoh",
) -> LoopAnalysis:
    """Stage admittance on its servoed stage against the spring; L at the measured force."""
    if model.servo_kp is None:
        raise ValueError("the admittance drives a position-servoed stage: model.servo_kp is None")
    if not k_env > 0:
        raise ValueError(f"k_env must be > 0 N/m for the admittance in contact, got {k_env!r}")
    timing = _timing(control_period, plant_step)
    lp = linear_plant(model, k_env=k_env, preload=0.0)
    lc = linearize_admittance(lp, gains, control_period)
    res = analyze_loop(
        "admittance",
        lp,
        lc,
        timing,
        description=f"{MODEL_NOTE}; {model.description}",
        measurement=measurement,
        break_point="force_measured_z",
        break_dirs=None,
        k_env=k_env,
        k_env_source=k_env_source,
        discretization=discretization,
    )
    res.figures["bode"] = bode_figure(res)
    return res


def default_targets(scenario) -> tuple[str, ...]:
    """Controllers that drive the scenario's robot: the stage's admittance, the arm's two."""
    return ("admittance",) if scenario.robot.kind == "stage" else ("impedance", "hybrid")


def analyze_scenario(
    scenario,
    target: str,
    *,
    k_env: float | None = None,
    model: AnalysisModel | None = None,
    gains=None,
    discretization: str = SCENARIO_DISCRETIZATION,
) -> LoopAnalysis:
    """Analyse ``target`` of the scenario at k_env (default: its identified stiffness).

    Args:
        scenario: a validated Scenario.
        target: "impedance" | "hybrid" (arm) or "admittance" (stage).
        k_env: N/m; None looks up the stiffness identified from the scenario's
            simulation (:func:`~.contact_stiffness.identified_stiffness`).
        model: a prebuilt :func:`scenario_analysis_model` (saves its build).
        gains: override of the scenario's gains for ``target``.
        discretization: "sap" (default: Drake's semi-implicit step, the loop the
            simulation closes, checked against it by ``analyze validate``) or "zoh"
            (the exact continuous plant between samples: an undamped contact
            spring, which neither SAP nor a real contact is). With "sap" the
            result's ``extras["zoh"]`` gives the zoh loop's verdict beside it.
    """
    allowed = default_targets(scenario)
    if target not in allowed:
        raise ValueError(
            f"target {target!r} does not drive a {scenario.robot.kind}; choose one of {allowed}"
        )
    source = "given"
    if k_env is None:
        from precise_insert.controllers.contact_stiffness import identified_stiffness

        ident = identified_stiffness(scenario)
        k_env = ident.k_normal
        source = f"identified from the {scenario.name!r} simulation ({ident.method})"
    model = model or scenario_analysis_model(scenario)
    gains = gains if gains is not None else getattr(scenario.controller, target)
    h, d = scenario.control_period, scenario.time_step
    kwargs = dict(
        k_env=k_env,
        control_period=h,
        plant_step=d,
        k_env_source=source,
        discretization=discretization,
    )
    result = _analyze_target(target, model, gains, scenario, kwargs)
    if discretization == "sap":
        zoh = _analyze_target(target, model, gains, scenario, {**kwargs, "discretization": "zoh"})
        result.extras["zoh"] = {
            "stable": zoh.stable,
            "spectral_radius": zoh.spectral_radius,
            "meets_margins": zoh.meets_margins(),
            "note": "the same loop with the exact continuous plant between samples (undamped "
            "contact spring); the simulation integrates the SAP step analysed above",
        }
    return result


def _analyze_target(target: str, model, gains, scenario, kwargs: dict) -> LoopAnalysis:
    if target == "impedance":
        return analyze_impedance(model, gains, **kwargs)
    meas = measurement_model(scenario.estimation, scenario.control_period)
    if target == "hybrid":
        return analyze_hybrid(model, gains, measurement=meas, **kwargs)
    return analyze_admittance(model, gains, measurement=meas, **kwargs)


def step_prediction(
    result: LoopAnalysis,
    output: str,
    reference: str,
    amplitude: float,
    duration: float,
    target: float | None = None,
) -> dict:
    """Linear step response of ``output`` to a step ``amplitude`` of ``reference``.

    ``target`` is the commanded change of ``output`` for the steady-state error
    (default ``amplitude``, for a reference in the output's own units).

    Returns:
        {"time" (k,), "response" (k,) deviation, "info": overshoot (%), rise time
        (10–90 %, s), settling time (2 %, s), steady-state value and error}.
    """
    sys = result.closed_loop[[output], [reference]]
    n = int(round(duration / result.control_period)) + 1
    t = np.arange(n) * result.control_period
    resp = ct.step_response(sys, t)
    y = amplitude * np.squeeze(resp.outputs)
    goal = amplitude if target is None else target
    return {"time": t, "response": y, "info": step_metrics(t, y, goal)}


def step_metrics(t: np.ndarray, y: np.ndarray, target: float, final: float | None = None) -> dict:
    """Overshoot (% of the final value), 10–90 % rise, 2 % settling, steady-state error.

    Args:
        t: (k,) s. y: (k,) deviation from the start value. target: commanded step.
        final: steady value (default: the mean of the last 5 % of y).
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    if final is None:
        tail = max(1, len(y) // 20)
        final = float(np.mean(y[-tail:]))
    if final == 0 or not np.isfinite(final):
        return {
            "overshoot_pct": None,
            "rise_time": None,
            "settling_time": None,
            "final_value": final,
            "steady_state_error": target - final,
        }
    s = y / final
    peak = float(s.max())
    i10 = np.argmax(s >= 0.1)
    i90 = np.argmax(s >= 0.9)
    outside = np.flatnonzero(np.abs(s - 1.0) > 0.02)
    settle = (
        float(t[outside[-1] + 1])
        if outside.size and outside[-1] + 1 < len(t)
        else (float(t[0]) if not outside.size else None)
    )
    return {
        "overshoot_pct": 100.0 * max(peak - 1.0, 0.0),
        "rise_time": float(t[i90] - t[i10]) if s.max() >= 0.9 else None,
        "settling_time": settle,
        "final_value": final,
        "steady_state_error": float(target - final),
    }
