"""Hybrid force/impedance controller pressing on the arm station (seed 004's −15 N).

Scene: the ``shaft_bearing`` preset with a wider bearing block (outer half
width 35 mm), so the shaft tip, held 20 mm off the bore axis, rests entirely
on the hole part's flat top face. The controller reads the station's
``F_E_W_true``. The arm starts 5 mm above the face; at t = 0.8 s it is lifted
5 mm off again (state teleport), so contact is lost for ~70 ms and regained.

Bounds (documented here, asserted below):

- steady state, t ∈ [0.5, 0.8) s: every sample of the force the tool applies
  along −z within 5 % of 15 N;
- out of contact the integral action never grows in magnitude and stays within
  ``integrator_limit``;
- re-contact: the touchdown impact peak is at most 10 % above the first
  touchdown's (same 5 mm drop; the first starts with a zero integrator), and in
  the 30–300 ms after touchdown |f| exceeds the first touchdown's maximum by at
  most 0.75 N (5 % of 15 N). The impact peak itself (~800 N for one 1 ms step)
  is the physics of a ~0.1 m/s touchdown on a stiff hydroelastic face, not
  controller overshoot. A controller without anti-windup (back-calculation
  off, integral wound to its −10 N clamp while lifted) breaks both bounds:
  1053 N vs 822 N, and 18.3 N vs 14.1 N (``test_windup_would_break_the_bounds``).
"""

import dataclasses

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, VectorLogSink

from precise_insert.controllers.hybrid import add_hybrid_force_impedance_controller
from precise_insert.controllers.limits import orientation_error
from precise_insert.scenarios import make_scenario
from precise_insert.station import add_insertion_station

OFFSET = np.array([0.020, 0.0, 0.0])  # m, tip centre from the bore axis, in H
DROP = 5e-3  # m, height above the face at the start and after the lift
T_LIFT, T_END = 0.8, 1.6  # s
REF = 15.0  # N


def _ik(plant, frame_E, instance, q, X_goal, iters=30):
    """Joint positions placing E at X_goal (Gauss–Newton on the spatial Jacobian)."""
    ctx = plant.CreateDefaultContext()
    world = plant.world_frame()
    idx = np.asarray(
        plant.GetVelocitiesFromArray(instance, np.arange(plant.num_velocities())), dtype=int
    )
    for _ in range(iters):
        plant.SetPositions(ctx, instance, q)
        X = plant.CalcRelativeTransform(ctx, world, frame_E)
        err = np.concatenate(
            [
                -orientation_error(X.rotation(), X_goal.rotation()),
                X_goal.translation() - X.translation(),
            ]
        )
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, frame_E, np.zeros(3), world, world
        )[:, idx]
        q = q + np.linalg.lstsq(J, err, rcond=None)[0]
    assert np.abs(err).max() < 1e-9, f"IK did not converge: residual {err}"
    return q


def _press_lift_press(force_windup: bool = False) -> dict:
    sc = make_scenario("shaft_bearing")
    sc = dataclasses.replace(sc, hole=dataclasses.replace(sc.hole, outer_half_width=0.035))
    gains = sc.controller.hybrid
    if force_windup:  # no anti-windup: nothing bleeds or back-calculates the integrator
        gains = dataclasses.replace(gains, back_calculation=0.0)
    builder = DiagramBuilder()
    st = add_insertion_station(builder=builder, scenario=sc)
    ctrl = add_hybrid_force_impedance_controller(
        builder=builder,
        plant=st.plant,
        frame_E=st.frame_E,
        gains=gains,
        control_period=sc.control_period,
        model_instance=st.robot_instance,
    )
    src = builder.AddSystem(
        ConstantValueSource(AbstractValue.Make(st.X_WH @ RigidTransform(OFFSET)))
    )
    builder.Connect(src.get_output_port(), ctrl.GetInputPort("X_WE_desired"))
    builder.Connect(st.ports["robot_state_measured"], ctrl.GetInputPort("robot_state_measured"))
    builder.Connect(st.ports["F_E_W_true"], ctrl.GetInputPort("F_E_W_measured"))
    builder.Connect(ctrl.GetOutputPort("arm_torque_commanded"), st.ports["arm_torque_commanded"])
    f_log = builder.AddSystem(VectorLogSink(6, sc.control_period))
    builder.Connect(st.ports["F_E_W_true"], f_log.get_input_port())
    xi_log = builder.AddSystem(VectorLogSink(6, sc.control_period))
    builder.Connect(ctrl.GetOutputPort("force_integral_estimated"), xi_log.get_input_port())
    sim = Simulator(builder.Build())

    plant, inst = st.plant, st.robot_instance
    pc = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    X_start = st.X_WH @ RigidTransform(OFFSET + [0.0, 0.0, DROP])
    plant.SetPositions(pc, inst, _ik(plant, st.frame_E, inst, st.q0, X_start))
    sim.AdvanceTo(T_LIFT)

    pc = plant.GetMyMutableContextFromRoot(sim.get_mutable_context())
    X = plant.CalcRelativeTransform(pc, plant.world_frame(), st.frame_E)
    X_up = RigidTransform(X.rotation(), X.translation() + [0.0, 0.0, DROP])
    plant.SetPositions(pc, inst, _ik(plant, st.frame_E, inst, plant.GetPositions(pc, inst), X_up))
    plant.SetVelocities(pc, inst, np.zeros(plant.num_velocities(inst)))
    if force_windup:  # wound up to the clamp while lifted, as it would be without anti-windup
        cctx = ctrl.GetMyMutableContextFromRoot(sim.get_mutable_context())
        cctx.SetDiscreteState(ctrl._xi_index, [0, 0, 0, 0, 0, -gains.integrator_limit])
    sim.AdvanceTo(T_END)

    ctx = sim.get_context()
    log = f_log.FindLog(ctx)
    return {
        "t": log.sample_times(),
        "f": -log.data()[5],  # force the tool applies, along world z (= E z here)
        "xi": xi_log.FindLog(ctx).data()[5],
        "gains": gains,
    }


def _touchdowns(r) -> tuple[int, int]:
    t, f = r["t"], r["f"]
    first = int(np.flatnonzero((t < T_LIFT) & (np.abs(f) > 0.5))[0])
    again = int(np.flatnonzero((t > T_LIFT + 0.01) & (np.abs(f) > 0.5))[0])
    return first, again


def _after(f, k):
    return np.abs(f[k + 30 : k + 300]).max()


@pytest.fixture(scope="module")
def run():
    return _press_lift_press()


def test_tracks_minus_15_newton_on_the_top_face_within_5_percent(run):
    t, f = run["t"], run["f"]
    steady = f[(t >= 0.5) & (t < T_LIFT)]
    worst = np.abs(steady + REF).max()
    assert worst < 0.05 * REF, (
        f"steady force {steady.min():.3f}..{steady.max():.3f} N, want −15 N ± 5 %"
    )
    late = f[t > T_END - 0.3]
    assert abs(late.mean() + REF) < 0.05 * REF, f"force after re-contact {late.mean():.3f} N"


def test_integrator_bounded_and_bleeding_while_lifted_off(run):
    t, f, xi = run["t"], run["f"], run["xi"]
    limit = run["gains"].integrator_limit
    assert np.all(np.abs(xi) <= limit + 1e-12), f"integral action {np.abs(xi).max()} N > clamp"
    _, again = _touchdowns(run)
    free = np.flatnonzero((t > T_LIFT) & (np.arange(len(t)) < again))
    assert len(free) > 20, f"contact was lost for only {len(free)} samples"
    assert np.all(np.abs(f[free]) < 1e-9), "the lifted part still touched the face"
    growth = np.diff(np.abs(xi[free])).max()
    assert growth <= 1e-12, f"integral action grew by {growth} N out of contact"


def test_recontact_without_overshoot_beyond_bound(run):
    f = run["f"]
    first, again = _touchdowns(run)
    peak0, peak1 = np.abs(f[first : first + 30]).max(), np.abs(f[again : again + 30]).max()
    assert peak1 <= 1.1 * peak0, f"re-contact impact {peak1:.0f} N vs first touchdown {peak0:.0f} N"
    assert _after(f, again) <= _after(f, first) + 0.05 * REF, (
        f"after re-contact |f| reached {_after(f, again):.2f} N, first touchdown "
        f"{_after(f, first):.2f} N"
    )


@pytest.mark.slow
def test_windup_would_break_the_bounds():
    """The bounds above can fail: an integrator wound up to its clamp breaks them."""
    r = _press_lift_press(force_windup=True)
    f = r["f"]
    first, again = _touchdowns(r)
    peak0, peak1 = np.abs(f[first : first + 30]).max(), np.abs(f[again : again + 30]).max()
    assert peak1 > 1.1 * peak0 or _after(f, again) > _after(f, first) + 0.05 * REF, (
        "a wound-up integrator passed the re-contact bounds: they detect nothing"
    )
