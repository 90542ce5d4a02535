"""Controllers on the real station: the 7-DOF arm under impedance, the stage under admittance."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, VectorLogSink

from precise_insert.controllers.wiring import add_default_controller
from precise_insert.scenarios import make_scenario
from precise_insert.station import add_insertion_station


def test_arm_impedance_tracks_a_2mm_lift_with_limits_respected():
    scenario = make_scenario("frame_insert")
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=scenario)
    ctrl = add_default_controller(
        builder=builder, station=station, scenario=scenario, connect_desired=False
    )
    plant = station.plant
    X0 = plant.CalcRelativeTransform(
        plant.CreateDefaultContext(), plant.world_frame(), station.frame_E
    )
    X_des = RigidTransform(X0.rotation(), X0.translation() + [0.0, 0.0, 2e-3])
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X_des)))
    builder.Connect(src.get_output_port(), ctrl.GetInputPort("X_WE_desired"))
    log = builder.AddSystem(VectorLogSink(7, scenario.control_period))
    builder.Connect(ctrl.GetOutputPort("arm_torque_commanded"), log.get_input_port())
    sim = Simulator(builder.Build())
    sim.AdvanceTo(1.5)
    pc = plant.GetMyContextFromRoot(sim.get_context())
    X = plant.CalcRelativeTransform(pc, plant.world_frame(), station.frame_E)
    err = X.translation() - X_des.translation()
    assert np.linalg.norm(err) < 1e-4, f"arm E off the desired pose by {err} m"
    u = log.FindLog(sim.get_context()).data()
    limits = ctrl.arm_model.effort_limits()
    assert np.all(np.abs(u) <= limits[:, None] + 1e-9), "arm torque above its effort limit"


def test_stage_admittance_runs_the_micro_peg_station():
    scenario = make_scenario("micro_peg")
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=scenario)
    add_default_controller(builder=builder, station=station, scenario=scenario)
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.2)
    pc = station.plant.GetMyContextFromRoot(sim.get_context())
    q = station.plant.GetPositions(pc, station.robot_instance)
    # Out of contact the admittance holds q0, quantised to the stage resolution (PD sag < 2 µm).
    tol = np.asarray(scenario.controller.admittance.resolution) / 2 + 2e-6
    assert np.all(np.isfinite(q)), f"non-finite stage state {q}"
    assert np.all(np.abs(q - station.q0) <= tol), f"stage drifted: {q - station.q0}"
