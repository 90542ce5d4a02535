"""No NaN travels on: a non-finite input stops a controller with a reason naming it.

Each controller's periodic update is evaluated once with one input port
holding NaN. The update must raise RuntimeError (a failed run: the envs turn
it into a ``simulator_failure`` truncation) whose message names the port,
never return a state with NaN in it. A NaN robot state must raise before it
reaches the plant (Drake aborts the whole process on a NaN q, v).
"""

import numpy as np
import pytest
from plants import make_gantry_diagram
from pydrake.math import RigidTransform, RotationMatrix

from precise_insert.configs.controllers import (
    AdmittanceGains,
    BlendConfig,
    HybridGains,
    ImpedanceGains,
)
from precise_insert.controllers.admittance import StageAdmittanceController
from precise_insert.controllers.blend import DecayingBlend
from precise_insert.controllers.hybrid import HybridForceImpedanceController
from precise_insert.controllers.impedance import CartesianImpedanceController

pytestmark = pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")

NAN_POSE = RigidTransform(RotationMatrix(), [np.nan, 0.0, 0.0])


def _update(system, inputs: dict):
    context = system.CreateDefaultContext()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, value)
    values = system.EvalUniquePeriodicDiscreteUpdate(context)
    return np.concatenate([values.get_vector(i).get_value() for i in range(values.num_groups())])


def _expect_stop(system, inputs: dict, port: str):
    with pytest.raises(RuntimeError) as info:
        state = _update(system, inputs)
        assert np.isfinite(state).all(), f"{port}=NaN produced a NaN state {state}"
    assert port in str(info.value), f"message {str(info.value)!r} does not name {port!r}"


@pytest.fixture(scope="module")
def gantry():
    _, plant, _, instance, frame_E = make_gantry_diagram()
    plant.Finalize()
    return plant, instance, frame_E


def _arm_controller(gantry, kind):
    plant, instance, frame_E = gantry
    cls, gains = {
        "impedance": (CartesianImpedanceController, ImpedanceGains()),
        "hybrid": (HybridForceImpedanceController, HybridGains()),
    }[kind]
    ctrl = cls(
        plant=plant, frame_E=frame_E, gains=gains, control_period=1e-3, model_instance=instance
    )
    nominal = {"robot_state_measured": np.zeros(12), "X_WE_desired": RigidTransform()}
    if kind == "hybrid":
        nominal["F_E_W_measured"] = np.zeros(6)
    return ctrl, nominal


@pytest.mark.parametrize(
    ("kind", "port", "value"),
    [
        ("impedance", "X_WE_desired", NAN_POSE),
        ("impedance", "V_WE_desired", np.full(6, np.nan)),
        ("impedance", "F_E_W_desired", np.full(6, np.inf)),
        ("impedance", "robot_state_measured", np.full(12, np.nan)),
        ("hybrid", "X_WE_desired", NAN_POSE),
        ("hybrid", "F_E_W_measured", np.full(6, np.nan)),
        ("hybrid", "F_E_E_desired", np.full(6, np.nan)),
        ("hybrid", "robot_state_measured", np.full(12, np.nan)),
    ],
)
def test_arm_controllers_stop_on_non_finite_input(gantry, kind, port, value):
    ctrl, nominal = _arm_controller(gantry, kind)
    state = _update(ctrl, nominal)
    assert np.isfinite(state).all(), f"{kind}: nominal inputs gave a non-finite state {state}"
    _expect_stop(ctrl, {**nominal, port: value}, port)


@pytest.mark.parametrize("port", ["F_E_W_measured", "stage_position_desired"])
def test_admittance_stops_on_non_finite_input(port):
    ctrl = StageAdmittanceController(gains=AdmittanceGains(), control_period=1e-3, q0=np.zeros(6))
    nominal = {"F_E_W_measured": np.zeros(6), "stage_position_desired": np.zeros(6)}
    assert np.array_equal(_update(ctrl, nominal)[:6], np.zeros(6)), "at rest it must stay at q0"
    _expect_stop(ctrl, {**nominal, port: np.full(6, np.nan)}, port)


@pytest.mark.parametrize(
    ("port", "value"),
    [("X_WE_measured", NAN_POSE), ("residual_desired", np.array([0.0, np.nan, 0.0]))],
)
def test_blend_stops_on_non_finite_input(port, value):
    blend = DecayingBlend(
        config=BlendConfig(), control_period=1e-3, R_WD=RotationMatrix(), p_goal=[0.0, 0.0, 0.0]
    )
    nominal = {"X_WE_measured": RigidTransform(), "residual_desired": np.zeros(3)}
    assert np.isfinite(_update(blend, nominal)).all()
    _expect_stop(blend, {**nominal, port: value}, port)
