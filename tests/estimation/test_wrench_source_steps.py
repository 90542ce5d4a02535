"""The envs' "estimated" wrench source against the plant's true wrench at every env step (slow).

The envs wire :func:`add_wrench_source` with the controller's commanded torque
and the station's measured state (no friction, no measurement noise). Here the
same builder runs on the validation rig's first phases (free motion, a press
onto the bearing's top face, the −15 N step) at every plant step an arm preset
ships, with that preset's contact properties, and its estimate is compared
with ``F_E_W_true`` from the contact results. Issue 24: at a 5 ms step the 1 ms
observer was ~1.7 N off laterally. (shaft_bearing's own stiff Hunt–Crossley
shaft is not run at 5 ms: no preset ships that pair, and it chatters there.)
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from precise_insert.estimation.validation import BIAS_LIMIT, PHASES
from precise_insert.estimation.validation_rig import FORCE_STEP, ValidationController
from precise_insert.estimation.wrench_source import add_wrench_source
from precise_insert.scenarios import make_scenario, preset_names

pytestmark = pytest.mark.slow

def _arm_steps() -> list[tuple[float, float, str]]:
    """(plant step, control period, the first arm preset shipping them), one per pair."""
    cases: dict = {}
    for name in preset_names():
        s = make_scenario(name)
        if s.robot.kind == "arm":
            cases.setdefault((s.time_step, s.control_period), name)
    return sorted((h, c, name) for (h, c), name in cases.items())


ARM_STEPS = _arm_steps()
AXES = ("f_x", "f_y", "f_z")


def _press(time_step: float, control_period: float, preset: str):
    """(t, true F_E_W, estimated F_E_W) of the rig's free motion and press on
    shaft_bearing's parts with ``preset``'s contact properties."""
    from precise_insert.station import add_insertion_station

    scenario = make_scenario("shaft_bearing")
    scenario.time_step, scenario.control_period = time_step, control_period
    scenario.contact = make_scenario(preset).contact
    scenario.estimation.wrench_source = "estimated"
    scenario.validate()
    builder = DiagramBuilder()
    h = add_insertion_station(builder=builder, scenario=scenario)
    plant = h.plant
    ctx0 = plant.CreateDefaultContext()
    X_WE0 = plant.CalcRelativeTransform(ctx0, plant.world_frame(), h.frame_E)
    ctrl = builder.AddSystem(
        ValidationController(
            plant=plant,
            frame_E=h.frame_E,
            robot_instance=h.robot_instance,
            X_WE0=X_WE0,
            top_height=X_WE0.translation()[2] - h.X_WH.translation()[2],
            period=control_period,
        )
    )
    builder.Connect(h.ports["robot_state_measured"], ctrl.get_input_port())
    builder.Connect(ctrl.get_output_port(), h.ports["arm_torque_commanded"])
    source = add_wrench_source(
        builder=builder, station=h, scenario=scenario, torque_port=ctrl.get_output_port()
    )
    truth = LogVectorOutput(h.ports["F_E_W_true"], builder, control_period)
    estimate = LogVectorOutput(source.port, builder, control_period)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(PHASES["constant_contact"][1])
    root = simulator.get_context()
    t = truth.FindLog(root).sample_times()
    return t, truth.FindLog(root).data(), estimate.FindLog(root).data()


@pytest.mark.parametrize(
    ("time_step", "control_period", "preset"),
    ARM_STEPS,
    ids=[f"{1e3 * h:g}ms" for h, _, _ in ARM_STEPS],
)
def test_estimated_wrench_source_matches_the_true_wrench(time_step, control_period, preset):
    t, truth, estimate = _press(time_step, control_period, preset)
    assert np.all(np.isfinite(estimate)), f"non-finite estimate at a {time_step} s step"
    where = (
        f"at a {1e3 * time_step:g} ms plant step ({1e3 * control_period:g} ms control, "
        f"{preset}'s contact)"
    )
    free = (t >= PHASES["free_motion"][0]) & (t < PHASES["free_motion"][1])
    press = (t >= PHASES["constant_contact"][0] + 0.2) & (t < PHASES["constant_contact"][1])
    # The part pushes down with 15 N: the top face pushes it up (+z_W) with as much.
    assert np.mean(truth[5, press]) > 0.9 * abs(FORCE_STEP), (
        f"the press did not reach the −15 N step {where}: mean true contact f_z "
        f"{np.mean(truth[5, press]):.2f} N"
    )
    for name, window in (("free motion", free), ("constant contact", press)):
        bias = np.mean(estimate[3:, window] - truth[3:, window], axis=1)
        for axis, value in zip(AXES, bias, strict=True):
            assert abs(value) <= BIAS_LIMIT, (
                f"estimated {axis} is {value:+.3f} N off the true wrench on average in {name} "
                f"{where} (limit ±{BIAS_LIMIT:.2f} N)"
            )
    err = np.linalg.norm(estimate[3:, press] - truth[3:, press], axis=0)
    rms = float(np.sqrt(np.mean(err**2)))
    assert rms <= 0.05 * abs(FORCE_STEP), (
        f"estimated force RMS error {rms:.3f} N in constant contact {where} "
        f"(limit 5 % of 15 N = {0.05 * abs(FORCE_STEP):.2f} N)"
    )
