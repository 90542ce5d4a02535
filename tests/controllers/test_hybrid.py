"""Hybrid force/impedance controller against a rigid table; anti-windup; tilt clamp."""

import math

import numpy as np
import pytest
from plants import make_gantry_over_table
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import ConstantValueSource, VectorLogSink

from precise_insert.configs.controllers import HybridGains
from precise_insert.controllers.hybrid import (
    HybridForceImpedanceController,
    add_hybrid_force_impedance_controller,
    clamp_tilt,
    tilt_angle,
)

H = 1e-3


def _build(gains, X_des=None, gap=5e-3, mu=0.3):
    builder, plant, instance, frame_E, wrench = make_gantry_over_table(H, gap=gap, mu=mu)
    ctrl = add_hybrid_force_impedance_controller(
        builder=builder,
        plant=plant,
        frame_E=frame_E,
        gains=gains,
        control_period=H,
        model_instance=instance,
    )
    X_des = X_des or RigidTransform([1e-3, -1e-3, 0.0])
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_des)))
    builder.Connect(
        plant.get_state_output_port(instance), ctrl.GetInputPort("robot_state_measured")
    )
    builder.Connect(src.get_output_port(), ctrl.GetInputPort("X_WE_desired"))
    builder.Connect(wrench.get_output_port(), ctrl.GetInputPort("F_E_W_measured"))
    builder.Connect(
        ctrl.GetOutputPort("arm_torque_commanded"), plant.get_actuation_input_port(instance)
    )
    f_log = builder.AddSystem(VectorLogSink(6, H))
    builder.Connect(wrench.get_output_port(), f_log.get_input_port())
    x_log = builder.AddSystem(VectorLogSink(12, H))
    builder.Connect(plant.get_state_output_port(instance), x_log.get_input_port())
    i_log = builder.AddSystem(VectorLogSink(6, H))
    builder.Connect(ctrl.GetOutputPort("force_integral_estimated"), i_log.get_input_port())
    diagram = builder.Build()
    return diagram, plant, instance, ctrl, f_log, x_log, i_log


def test_tracks_minus_15_newton_on_rigid_table_within_5_percent():
    gains = HybridGains()
    # Frictionless table, so the x/y impedance (250 N/m) can pull the tool sideways.
    diagram, plant, instance, ctrl, f_log, x_log, _ = _build(gains, mu=0.0)
    sim = Simulator(diagram)
    sim.AdvanceTo(2.0)
    ctx = sim.get_context()
    log = f_log.FindLog(ctx)
    t, fz_contact = log.sample_times(), log.data()[5]
    f_applied = -fz_contact[t > 1.5]  # tool on table = −(table on tool)
    mean = f_applied.mean()
    assert abs(mean - (-15.0)) < 0.05 * 15.0, f"steady force {mean} N, want −15 N ± 5 %"
    assert np.ptp(f_applied) < 0.05 * 15.0, f"force ripple {np.ptp(f_applied)} N"
    q = x_log.FindLog(ctx).data()[:3, -1]
    assert np.allclose(q[:2], [1e-3, -1e-3], atol=5e-5), f"x/y impedance did not hold: {q[:2]}"


def test_no_windup_after_contact_loss():
    gains = HybridGains()
    diagram, plant, instance, ctrl, f_log, x_log, i_log = _build(gains)
    sim = Simulator(diagram)
    sim.AdvanceTo(1.0)
    # Lift the robot 60 mm off the table: contact is lost for a while.
    ctx = sim.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(ctx)
    q = plant.GetPositions(pc, instance)
    q[2] += 60e-3
    plant.SetPositions(pc, instance, q)
    sim.AdvanceTo(2.5)
    ictx = sim.get_context()
    t = i_log.FindLog(ictx).sample_times()
    xi = i_log.FindLog(ictx).data()[5]
    f_app = -f_log.FindLog(ictx).data()[5]
    assert np.all(np.abs(xi) <= gains.integrator_limit + 1e-12), "integrator exceeded its clamp"
    free = (t > 1.0) & (np.abs(f_app) < 1e-9)
    free_idx = np.flatnonzero(free)
    assert len(free_idx) > 20, f"contact was lost for only {len(free_idx)} samples"
    first = free_idx[0]
    run = (
        free_idx[: np.argmax(np.diff(free_idx) > 1) + 1]
        if np.any(np.diff(free_idx) > 1)
        else free_idx
    )
    assert np.all(np.abs(xi[run[1:]]) <= np.abs(xi[first]) + 1e-12), (
        f"integral action grew out of contact: max {np.abs(xi[run]).max()} N"
    )
    late = t > 2.0
    assert abs(f_app[late].mean() + 15.0) < 0.75, f"force after re-contact {f_app[late].mean()} N"


def test_tilt_clamp_projects_onto_cone():
    R = RotationMatrix.MakeXRotation(1.2)
    X = clamp_tilt(RigidTransform(R, [0.1, 0.2, 0.3]), math.pi / 4)
    assert abs(tilt_angle(X.rotation()) - math.pi / 4) < 1e-9
    assert np.allclose(X.translation(), [0.1, 0.2, 0.3])
    inside = RigidTransform(RotationMatrix.MakeYRotation(0.3), [0, 0, 0])
    assert clamp_tilt(inside, math.pi / 4).IsExactlyEqualTo(inside)


def test_residual_torque_is_clipped_to_3_nm():
    gains = HybridGains(stiffness=[4.0, 4.0, 4.0, 250.0, 250.0, 0.0])
    diagram, plant, instance, ctrl, *_ = _build(gains)
    ctx = diagram.CreateDefaultContext()
    cctx = ctrl.GetMyContextFromRoot(ctx)
    ctrl.GetInputPort("F_E_E_desired").FixValue(cctx, [10.0, -10.0, 0.0, 0, 0, 0])
    terms = ctrl.arm_model.terms(np.zeros(6), np.zeros(6))
    F = ctrl.task_wrench_E(cctx, terms)
    assert np.allclose(F[:2], [3.0, -3.0]), f"residual torque not clipped: {F[:2]}"


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"force_selection": [0, 0, 0, 0, 0, 2]}, "force_selection"),
        ({"stiffness": [4, 4, 4, 250, -1, 0]}, "stiffness"),
        ({"damping_ratio": -1.0}, "damping_ratio"),
        ({"tilt_limit": 0.0}, "tilt_limit"),
        ({"stiffness": [4, 4, 4, 1e9, 250, 0]}, "discrete-time"),
    ],
)
def test_bad_hybrid_gains(kwargs, needle):
    builder, plant, instance, frame_E, _ = make_gantry_over_table(H)
    with pytest.raises(ValueError, match=needle):
        HybridForceImpedanceController(
            plant=plant,
            frame_E=frame_E,
            gains=HybridGains(**kwargs),
            control_period=H,
            model_instance=instance,
        )
