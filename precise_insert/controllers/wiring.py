"""Wire a scenario's controllers to an insertion station (the one wiring module).

``add_arm_controller`` and ``add_stage_controller`` add one controller and
connect it to the station's robot ports. On top of them:

``add_default_controller`` connects, for the station's robot kind:

- arm, kind "default"/"impedance": Cartesian impedance holding ``X_WE_desired``
  (a constant pose source at the initial pose unless the caller connects one);
- arm, "hybrid": hybrid force/impedance on ``F_E_W_true``;
- stage, "default"/"admittance": stage admittance on ``F_E_W_true``;
- "zero": a constant source with no per-step cost (benchmark baseline): for the arm
  the gravity torque at q0 (a literal zero torque lets the arm fall into the
  part and changes the physics being timed), for the stage its targets held at q0.

The env adders (``add_impedance``, ``add_impedance_with_state_error`` — the
skill env's, whose controller reads the robot state plus an exported error
input —, ``add_hybrid``, ``add_admittance``, ``add_blend_impedance``) each add
the controller of one environment and return a :class:`ControllerWiring`: the
inputs the caller drives (by fixing exported input ports over a policy period),
the input that wants a wrench source and the hooks that start the controller's
state at an episode's q0.
"""

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, DiagramBuilder, InputPort
from pydrake.systems.primitives import Adder, ConstantValueSource, ConstantVectorSource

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
    robot_state=None,
):
    """Add an arm controller ("impedance", "hybrid" or "joint_pd") and connect it.

    "joint_pd" is the impedance on the implicit joint PD actuators
    (:mod:`.joint_pd_impedance`; it connects the plant's desired state itself).

    Connects ``robot_state_measured`` (from ``robot_state``, an output port;
    default the station's ``robot_state_measured``) and ``arm_torque_commanded``;
    the caller drives ``X_WE_desired`` (and, for the hybrid, ``F_E_W_measured``).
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
    state = ports["robot_state_measured"] if robot_state is None else robot_state
    builder.Connect(state, ctrl.GetInputPort("robot_state_measured"))
    builder.Connect(ctrl.GetOutputPort("arm_torque_commanded"), ports["arm_torque_commanded"])
    return ctrl


def add_stage_controller(*, builder: DiagramBuilder, station, gains, control_period: float):
    """Add the stage admittance controller and connect its ``stage_position_commanded``.

    The caller connects ``F_E_W_measured`` (and optionally ``stage_position_desired``).
    """
    require_robot(station, "stage", "the stage admittance controller")
    ctrl = add_stage_admittance_controller(
        builder=builder, gains=gains, control_period=control_period, q0=station.q0
    )
    builder.Connect(
        ctrl.GetOutputPort("stage_position_commanded"), station.ports["stage_position_commanded"]
    )
    return ctrl


def require_robot(station, kind: str, what: str) -> None:
    """ValueError unless ``station.robot_kind`` is ``kind``; ``what`` names the caller."""
    if station.robot_kind != kind:
        raise ValueError(
            f"{what} needs a scenario with robot.kind {kind!r}, got {station.robot_kind!r}"
        )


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
    ctrl = add_stage_controller(
        builder=builder, station=station, gains=cfg.admittance, control_period=h
    )
    builder.Connect(ports["F_E_W_true"], ctrl.GetInputPort("F_E_W_measured"))
    return ctrl


@dataclass
class ControllerWiring:
    """One environment's controller as wired by an env adder.

    Attributes:
        controller: the controller LeafSystem.
        inputs: controller input ports the caller drives, by export name.
        wrench_input: input port to feed with the wrench source
            (``F_E_W_measured``), or None.
        reset_hooks: callables ``(root_context, q0)`` that start the
            controller's state at an episode's robot positions q0.
    """

    controller: object
    inputs: dict[str, InputPort]
    wrench_input: InputPort | None = None
    reset_hooks: list[Callable[[Context, np.ndarray], None]] = field(default_factory=list)


def add_impedance(builder: DiagramBuilder, h, scenario) -> ControllerWiring:
    """Cartesian impedance (seed 002 eq 5); the caller drives ``X_WE_desired``."""
    require_robot(h, "arm", "the impedance controller")
    ctrl = add_arm_controller(
        builder=builder,
        station=h,
        kind="impedance",
        gains=scenario.controller.impedance,
        control_period=scenario.control_period,
        q_posture=h.q0,
    )
    return ControllerWiring(ctrl, {"X_WE_desired": ctrl.GetInputPort("X_WE_desired")})


#: Name of the exported input that adds an error to the arm controller's robot state.
STATE_ERROR_INPUT = "robot_state_error"


def add_impedance_with_state_error(builder: DiagramBuilder, h, scenario) -> ControllerWiring:
    """Cartesian impedance whose ``robot_state_measured`` is the plant's state + an error.

    Like :func:`precise_insert.controllers.wiring.add_impedance`, with an
    Adder between the station's ``robot_state_measured`` and the controller;
    the Adder's second input is exported as :data:`STATE_ERROR_INPUT`
    ([δq; δv], rad and rad/s, robot positions then velocities; zero =
    the plant's state exactly).
    """
    require_robot(h, "arm", "the impedance controller")
    n = h.plant.num_positions(h.robot_instance) + h.plant.num_velocities(h.robot_instance)
    adder = builder.AddSystem(Adder(2, n))
    adder.set_name("robot_state_error_adder")
    builder.Connect(h.ports["robot_state_measured"], adder.get_input_port(0))
    ctrl = add_arm_controller(
        builder=builder,
        station=h,
        kind="impedance",
        gains=scenario.controller.impedance,
        control_period=scenario.control_period,
        q_posture=h.q0,
        robot_state=adder.get_output_port(),
    )
    inputs = {
        "X_WE_desired": ctrl.GetInputPort("X_WE_desired"),
        STATE_ERROR_INPUT: adder.get_input_port(1),
    }
    return ControllerWiring(ctrl, inputs)


def add_hybrid(builder: DiagramBuilder, h, scenario) -> ControllerWiring:
    """Hybrid force/impedance (seed 004); the caller drives ``X_WE_desired``, ``F_E_E_desired``."""
    require_robot(h, "arm", "the hybrid controller")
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
    return ControllerWiring(ctrl, inputs, ctrl.GetInputPort("F_E_W_measured"))


def add_admittance(builder: DiagramBuilder, h, scenario) -> ControllerWiring:
    """Stage admittance; the caller drives ``stage_position_desired`` (6 joint targets)."""
    ctrl = add_stage_controller(
        builder=builder,
        station=h,
        gains=scenario.controller.admittance,
        control_period=scenario.control_period,
    )

    def start_at(root: Context, q0: np.ndarray) -> None:
        ctrl.set_initial_state(ctrl.GetMyMutableContextFromRoot(root), q0)

    inputs = {"stage_position_desired": ctrl.GetInputPort("stage_position_desired")}
    return ControllerWiring(ctrl, inputs, ctrl.GetInputPort("F_E_W_measured"), [start_at])


#: Name of the DecayingBlend system inside an env diagram (see add_blend_impedance).
BLEND_NAME = "decaying_blend"


def add_blend_impedance(builder: DiagramBuilder, h, scenario) -> ControllerWiring:
    """Seed 002: DecayingBlend (eqs 7–8) feeding the Cartesian impedance controller.

    The blend runs at the control rate on the measured ``X_WE``; the caller
    drives ``residual_desired`` (a_t, 3, m, in W) and sets the assumed goal
    P_gc per episode in the blend's Context (``DecayingBlend.set_goal``). The
    blend is named :data:`BLEND_NAME` in the diagram; its orientation is the
    hole frame's (E aligned with H).
    """
    from precise_insert.controllers.blend import add_decaying_blend

    require_robot(h, "arm", "the blend + impedance controller")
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
    return ControllerWiring(ctrl, {"residual_desired": blend.GetInputPort("residual_desired")})
