"""The arm's joint-PD impedance mode: eq 5's spring at an update, tracking, long periods."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from precise_insert.controllers.impedance import CartesianImpedanceController
from precise_insert.controllers.joint_pd_impedance import (
    JointPdImpedanceController,
    add_joint_pd_impedance_controller,
    joint_gains,
)
from precise_insert.controllers.wiring import add_arm_controller
from precise_insert.scenarios import apply_overrides, make_scenario
from precise_insert.station import add_insertion_station


def _station(scenario):
    builder = DiagramBuilder()
    return builder, add_insertion_station(builder=builder, scenario=scenario)


def _X0(station) -> RigidTransform:
    plant = station.plant
    return plant.CalcRelativeTransform(
        plant.CreateDefaultContext(), plant.world_frame(), station.frame_E
    )


def _controller(station, scenario, period):
    return JointPdImpedanceController(
        plant=station.plant,
        frame_E=station.frame_E,
        gains=scenario.controller.impedance,
        control_period=period,
        model_instance=station.robot_instance,
    )


def _fixed_context(ctrl, station, X_des):
    context = ctrl.CreateDefaultContext()
    q0 = station.q0
    ctrl.GetInputPort("robot_state_measured").FixValue(
        context, np.concatenate([q0, np.zeros(len(q0))])
    )
    ctrl.GetInputPort("X_WE_desired").FixValue(context, AbstractValue.Make(X_des))
    return context


def test_update_applies_eq5_spring_and_gravity_compensation():
    scenario = make_scenario("frame_insert")
    _, station = _station(scenario)
    ctrl = _controller(station, scenario, scenario.control_period)
    X0 = _X0(station)
    plant, q0 = station.plant, station.q0
    pc = plant.CreateDefaultContext()
    tau_g = plant.GetVelocitiesFromArray(
        station.robot_instance, plant.CalcGravityGeneralizedForces(pc)
    )
    # Zero pose error: the targets are the measured q, the feed-forward cancels gravity.
    x_d, u_ff = ctrl.targets(_fixed_context(ctrl, station, X0))
    np.testing.assert_allclose(x_d[:7], q0, atol=1e-12, err_msg="q_d moved at zero error")
    np.testing.assert_allclose(u_ff, -tau_g, atol=1e-9, err_msg="u_ff is not -τ_g")
    # A 10 µm target step along x: PD + feed-forward at the update = Jᵀ S δ (eq 5's spring).
    delta = np.array([0.0, 0.0, 0.0, 1e-5, 0.0, 0.0])
    X_des = RigidTransform(X0.rotation(), X0.translation() + delta[3:])
    x_d, u_ff = ctrl.targets(_fixed_context(ctrl, station, X_des))
    tau = -ctrl.kp * (q0 - x_d[:7]) + u_ff + tau_g
    J = ctrl.arm_model.terms(q0, np.zeros(7)).J
    expected = J.T @ np.asarray(scenario.controller.impedance.stiffness) @ delta
    err = np.linalg.norm(tau - expected) / np.linalg.norm(expected)
    assert err < 1e-9, f"update torque {tau} differs from Jᵀ S δ = {expected} ({err:.2e})"


def test_joint_gains_are_jt_s_j_and_actuators_carry_their_diagonal():
    scenario = make_scenario("peg_skill")
    builder, station = _station(scenario)
    ctrl = add_joint_pd_impedance_controller(
        builder=builder,
        plant=station.plant,
        frame_E=station.frame_E,
        gains=scenario.controller.impedance,
        control_period=scenario.control_period,
        model_instance=station.robot_instance,
    )
    terms = ctrl.arm_model.terms(station.q0, np.zeros(7))
    K, B = joint_gains(terms, scenario.controller.impedance)
    S = np.asarray(scenario.controller.impedance.stiffness)
    np.testing.assert_allclose(K, terms.J.T @ S @ terms.J + 5.0 * np.eye(7), rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(B) > 0), "joint damping is not positive definite"
    plant = station.plant
    for i, index in enumerate(plant.GetJointActuatorIndices(station.robot_instance)):
        gains = plant.get_joint_actuator(index).get_controller_gains()
        assert gains.p == pytest.approx(K[i, i]) and gains.d == pytest.approx(B[i, i]), (
            f"actuator {i} gains ({gains.p}, {gains.d}) != diag (K, B) ({K[i, i]}, {B[i, i]})"
        )


def _hold_lift(scenario, lift=2e-3, duration=1.5):
    builder, station = _station(scenario)
    ctrl = add_arm_controller(
        builder=builder,
        station=station,
        kind="joint_pd",
        gains=scenario.controller.impedance,
        control_period=scenario.control_period,
    )
    X0 = _X0(station)
    X_des = RigidTransform(X0.rotation(), X0.translation() + [0.0, 0.0, lift])
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_des)))
    builder.Connect(src.get_output_port(), ctrl.GetInputPort("X_WE_desired"))
    sim = Simulator(builder.Build())
    sim.AdvanceTo(duration)
    pc = station.plant.GetMyContextFromRoot(sim.get_context())
    X = station.plant.CalcRelativeTransform(pc, station.plant.world_frame(), station.frame_E)
    return X.translation() - X_des.translation()


def test_joint_pd_tracks_a_lift_at_a_period_the_torque_law_refuses():
    # 20 ms: ω·h of the explicit torque law is 0.39 > 0.3, so it is refused; the
    # implicit joint PD carries the damping, and only the coupling stiffness is explicit.
    scenario = apply_overrides(
        make_scenario("frame_insert"), ["time_step=0.02", "control_period=0.02"]
    )
    _, station = _station(scenario)
    with pytest.raises(ValueError, match="discrete-time bound"):
        CartesianImpedanceController(
            plant=station.plant,
            frame_E=station.frame_E,
            gains=scenario.controller.impedance,
            control_period=scenario.control_period,
            model_instance=station.robot_instance,
        )
    # The diagonal damping couples the task into the slow posture mode (k₀ = 5 N·m/rad
    # against diag B ≈ 5–36 N·m·s/rad): the last 0.1 mm settles over seconds
    # (torque law at 1 ms: < 0.1 mm after 1.5 s, test_station_arm). Measured at 20 ms:
    # 0.23 mm after 1.5 s, 0.054 mm after 3 s.
    err_mid, err_end = _hold_lift(scenario, duration=1.5), _hold_lift(scenario, duration=3.0)
    assert np.all(np.isfinite(err_end)), f"non-finite pose error {err_end}"
    assert np.linalg.norm(err_end) < 1e-4, f"joint-PD arm off a 2 mm lift by {err_end} m at 3 s"
    assert np.linalg.norm(err_end) < 0.5 * np.linalg.norm(err_mid), (
        f"joint-PD arm not converging: error {err_mid} m at 1.5 s, {err_end} m at 3 s"
    )


def test_arm_mode_is_validated():
    with pytest.raises(ValueError, match="controller.arm_mode.*'bogus'"):
        apply_overrides(make_scenario("frame_insert"), ["controller.arm_mode=bogus"])
