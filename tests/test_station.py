"""The insertion station: every preset builds and simulates; ports; seeds."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from precise_insert.scenarios import make_scenario, preset_names
from precise_insert.station import make_insertion_station

PORTS_OUT = (
    "robot_state_measured",
    "wrench_sensor_true",
    "X_WE",
    "V_WE",
    "X_WH",
    "F_E_W_true",
    "contact_results",
    "query_object",
)


def _hold_input(station, context):
    """Hold the robot where it starts: stage targets q0, arm gravity torques."""
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    if station.HasInputPort("stage_position_commanded"):
        stage = plant.GetModelInstanceByName("micro_stage")
        q0 = plant.GetPositions(plant_context, stage)
        station.GetInputPort("stage_position_commanded").FixValue(context, q0)
        return
    arm = plant.GetModelInstanceByName("arm7")
    tau_g = plant.CalcGravityGeneralizedForces(plant_context)
    station.GetInputPort("arm_torque_commanded").FixValue(
        context, -plant.GetVelocitiesFromArray(arm, tau_g)
    )


@pytest.mark.parametrize("name", preset_names())
def test_preset_builds_and_simulates(name):
    scenario = make_scenario(name)
    station = make_insertion_station(scenario)
    for port in PORTS_OUT:
        assert station.HasOutputPort(port), f"{name}: missing output port {port}"
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    _hold_input(station, context)
    X_WH = station.GetOutputPort("X_WH").Eval(context)
    X_HE0 = X_WH.inverse() @ station.GetOutputPort("X_WE").Eval(context)
    gap = X_HE0.translation()[2]
    assert gap >= scenario.robot.standoff - 1e-9, f"{name}: part starts {gap} m above the hole"
    simulator.AdvanceTo(0.1)
    X_HE1 = X_WH.inverse() @ station.GetOutputPort("X_WE").Eval(context)
    drift = np.linalg.norm(X_HE1.translation() - X_HE0.translation())
    assert drift < 20e-6, f"{name}: held robot drifted {drift} m in 0.1 s"
    assert np.all(np.isfinite(station.GetOutputPort("F_E_W_true").Eval(context)))


@pytest.mark.parametrize("name", ["micro_peg", "frame_insert"])
def test_sensor_reads_part_weight_in_sensor_frame(name):
    scenario = make_scenario(name, seed=0)
    scenario.pose_error.tilt = 0.0
    scenario.pose_error.position_xy = 0.0
    station = make_insertion_station(scenario)
    simulator = Simulator(station)
    context = simulator.get_mutable_context()
    _hold_input(station, context)
    simulator.AdvanceTo(0.05)
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyContextFromRoot(context)
    peg = plant.GetBodyByName("peg")
    weight = peg.get_mass(plant_context) * 9.81
    wrench = station.GetOutputPort("wrench_sensor_true").Eval(context)
    frame_S = plant.GetFrameByName("ft_sensor")
    R_WS = frame_S.CalcPoseInWorld(plant_context).rotation()
    f_W = R_WS @ wrench[3:]
    np.testing.assert_allclose(
        f_W,
        [0, 0, -weight],
        atol=0.01 * weight,
        err_msg=f"{name}: the part must push the sensor down by its weight (in W)",
    )


def test_same_seed_same_start_and_different_seed_differs():
    scenario = make_scenario("micro_peg")

    def start(seed):
        station = make_insertion_station(scenario, seed=seed)
        context = station.CreateDefaultContext()
        X_WH = station.GetOutputPort("X_WH").Eval(context)
        return (X_WH.inverse() @ station.GetOutputPort("X_WE").Eval(context)).GetAsMatrix4()

    np.testing.assert_array_equal(start(3), start(3))
    assert np.max(np.abs(start(3) - start(4))) > 1e-7, "different seeds gave the same start"


def test_bad_inputs_raise():
    with pytest.raises(TypeError, match="Scenario"):
        make_insertion_station("micro_peg")
    with pytest.raises(ValueError, match="seed"):
        make_insertion_station(make_scenario("micro_peg"), seed=-1)


def test_package_import_is_light():
    import subprocess
    import sys

    code = (
        "import sys, precise_insert; "
        "heavy = [m for m in ('pydrake', 'torch', 'gymnasium') if m in sys.modules]; "
        "print(','.join(heavy))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"import precise_insert pulled in {out.stdout.strip()}"
    import precise_insert

    assert precise_insert.make_scenario("micro_peg").name == "micro_peg"
