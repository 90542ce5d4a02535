"""Wire a scenario's default controller to an insertion station.

``add_default_controller`` connects, for the station's robot kind:

- arm, kind "default"/"impedance": Cartesian impedance holding ``X_WE_desired``
  (a constant pose source at the initial pose unless the caller connects one);
- arm, "hybrid": hybrid force/impedance on ``F_E_W_true``;
- stage, "default"/"admittance": stage admittance on ``F_E_W_true``;
- "zero": a constant source with no per-step cost (benchmark baseline): for the arm
  the gravity torque at q0 (a literal zero torque lets the arm fall into the
  part and changes the physics being timed), for the stage its targets held at q0.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from precise_insert.controllers.admittance import add_stage_admittance_controller
from precise_insert.controllers.hybrid import add_hybrid_force_impedance_controller
from precise_insert.controllers.impedance import add_cartesian_impedance_controller
from precise_insert.controllers.joint_pd_impedance import add_joint_pd_impedance_controller


def add_arm_controller(
    *,
    builder: DiagramBuilder,
    station,
    kind: str,
    gains,
    control_period: float,
    q_posture: np.ndarray | None = None,
):
    """Add an arm controller ("impedance", "hybrid" or "joint_pd") and connect it.

    "joint_pd" is the impedance on the implicit joint PD actuators
    (:mod:`.joint_pd_impedance`; it connects the plant's desired state itself).

    Connects ``robot_state_measured`` and ``arm_torque_commanded``; the caller
    drives ``X_WE_desired`` (and, for the hybrid, ``F_E_W_measured``).
    """
    adders = {
        "impedance": add_cartesian_impedance_controller,
        "hybrid": add_hybrid_force_impedance_controller,
        "joint_pd": add_joint_pd_impedance_controller,
    }
    if kind not in adders:
        raise ValueError(f"arm controller kind must be one of {tuple(adders)}, got {kind!r}")
    ctrl = adders[kind](
        builder=builder,
        plant=station.plant,
        frame_E=station.frame_E,
        gains=gains,
        control_period=control_period,
        model_instance=station.robot_instance,
        q_posture=q_posture,
    )
    ports = station.ports
    builder.Connect(ports["robot_state_measured"], ctrl.GetInputPort("robot_state_measured"))
    builder.Connect(ctrl.GetOutputPort("arm_torque_commanded"), ports["arm_torque_commanded"])
    return ctrl


def add_default_controller(
    *,
    builder: DiagramBuilder,
    station,
    scenario,
    kind: str | None = None,
    connect_desired: bool = True,
):
    """Add and connect the controller; returns it (or the constant source for "zero").

    Args:
        builder: the builder holding the station.
        station: StationHandles from ``add_insertion_station``.
        scenario: the Scenario (its controller config and control period).
        kind: overrides ``scenario.controller.kind``.
        connect_desired: connect a constant ``X_WE_desired`` at the initial pose (arm).
    """
    cfg, h = scenario.controller, scenario.control_period
    kind = kind or cfg.kind
    ports = station.ports
    if station.robot_kind == "arm":
        if kind == "zero":
            plant = station.plant
            ctx = plant.CreateDefaultContext()
            tau_g = plant.GetVelocitiesFromArray(
                station.robot_instance, plant.CalcGravityGeneralizedForces(ctx)
            )
            src = builder.AddSystem(ConstantVectorSource(-np.asarray(tau_g)))
            builder.Connect(src.get_output_port(), ports["arm_torque_commanded"])
            return src
        if kind in ("default", "impedance"):
            ctrl = add_arm_controller(
                builder=builder,
                station=station,
                kind="impedance",
                gains=cfg.impedance,
                control_period=h,
            )
        elif kind == "hybrid":
            ctrl = add_arm_controller(
                builder=builder,
                station=station,
                kind="hybrid",
                gains=cfg.hybrid,
                control_period=h,
            )
            builder.Connect(ports["F_E_W_true"], ctrl.GetInputPort("F_E_W_measured"))
        else:
            raise ValueError(f"controller.kind {kind!r} does not drive an arm")
        if connect_desired:
            ctx = station.plant.CreateDefaultContext()
            X0 = station.plant.CalcRelativeTransform(
                ctx, station.plant.world_frame(), station.frame_E
            )
            src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(X0)))
            builder.Connect(src.get_output_port(), ctrl.GetInputPort("X_WE_desired"))
        return ctrl
    if kind == "zero":
        src = builder.AddSystem(ConstantVectorSource(np.asarray(station.q0, dtype=float)))
        builder.Connect(src.get_output_port(), ports["stage_position_commanded"])
        return src
    if kind not in ("default", "admittance"):
        raise ValueError(f"controller.kind {kind!r} does not drive the stage")
    ctrl = add_stage_admittance_controller(
        builder=builder, gains=cfg.admittance, control_period=h, q0=station.q0
    )
    builder.Connect(ports["F_E_W_true"], ctrl.GetInputPort("F_E_W_measured"))
    builder.Connect(
        ctrl.GetOutputPort("stage_position_commanded"), ports["stage_position_commanded"]
    )
    return ctrl
