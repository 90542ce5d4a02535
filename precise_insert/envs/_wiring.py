"""Controller wiring for the environments (the ``add_controller`` of ``build_station_sim``).

Each function adds one controller of ``precise_insert.controllers`` to the
builder, connects it to the station, and names the controller inputs that
the env drives by fixing exported input ports (held over a policy period).
"""

import numpy as np
from pydrake.systems.framework import Context, DiagramBuilder

from precise_insert.scenarios import Scenario
from precise_insert.station import StationHandles


def _require(h: StationHandles, kind: str, what: str) -> None:
    if h.robot_kind != kind:
        raise ValueError(f"{what} needs a scenario with robot.kind {kind!r}, got {h.robot_kind!r}")


def add_impedance(builder: DiagramBuilder, h: StationHandles, scenario: Scenario):
    """Cartesian impedance (seed 002 eq 5); the env drives ``X_WE_desired``."""
    from precise_insert.controllers.wiring import add_arm_controller

    _require(h, "arm", "the impedance controller")
    ctrl = add_arm_controller(
        builder=builder,
        station=h,
        kind="impedance",
        gains=scenario.controller.impedance,
        control_period=scenario.control_period,
        q_posture=h.q0,
    )
    inputs = {"X_WE_desired": ctrl.GetInputPort("X_WE_desired")}
    return ctrl, inputs, None, []


def add_hybrid(builder: DiagramBuilder, h: StationHandles, scenario: Scenario):
    """Hybrid force/impedance (seed 004); the env drives ``X_WE_desired`` and ``F_E_E_desired``."""
    from precise_insert.controllers.wiring import add_arm_controller

    _require(h, "arm", "the hybrid controller")
    ctrl = add_arm_controller(
        builder=builder,
        station=h,
        kind="hybrid",
        gains=scenario.controller.hybrid,
        control_period=scenario.control_period,
        q_posture=h.q0,
    )
    inputs = {
        "X_WE_desired": ctrl.GetInputPort("X_WE_desired"),
        "F_E_E_desired": ctrl.GetInputPort("F_E_E_desired"),
    }
    return ctrl, inputs, ctrl.GetInputPort("F_E_W_measured"), []


def add_admittance(builder: DiagramBuilder, h: StationHandles, scenario: Scenario):
    """Stage admittance; the env drives ``stage_position_desired`` (6 joint targets)."""
    from precise_insert.controllers.admittance import add_stage_admittance_controller, quantize

    _require(h, "stage", "the stage admittance controller")
    gains = scenario.controller.admittance
    ctrl = add_stage_admittance_controller(
        builder=builder, gains=gains, control_period=scenario.control_period, q0=h.q0
    )
    builder.Connect(
        ctrl.GetOutputPort("stage_position_commanded"), h.ports["stage_position_commanded"]
    )
    resolution = np.asarray(gains.resolution, dtype=float)

    def start_at(root: Context, q0: np.ndarray) -> None:
        # Groups 0 (virtual position and velocity) and 1 (held command), in
        # declaration order of StageAdmittanceController.
        ctx = ctrl.GetMyMutableContextFromRoot(root)
        ctx.SetDiscreteState(0, np.concatenate([q0, np.zeros(6)]))
        ctx.SetDiscreteState(1, quantize(q0, resolution))

    inputs = {"stage_position_desired": ctrl.GetInputPort("stage_position_desired")}
    return ctrl, inputs, ctrl.GetInputPort("F_E_W_measured"), [start_at]


#: Name of the DecayingBlend system inside the env diagram (see add_blend_impedance).
BLEND_NAME = "decaying_blend"


def add_blend_impedance(builder: DiagramBuilder, h: StationHandles, scenario: Scenario):
    """Seed 002: DecayingBlend (eqs 7–8) feeding the Cartesian impedance controller.

    The blend runs at the control rate on the measured ``X_WE``; the env
    drives ``residual_desired`` (a_t, 3, m, in W) and sets the assumed goal
    P_gc per episode in the blend's Context (``DecayingBlend.set_goal``). The
    blend is named :data:`BLEND_NAME` in the diagram; its orientation is the
    hole frame's (E aligned with H).
    """
    from precise_insert.controllers.blend import add_decaying_blend
    from precise_insert.controllers.wiring import add_arm_controller

    _require(h, "arm", "the blend + impedance controller")
    ctrl = add_arm_controller(
        builder=builder,
        station=h,
        kind="impedance",
        gains=scenario.controller.impedance,
        control_period=scenario.control_period,
        q_posture=h.q0,
    )
    blend = add_decaying_blend(
        builder=builder,
        config=scenario.controller.blend,
        control_period=scenario.control_period,
        R_WD=h.X_WH.rotation(),
        p_goal=h.X_WH.translation(),
    )
    blend.set_name(BLEND_NAME)
    builder.Connect(h.ports["X_WE"], blend.GetInputPort("X_WE_measured"))
    builder.Connect(blend.GetOutputPort("X_WE_desired"), ctrl.GetInputPort("X_WE_desired"))
    inputs = {"residual_desired": blend.GetInputPort("residual_desired")}
    return ctrl, inputs, None, []
