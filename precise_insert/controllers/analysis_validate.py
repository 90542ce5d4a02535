"""Linear predictions beside the simulated station response (``analyze validate``).

Four step experiments, each simulated on the scenario's station with the
shipped controller and predicted by the sampled-data linear model of
:mod:`.analysis` (exact-ZOH plant and Drake's semi-implicit step, both):

- ``impedance``: free-space step of the target, +``impedance_step`` m along
  world z (away from the part), arm preset at its start pose (k_env = 0);
- ``impedance_contact``: the impedance pressing the hole part's top face
  beside the hole (the press spot of :mod:`.contact_stiffness`), its target
  lowered to push half the operating force, then as much again;
- ``hybrid``: on the same spot, settled at half the preset's force
  reference, then the reference itself (−15 N on shaft_bearing): a −7.5 N
  step in steady contact, k_env = the identified stiffness. Both contact
  steps are preloaded so the unilateral contact never lifts off (a step from
  10 % lifted the part for two samples and re-impacted at 63 N);
- ``admittance``: a stage preset touching the same way, its z target stepped
  down by f_op/K_z (so the static push is the operating force f_op).

Figures of merit (:func:`~.analysis.step_metrics`): overshoot (% of the final
value), 10–90 % rise time, 2 % settling time and steady-state error. A
prediction agrees when within 20 % of the simulated figure (or within a floor:
1 percentage point of overshoot, two control periods, 1 % of the step).
"""

import copy
import dataclasses
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from precise_insert.controllers import analysis

METRICS = ("overshoot_pct", "rise_time", "settling_time", "steady_state_error")
REL_TOL = 0.2


@dataclass
class StepCase:
    """One experiment: simulated and predicted responses and the comparison table."""

    name: str
    scenario: str
    description: str
    step: float
    unit: str
    time: np.ndarray
    simulated: np.ndarray
    predicted: dict  # discretization -> (k,) response
    metrics: dict  # "simulated" | discretization -> step_metrics dict
    agreement: dict = field(default_factory=dict)  # discretization -> metric -> bool
    stable: dict = field(default_factory=dict)  # discretization -> bool
    notes: list = field(default_factory=list)

    def to_json(self) -> dict:
        """JSON-ready dict (responses subsampled to at most 2000 points)."""
        step = max(1, len(self.time) // 2000)
        return {
            "name": self.name,
            "scenario": self.scenario,
            "description": self.description,
            "step": self.step,
            "unit": self.unit,
            "metrics": self.metrics,
            "agreement": self.agreement,
            "linear_model_stable": self.stable,
            "notes": self.notes,
            "time": self.time[::step].tolist(),
            "simulated": self.simulated[::step].tolist(),
            "predicted": {k: v[::step].tolist() for k, v in self.predicted.items()},
        }


def _floor(metric: str, step: float, h: float) -> float:
    return {"overshoot_pct": 1.0, "rise_time": 2 * h, "settling_time": 2 * h}.get(
        metric, 0.01 * abs(step)
    )


def compare(sim: dict, pred: dict, step: float, h: float) -> dict:
    """metric -> True where the prediction is within 20 % (or the floor) of the simulation."""
    out = {}
    for m in METRICS:
        a, b = sim.get(m), pred.get(m)
        if a is None or b is None:
            out[m] = a is None and b is None
            continue
        tol = max(REL_TOL * abs(a), _floor(m, step, h)) * (1 + 1e-9)  # float-safe edge
        out[m] = bool(abs(a - b) <= tol)
    return out


def _simulate(diagram, ctx_setup, output: str, duration: float, period: float):
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    ctx_setup(diagram, ctx)
    sim.AdvanceTo(duration)
    log = diagram.GetSubsystemByName(output).FindLog(ctx)
    return log.sample_times().copy(), log.data().copy()


def _touching(scenario):
    from precise_insert.controllers.contact_stiffness import _press_offset
    from precise_insert.scenarios import InitialPoseError

    s = copy.deepcopy(scenario)
    s.robot.standoff = 0.0
    return s.validate(), InitialPoseError(p_xy=(0.0, _press_offset(scenario)))


def _arm_diagram(scenario, kind: str, error=None):
    from precise_insert.controllers.wiring import add_arm_controller
    from precise_insert.station import add_insertion_station

    b = DiagramBuilder()
    st = add_insertion_station(builder=b, scenario=scenario, initial_pose_error=error)
    gains = getattr(scenario.controller, kind)
    ctrl = add_arm_controller(
        builder=b, station=st, kind=kind, gains=gains, control_period=scenario.control_period
    )
    if kind == "hybrid":
        b.Connect(st.ports["F_E_W_true"], ctrl.GetInputPort("F_E_W_measured"))
    b.ExportInput(ctrl.GetInputPort("X_WE_desired"), "X_des")
    _log(b, st, scenario)
    return b.Build(), st, ctrl


def _log(b, st, scenario):
    sel = b.AddSystem(_ZAndForce())
    b.Connect(st.ports["X_WE"], sel.GetInputPort("X_WE"))
    b.Connect(st.ports["F_E_W_true"], sel.GetInputPort("F"))
    logger = LogVectorOutput(sel.get_output_port(), b, scenario.control_period)
    logger.set_name("log")
    return logger


class _ZAndForce(LeafSystem):
    """Output [z of Eo (m), world-z contact force on E (N)] from X_WE and F_E_W_true."""

    def __init__(self):
        super().__init__()
        self.DeclareAbstractInputPort("X_WE", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorInputPort("F", 6)
        self.DeclareVectorOutputPort("z_and_force", 2, self._calc_z_and_force)

    def _calc_z_and_force(self, context, output):
        z = self.GetInputPort("X_WE").Eval(context).translation()[2]
        output.SetFromVector([z, self.GetInputPort("F").Eval(context)[5]])


def _linear_models(scenario, target: str, k_env: float) -> dict:
    """discretization ("zoh", "sap") -> LoopAnalysis of ``target`` at ``k_env`` (one model)."""
    model = analysis.scenario_analysis_model(scenario)
    return {
        d: analysis.analyze_scenario(scenario, target, k_env=k_env, model=model, discretization=d)
        for d in ("zoh", "sap")
    }


def _predict(
    result_by_disc: dict,
    output: str,
    reference: str,
    amp: float,
    dur: float,
    target: float | None = None,
) -> dict:
    return {
        d: analysis.step_prediction(r, output, reference, amp, dur, target=target)
        for d, r in result_by_disc.items()
    }


def _finish(case: StepCase, preds: dict, h: float) -> StepCase:
    for d, p in preds.items():
        n = min(len(p["response"]), len(case.time))
        case.predicted[d] = p["response"][:n]
        case.metrics[d] = p["info"]
        case.agreement[d] = compare(case.metrics["simulated"], p["info"], case.step, h)
    half = case.simulated[len(case.simulated) // 2 :]
    ptp = float(np.ptp(half)) if half.size else 0.0
    case.metrics["simulated"]["peak_to_peak_last_half"] = ptp
    for d in preds:
        if not case.stable.get(d, True):
            case.notes.append(
                f"{d}: the linear sampled-data loop is unstable while the simulation stays "
                f"bounded (peak-to-peak {ptp:.3g} {case.unit} over the last half): a limit "
                "cycle held by what the linear model lacks (command quantisation and speed "
                "clamp of the stage, contact onset and friction, torque limits)"
            )
    return case


def impedance_case(scenario, *, step: float = 5e-3, duration: float = 1.5) -> StepCase:
    """Free-space target step of the impedance controller (arm preset)."""
    diagram, st, _ = _arm_diagram(scenario, "impedance")
    pctx = st.plant.CreateDefaultContext()
    X0 = st.plant.CalcRelativeTransform(pctx, st.plant.world_frame(), st.frame_E)
    X1 = RigidTransform(X0.rotation(), X0.translation() + [0.0, 0.0, step])

    def setup(d, ctx):
        d.GetInputPort("X_des").FixValue(ctx, AbstractValue.Make(X1))

    t, data = _simulate(diagram, setup, "log", duration, scenario.control_period)
    y = data[0] - data[0, 0]
    res = _linear_models(scenario, "impedance", 0.0)
    case = StepCase(
        "impedance",
        scenario.name,
        f"free-space target step +{step * 1e3:g} mm along world z",
        step,
        "m",
        t,
        y,
        {},
        {"simulated": analysis.step_metrics(t, y, step)},
        stable={d: r.stable for d, r in res.items()},
    )
    return _finish(case, _predict(res, "z_E", "z_des", step, duration), scenario.control_period)


def impedance_contact_case(
    scenario, *, k_env: float, force: float, settle: float = 1.0, duration: float = 1.5
) -> StepCase:
    """Impedance pressing the top face: target lowered to push ``force``/2, then ``force``.

    The target first sits force/(2 K_z) below the touching pose, so the part
    presses with about force/2 when the step comes; the step lowers it by as
    much again. The contact stays loaded throughout (no lift-off), so the
    unilateral contact acts as the linear spring k_env of the model.
    """
    touching, error = _touching(scenario)
    diagram, st, _ = _arm_diagram(touching, "impedance", error)
    K_z = float(np.asarray(touching.controller.impedance.stiffness, dtype=float)[5, 5])
    dz = 0.5 * force / K_z
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    pctx = st.plant.GetMyContextFromRoot(ctx)
    X0 = st.plant.CalcRelativeTransform(pctx, st.plant.world_frame(), st.frame_E)

    def target(depth):
        return AbstractValue.Make(
            RigidTransform(X0.rotation(), X0.translation() - [0.0, 0.0, depth])
        )

    diagram.GetInputPort("X_des").FixValue(ctx, target(dz))
    sim.AdvanceTo(settle)
    diagram.GetInputPort("X_des").FixValue(ctx, target(2 * dz))
    sim.AdvanceTo(settle + duration)
    log = diagram.GetSubsystemByName("log").FindLog(ctx)
    keep = log.sample_times() >= settle - 1e-12
    t = log.sample_times()[keep] - settle
    f = log.data()[1, keep]
    y = f - f[0]
    step = float(k_env * K_z / (k_env + K_z) * dz)  # series springs: target → contact force
    res = _linear_models(touching, "impedance", k_env)
    case = StepCase(
        "impedance_contact",
        scenario.name,
        f"impedance target lowered {dz * 1e3:.3g} mm more while pressing the top face "
        f"(≈ {0.5 * force:g} -> {force:g} N, k_env {k_env:.3g} N/m)",
        step,
        "N",
        t,
        y,
        {},
        {"simulated": analysis.step_metrics(t, y, step)},
        stable={d: r.stable for d, r in res.items()},
    )
    case.notes.append(f"contact force before the step: {f[0]:.3f} N")
    _note_lift_off(case, f, force)
    return _finish(
        case,
        _predict(res, "f_contact", "z_des", -dz, duration, target=step),
        touching.control_period,
    )


def _note_lift_off(case: StepCase, f: np.ndarray, force: float) -> None:
    lifted = int(np.count_nonzero(f[1:] < 0.05 * abs(force)))
    if lifted:
        case.notes.append(
            f"the part lifted off for {lifted} sample(s) after the step and re-impacted "
            f"(peak {float(f.max()):.3g} N): the contact is unilateral, the linear spring "
            "cannot separate, so the first milliseconds are not a linear response"
        )


class _Select(LeafSystem):
    """Output input ``a`` or ``b`` (n each) by the ``select`` input (0 → a, 1 → b)."""

    def __init__(self, n: int):
        super().__init__()
        self.DeclareVectorInputPort("a", n)
        self.DeclareVectorInputPort("b", n)
        self.DeclareVectorInputPort("select", 1)
        self.DeclareVectorOutputPort("out", n, self._calc_out)

    def _calc_out(self, context, output):
        pick = "b" if self.GetInputPort("select").Eval(context)[0] > 0.5 else "a"
        output.SetFromVector(self.GetInputPort(pick).Eval(context))


def _two_hybrids(scenario, error, gains_a, gains_b):
    """Station with two hybrid controllers on the same measurements and a torque selector."""
    from pydrake.systems.primitives import ConstantValueSource

    from precise_insert.controllers.hybrid import add_hybrid_force_impedance_controller
    from precise_insert.station import add_insertion_station

    b = DiagramBuilder()
    st = add_insertion_station(builder=b, scenario=scenario, initial_pose_error=error)
    pctx = st.plant.CreateDefaultContext()
    X0 = st.plant.CalcRelativeTransform(pctx, st.plant.world_frame(), st.frame_E)
    src = b.AddSystem(ConstantValueSource(AbstractValue.Make(X0)))
    ctrls = []
    for label, gains in (("before", gains_a), ("after", gains_b)):
        c = add_hybrid_force_impedance_controller(
            builder=b,
            plant=st.plant,
            frame_E=st.frame_E,
            gains=gains,
            control_period=scenario.control_period,
            model_instance=st.robot_instance,
        )
        c.set_name(f"hybrid_{label}_step")
        b.Connect(st.ports["robot_state_measured"], c.GetInputPort("robot_state_measured"))
        b.Connect(st.ports["F_E_W_true"], c.GetInputPort("F_E_W_measured"))
        b.Connect(src.get_output_port(), c.GetInputPort("X_WE_desired"))
        ctrls.append(c)
    sel = b.AddSystem(_Select(ctrls[0].num_joints))
    b.Connect(ctrls[0].GetOutputPort("arm_torque_commanded"), sel.GetInputPort("a"))
    b.Connect(ctrls[1].GetOutputPort("arm_torque_commanded"), sel.GetInputPort("b"))
    b.Connect(sel.get_output_port(), st.ports["arm_torque_commanded"])
    b.ExportInput(sel.GetInputPort("select"), "select")
    _log(b, st, scenario)
    return b.Build(), ctrls


def hybrid_case(
    scenario,
    *,
    k_env: float,
    preload_fraction: float = 0.5,
    settle: float = 1.0,
    duration: float = 1.5,
) -> StepCase:
    """Force-reference step in steady contact on the hole part's top face.

    Two hybrid controllers see the same measurements; the first (force
    reference = ``preload_fraction`` × the preset's) drives the arm from rest,
    tip touching, for ``settle`` s; then the second (the preset's reference,
    −15 N on shaft_bearing) takes over with the first one's integral and held
    torque: a step of the reference in steady contact, in one simulation (the
    plant's sampled contact outputs stay valid across the switch).
    """
    touching, error = _touching(scenario)
    g = scenario.controller.hybrid
    f_ref = g.force_reference
    gains_a = dataclasses.replace(g, force_reference=preload_fraction * f_ref)
    diagram, (ca, cb) = _two_hybrids(touching, error, gains_a, g)
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    diagram.GetInputPort("select").FixValue(ctx, [0.0])
    sim.AdvanceTo(settle)
    a_ctx, b_ctx = ca.GetMyContextFromRoot(ctx), cb.GetMyMutableContextFromRoot(ctx)
    cb.set_force_integral(b_ctx, a_ctx.get_discrete_state(ca.force_integral_index).CopyToVector())
    b_ctx.SetDiscreteState(
        cb.torque_state_index, a_ctx.get_discrete_state(ca.torque_state_index).CopyToVector()
    )
    diagram.GetInputPort("select").FixValue(ctx, [1.0])
    sim.AdvanceTo(settle + duration)
    log = diagram.GetSubsystemByName("log").FindLog(ctx)
    keep = log.sample_times() >= settle - 1e-12
    t = log.sample_times()[keep] - settle
    f = log.data()[1, keep]
    step = -(1.0 - preload_fraction) * f_ref  # change of the contact force on E, N
    y = f - f[0]
    res = _linear_models(touching, "hybrid", k_env)
    case = StepCase(
        "hybrid",
        scenario.name,
        f"force reference {preload_fraction * f_ref:g} -> {f_ref:g} N in steady contact on the "
        f"top face (k_env {k_env:.3g} N/m)",
        step,
        "N",
        t,
        y,
        {},
        {"simulated": analysis.step_metrics(t, y, step)},
        stable={d: r.stable for d, r in res.items()},
    )
    case.notes.append(f"contact force before the step: {f[0]:.3f} N")
    _note_lift_off(case, f, f_ref)
    preds = {
        d: analysis.step_prediction(r, "f_contact", "f_ref", -step, duration, target=step)
        for d, r in res.items()
    }
    return _finish(case, preds, scenario.control_period)


def admittance_case(scenario, *, k_env: float, force: float, duration: float = 0.6) -> StepCase:
    """Stage admittance touching the top face, z target stepped down by force/K_z."""
    from precise_insert.controllers.admittance import add_stage_admittance_controller
    from precise_insert.station import add_insertion_station

    touching, error = _touching(scenario)
    b = DiagramBuilder()
    st = add_insertion_station(builder=b, scenario=touching, initial_pose_error=error)
    gains = touching.controller.admittance
    ctrl = add_stage_admittance_controller(
        builder=b, gains=gains, control_period=touching.control_period, q0=st.q0
    )
    b.Connect(st.ports["F_E_W_true"], ctrl.GetInputPort("F_E_W_measured"))
    b.Connect(ctrl.GetOutputPort("stage_position_commanded"), st.ports["stage_position_commanded"])
    b.ExportInput(ctrl.GetInputPort("stage_position_desired"), "q_des")
    _log(b, st, touching)
    diagram = b.Build()
    dz = force / gains.stiffness[2]
    q_des = np.array(st.q0, dtype=float)
    q_des[2] -= dz

    def setup(d, ctx):
        d.GetInputPort("q_des").FixValue(ctx, q_des)

    t, data = _simulate(diagram, setup, "log", duration, touching.control_period)
    y = data[1] - data[1, 0]
    res = _linear_models(touching, "admittance", k_env)
    target = float(k_env * gains.stiffness[2] / (k_env + gains.stiffness[2]) * dz)
    case = StepCase(
        "admittance",
        scenario.name,
        f"stage z target −{dz * 1e6:.0f} µm while touching (push ≈ {force:g} N, "
        f"k_env {k_env:.3g} N/m)",
        target,
        "N",
        t,
        y,
        {},
        {"simulated": analysis.step_metrics(t, y, target)},
        stable={d: r.stable for d, r in res.items()},
    )
    return _finish(
        case,
        _predict(res, "f_contact", "z_des", -dz, duration, target=target),
        touching.control_period,
    )


def validation_figure(cases: list[StepCase]):
    """One figure: a row per case, simulated vs predicted (zoh, sap)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 2.6 * len(cases)))
    axes = np.atleast_1d(fig.subplots(len(cases), 1))
    for ax, c in zip(axes, cases, strict=True):
        ax.plot(c.time, c.simulated, "k", lw=1.5, label="simulated (station)")
        for d, style in (("zoh", "--"), ("sap", ":")):
            if d in c.predicted:
                y = np.array(c.predicted[d], dtype=float)
                ok = "stable" if c.stable.get(d) else "UNSTABLE, drawn until |y| > 3 x step"
                big = np.flatnonzero(np.abs(y) > 3 * abs(c.step))
                if big.size:  # a diverging prediction: show its start only
                    y[big[0] + 1 :] = np.nan
                ax.plot(c.time[: len(y)], y, style, label=f"linear, {d} ({ok})")
        ax.set_title(f"{c.scenario} {c.name}: {c.description}", fontsize=8)
        ax.set_ylabel(c.unit)
        if c.unit == "N":  # contact transients last milliseconds, integral tails seconds
            ax.set_xscale("symlog", linthresh=0.02)
        ax.legend(fontsize=7)
    axes[-1].set_xlabel("t, s")
    fig.tight_layout()
    return fig


def with_gains(scenario, target: str, **changes):
    """Copy of ``scenario`` with ``controller.<target>`` fields replaced."""
    s = copy.deepcopy(scenario)
    setattr(s.controller, target, dataclasses.replace(getattr(s.controller, target), **changes))
    return s.validate()
