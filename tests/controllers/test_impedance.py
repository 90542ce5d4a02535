"""Cartesian impedance controller: step response, gravity, limits, bad input."""

import math

import numpy as np
import pytest
from plants import make_gantry_diagram, z_mass
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import ConstantValueSource, VectorLogSink

from precise_insert.configs.controllers import ImpedanceGains
from precise_insert.controllers.impedance import (
    CartesianImpedanceController,
    add_cartesian_impedance_controller,
    modal_damping,
)

H = 1e-3


def _diag(rot, trans):
    return np.diag([rot] * 3 + [trans] * 3).tolist()


def _run(gains, X_des, t_end, effort_limit=200.0, q0=None):
    builder, plant, _, instance, frame_E = make_gantry_diagram(H, effort_limit)
    plant.Finalize()
    ctrl = add_cartesian_impedance_controller(
        builder=builder,
        plant=plant,
        frame_E=frame_E,
        gains=gains,
        control_period=H,
        model_instance=instance,
    )
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_des)))
    builder.Connect(
        plant.get_state_output_port(instance), ctrl.GetInputPort("robot_state_measured")
    )
    builder.Connect(src.get_output_port(), ctrl.GetInputPort("X_WE_desired"))
    builder.Connect(
        ctrl.GetOutputPort("arm_torque_commanded"), plant.get_actuation_input_port(instance)
    )
    log_x = builder.AddSystem(VectorLogSink(12, H))
    builder.Connect(plant.get_state_output_port(instance), log_x.get_input_port())
    log_u = builder.AddSystem(VectorLogSink(6, H))
    builder.Connect(ctrl.GetOutputPort("arm_torque_commanded"), log_u.get_input_port())
    diagram = builder.Build()
    sim = Simulator(diagram)
    if q0 is not None:
        plant.SetPositions(
            plant.GetMyMutableContextFromRoot(sim.get_mutable_context()), instance, q0
        )
    sim.AdvanceTo(t_end)
    ctx = sim.get_context()
    return log_x.FindLog(ctx), log_u.FindLog(ctx), ctrl


def test_free_space_step_matches_design_frequency_and_damping():
    zeta, k = 0.4, 400.0
    gains = ImpedanceGains(
        stiffness=_diag(30.0, k),
        damping_ratio=zeta,
        nullspace_stiffness=0.0,
        nullspace_damping=0.0,
        allocation="clip",
    )
    step = 5e-3
    xlog, _, _ = _run(gains, RigidTransform([0.0, 0.0, step]), 2.0)
    t, z = xlog.sample_times(), xlog.data()[2]
    wn_design = math.sqrt(k / z_mass())
    i_peak = int(np.argmax(z))
    overshoot = (z[i_peak] - step) / step
    zeta_meas = -math.log(overshoot) / math.sqrt(math.pi**2 + math.log(overshoot) ** 2)
    wn_meas = math.pi / (t[i_peak] * math.sqrt(1 - zeta_meas**2))
    assert abs(wn_meas - wn_design) / wn_design < 0.10, f"ωn {wn_meas} vs design {wn_design}"
    assert abs(zeta_meas - zeta) / zeta < 0.10, f"ζ {zeta_meas} vs design {zeta}"
    assert abs(z[-1] - step) < 2e-5, f"steady-state error {z[-1] - step} m under gravity"


def test_orientation_and_lateral_step_converge_with_gravity():
    gains = ImpedanceGains(allocation="qp")
    X_des = RigidTransform(RollPitchYaw(0.05, -0.03, 0.02), [2e-3, -1e-3, 1e-3])
    xlog, ulog, _ = _run(gains, X_des, 1.5)
    q_end = xlog.data()[:6, -1]
    assert np.allclose(q_end[:3], [2e-3, -1e-3, 1e-3], atol=2e-5), f"position {q_end[:3]}"
    # Gantry joints rotate about the moving x, then y, then z axes: R = Rx Ry Rz.
    R_end = (
        RotationMatrix.MakeXRotation(q_end[3])
        @ RotationMatrix.MakeYRotation(q_end[4])
        @ RotationMatrix.MakeZRotation(q_end[5])
    )
    ang = (R_end.inverse() @ X_des.rotation()).ToAngleAxis().angle()
    assert ang < 1e-3, f"orientation error {ang} rad"


def test_torque_limits_never_exceeded():
    limit = 5.0
    gains = ImpedanceGains(
        stiffness=_diag(30.0, 600.0),
        torque_limit=[limit] * 6,
        torque_rate_limit=2000.0,
        allocation="qp",
    )
    xlog, ulog, _ = _run(gains, RigidTransform([0.05, 0.0, 0.05]), 0.3)
    u = ulog.data()
    assert np.max(np.abs(u)) <= limit + 1e-9, f"torque {np.max(np.abs(u))} exceeds {limit}"
    du = np.abs(np.diff(u, axis=1)) / H
    assert du.max() <= 2000.0 * (1 + 1e-9), f"rate {du.max()} exceeds 2000 N·m/s"
    assert np.all(np.isfinite(xlog.data()))


def test_modal_damping_gives_requested_ratio():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(6, 6))
    Lam = A @ A.T + 6 * np.eye(6)
    B = rng.normal(size=(6, 6))
    S = B @ B.T + 6 * np.eye(6)
    D = modal_damping(S, Lam, 0.7)
    import control

    sys_ = control.ss(
        np.block(
            [[np.zeros((6, 6)), np.eye(6)], [-np.linalg.solve(Lam, S), -np.linalg.solve(Lam, D)]]
        ),
        np.zeros((12, 1)),
        np.zeros((1, 12)),
        0,
    )
    _, zetas, _ = control.damp(sys_, doprint=False)
    assert np.allclose(zetas, 0.7, atol=1e-6), f"damping ratios {zetas}"


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        ({"stiffness": [[1, 2, 0, 0, 0, 0]] + np.eye(6)[1:].tolist()}, "stiffness"),
        ({"stiffness": (-np.eye(6)).tolist()}, "stiffness"),
        ({"damping": np.diag([1, 1, 1, 1, 1, -1.0]).tolist()}, "damping"),
        ({"damping_ratio": -0.1}, "damping_ratio"),
        ({"torque_limit": [1.0, 2.0]}, "torque_limit"),
        ({"stiffness": _diag(30.0, 1e8)}, "discrete-time"),
        ({"damping": _diag(1.0, 5e3)}, "discrete-time"),
    ],
)
def test_bad_gains_raise_value_error_naming_field(kwargs, needle):
    builder, plant, _, instance, frame_E = make_gantry_diagram(H)
    plant.Finalize()
    with pytest.raises(ValueError, match=needle):
        CartesianImpedanceController(
            plant=plant,
            frame_E=frame_E,
            gains=ImpedanceGains(**kwargs),
            control_period=H,
            model_instance=instance,
        )


def test_missized_state_port_is_rejected():
    builder, plant, _, instance, frame_E = make_gantry_diagram(H)
    plant.Finalize()
    ctrl = CartesianImpedanceController(
        plant=plant,
        frame_E=frame_E,
        gains=ImpedanceGains(),
        control_period=H,
        model_instance=instance,
    )
    ctx = ctrl.CreateDefaultContext()
    with pytest.raises((ValueError, RuntimeError)):
        ctrl.GetInputPort("robot_state_measured").FixValue(ctx, np.zeros(5))
