"""OSQP torque allocation: exact when unconstrained, optimal when limits bind,
deterministic given its arguments (and so given the Context), never raising."""

import numpy as np
import scipy.optimize
from plants import make_gantry_diagram
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import ConstantValueSource, VectorLogSink

from precise_insert.configs.controllers import ImpedanceGains
from precise_insert.controllers.allocation import TorqueAllocator
from precise_insert.controllers.impedance import add_cartesian_impedance_controller
from precise_insert.controllers.limits import torque_bounds

H = 1e-3


def _problem(seed=0, n=7):
    rng = np.random.default_rng(seed)
    J_bar = rng.normal(size=(n, 6))
    u_des = rng.normal(scale=10.0, size=n)
    return J_bar, u_des


def test_equals_unconstrained_solution_when_no_limit_binds():
    J_bar, u_des = _problem()
    alloc = TorqueAllocator(7)
    res = alloc.solve(u_des, J_bar, -100 * np.ones(7), 100 * np.ones(7), np.zeros(7))
    assert np.allclose(res.u, u_des, atol=1e-6), (
        f"QP moved an unconstrained torque: {res.u - u_des}"
    )
    assert not res.saturated, "saturation flag set without active limit"
    assert not res.failed, f"OSQP failed on an easy problem: {res.status}"


def test_matches_scipy_bounded_least_squares_when_limits_bind():
    J_bar, u_des = _problem(1)
    lo, hi = -5 * np.ones(7), 5 * np.ones(7)
    alloc = TorqueAllocator(7, regularization=1e-4)
    u, sat, _, failed, status = alloc.solve(u_des, J_bar, lo, hi, np.zeros(7))
    # Same cost as ½‖A(u − u_des)‖² with A = [J̄ᵀ; √ε I].
    A = np.vstack([J_bar.T, np.sqrt(1e-4) * np.eye(7)])
    ref = scipy.optimize.lsq_linear(A, A @ u_des, bounds=(lo, hi), tol=1e-12).x
    assert not failed, f"OSQP failed: {status}"
    assert sat, "limits bind but saturation flag is off"
    assert np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12), f"bounds violated: {u}"
    assert np.allclose(u, ref, atol=1e-4), f"OSQP {u} vs scipy {ref}"


def test_result_depends_on_arguments_only_not_on_earlier_solves():
    J_bar, u_des = _problem(2)
    lo, hi = -4 * np.ones(7), 4 * np.ones(7)
    warm_u, warm_y = np.full(7, 0.5), np.linspace(-1.0, 1.0, 7)
    alloc = TorqueAllocator(7)
    first = alloc.solve(u_des, J_bar, lo, hi, warm_u, warm_y)
    # Earlier solves on other data adapt OSQP's ρ inside the workspace...
    for seed in range(3, 12):
        J_other, u_other = _problem(seed)
        alloc.solve(50 * u_other, 30 * J_other, -np.ones(7), np.ones(7), np.zeros(7))
    again = alloc.solve(u_des, J_bar, lo, hi, warm_u, warm_y)
    fresh = TorqueAllocator(7).solve(u_des, J_bar, lo, hi, warm_u, warm_y)
    # ...but the same arguments must still give bitwise the same torque and duals.
    assert np.array_equal(first.u, again.u) and np.array_equal(first.y, again.y), (
        f"history changed the allocation: {first.u - again.u}, duals {first.y - again.y}"
    )
    assert np.array_equal(first.u, fresh.u), f"fresh allocator differs: {first.u - fresh.u}"


def test_solver_failure_falls_back_to_clipped_torque_with_flag():
    J_bar, u_des = _problem(4)
    lo, hi = -3 * np.ones(7), 3 * np.ones(7)
    res = TorqueAllocator(7, max_iter=1).solve(u_des, J_bar, lo, hi, np.zeros(7))
    assert res.failed, f"one OSQP iteration cannot reach eps 1e-9, status {res.status!r}"
    assert "max" in res.status.lower(), f"unexpected status {res.status!r}"
    assert np.array_equal(res.u, np.clip(u_des, lo, hi)), f"fallback {res.u} is not the clip"
    assert res.saturated and np.array_equal(res.y, np.zeros(7))


def test_rate_bounds_keep_lower_below_upper():
    lo, hi = torque_bounds(np.array([1.0, 1.0]), np.array([5.0, -5.0]), 10.0, 1e-3)
    assert np.all(lo <= hi), f"inconsistent bounds {lo} {hi}"
    # The magnitude limit wins over the rate limit when the previous torque is outside it.
    assert np.allclose(lo, [1.0, -1.0]) and np.allclose(hi, [1.0, -1.0]), f"{lo} {hi}"
    lo, hi = torque_bounds(np.array([10.0]), np.array([2.0]), 100.0, 1e-2)
    assert np.allclose([lo[0], hi[0]], [1.0, 3.0]), f"rate box {lo} {hi}"


def _saturating_gantry(max_iter=4000):
    """Gantry under impedance control with a 4 N effort limit and a 5 cm step target."""
    builder, plant, _, instance, frame_E = make_gantry_diagram(H, effort_limit=4.0)
    plant.Finalize()
    gains = ImpedanceGains(stiffness=np.diag([30.0] * 3 + [400.0] * 3).tolist(), allocation="qp")
    ctrl = add_cartesian_impedance_controller(
        builder=builder,
        plant=plant,
        frame_E=frame_E,
        gains=gains,
        control_period=H,
        model_instance=instance,
    )
    if max_iter != 4000:
        ctrl._allocator = TorqueAllocator(6, max_iter=max_iter)
    target = RigidTransform([0.05, -0.03, 0.04])
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(target)))
    builder.Connect(
        plant.get_state_output_port(instance), ctrl.GetInputPort("robot_state_measured")
    )
    builder.Connect(src.get_output_port(), ctrl.GetInputPort("X_WE_desired"))
    builder.Connect(
        ctrl.GetOutputPort("arm_torque_commanded"), plant.get_actuation_input_port(instance)
    )
    logs = {}
    for name, size in (
        ("arm_torque_commanded", 6),
        ("torque_saturated", 1),
        ("allocation_failed", 2),
    ):
        logs[name] = builder.AddSystem(VectorLogSink(size, H))
        builder.Connect(ctrl.GetOutputPort(name), logs[name].get_input_port())
    sim = Simulator(builder.Build())
    return sim, logs


def _episode(sim, logs, start, t_end=0.15):
    ctx = sim.get_mutable_context()
    ctx.SetTimeStateAndParametersFrom(start)
    for sink in logs.values():
        sink.FindMutableLog(ctx).Clear()
    sim.Initialize()
    sim.AdvanceTo(t_end)
    return {name: sink.FindLog(ctx).data().copy() for name, sink in logs.items()}


def test_two_simulations_from_one_context_give_bitwise_identical_torques():
    sim, logs = _saturating_gantry()
    start = sim.get_context().Clone()
    a = _episode(sim, logs, start)
    b = _episode(sim, logs, start)
    saturated = a["torque_saturated"][0]
    assert saturated.sum() > 20, f"limits bound in only {saturated.sum()} updates; OSQP barely ran"
    assert a["allocation_failed"][1, -1] == 0, "OSQP failed on the gantry"
    diff = np.abs(a["arm_torque_commanded"] - b["arm_torque_commanded"]).max()
    assert np.array_equal(a["arm_torque_commanded"], b["arm_torque_commanded"]), (
        f"torques differ between two runs from one Context by up to {diff} N·m"
    )


def test_osqp_failure_in_the_loop_is_flagged_not_raised():
    sim, logs = _saturating_gantry(max_iter=1)
    out = _episode(sim, logs, sim.get_context().Clone(), t_end=0.05)
    flags, count = out["allocation_failed"]
    assert count[-1] > 0 and count[-1] == flags.sum(), f"fallback count {count[-1]} vs flags"
    u = out["arm_torque_commanded"]
    assert np.all(np.isfinite(u)) and np.abs(u).max() <= 4.0 + 1e-12, "fallback left the box"


def test_refined_solution_matches_scipy_to_solver_precision_over_many_problems():
    alloc = TorqueAllocator(7, regularization=1e-4)
    worst = 0.0
    for seed in range(20, 40):
        J_bar, u_des = _problem(seed)
        lo, hi = -5 * np.ones(7), 5 * np.ones(7)
        res = alloc.solve(u_des, J_bar, lo, hi, np.zeros(7))
        A = np.vstack([J_bar.T, np.sqrt(1e-4) * np.eye(7)])
        ref = scipy.optimize.lsq_linear(A, A @ u_des, bounds=(lo, hi), tol=1e-12).x
        worst = max(worst, float(np.abs(res.u - ref).max()))
    # OSQP's ADMM alone is accurate to ~eps (1e-4 relative); the active-set
    # refinement makes it exact up to the reference's own tolerance.
    assert worst < 1e-7, f"allocation differs from scipy's bounded least squares by {worst:.2e}"


def test_solves_write_nothing_to_stdout_or_stderr(capfd):
    alloc = TorqueAllocator(7)
    rng = np.random.default_rng(0)
    for _ in range(50):
        J_bar = rng.normal(size=(7, 6))
        u_des = rng.normal(scale=3.0, size=7)
        # A bound exceeded by a hair: the dual is so small that OSQP's own polish
        # saw no active set and printed "Polishing not needed" (osqp 1.1.3).
        u_des[0] = 5.0 + 10 ** rng.uniform(-9, -3)
        alloc.solve(u_des, J_bar, -5 * np.ones(7), 5 * np.ones(7), np.zeros(7))
    out, err = capfd.readouterr()
    assert out == "" and err == "", f"allocator printed: stdout={out!r} stderr={err!r}"
