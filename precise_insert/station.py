"""The insertion station: plant, scene graph, robot, parts and exported ports.

``make_insertion_station(scenario)`` returns a Drake Diagram with no
controller inside; ``add_insertion_station(builder=..., scenario=...)`` adds
the same systems to a caller's builder and returns handles, for diagrams that
wire controllers, observers and sensors around the plant. Port names, frames
and vector orders are listed in ``docs/ARCHITECTURE.md``.

Frames: W world, H hole (centre of the hole pattern's top face, +z out of the
hole part), E part (centre of the peg tip, +z from tip to top), S F/T sensor
on the robot's last link (the part is welded to S).
"""

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.geometry import Meshcat, SceneGraph
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ContactResults,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    Frame,
    JointIndex,
    ModelInstanceIndex,
    PdControllerGains,
)
from pydrake.systems.framework import (
    Diagram,
    DiagramBuilder,
    InputPort,
    LeafSystem,
    OutputPort,
)
from pydrake.systems.primitives import ConstantVectorSource, Multiplexer

from precise_insert import models_sdf
from precise_insert.scenarios import InitialPoseError, Scenario, sample_initial_pose_error

STAGE_JOINTS = ("stage_x", "stage_y", "stage_z", "stage_rx", "stage_ry", "stage_rz")
ARM_JOINTS = tuple(f"arm_joint{i}" for i in range(1, 8))
# At the arm's flange, S's +z points along the approach direction (world −z
# for a vertical insertion); the part's E +z points from tip to top, so the
# part is flipped about x when welded to the arm's sensor frame.
_R_S_PART = {"stage": RotationMatrix(), "arm": RotationMatrix.MakeXRotation(math.pi)}


@dataclass
class StationHandles:
    """What :func:`add_insertion_station` added, for wiring controllers.

    Attributes:
        plant: the finalised MultibodyPlant (discrete, SAP).
        scene_graph: its SceneGraph.
        robot_kind: "stage" or "arm".
        robot_instance, peg_instance, hole_instance: model instances.
        frame_E: the part frame E (the peg body's frame).
        frame_S: the F/T sensor frame S on the robot.
        X_WH: pose of the hole frame H in W.
        X_SE: pose of E in S (fixed by the grasp/weld).
        initial_pose_error: the draw that set the initial pose.
        q0: robot joint positions at the start (stage 6, arm 7), m or rad.
        ports: output and input ports by their exported names.
    """

    plant: MultibodyPlant
    scene_graph: SceneGraph
    robot_kind: str
    robot_instance: ModelInstanceIndex
    peg_instance: ModelInstanceIndex
    hole_instance: ModelInstanceIndex
    frame_E: Frame
    frame_S: Frame
    X_WH: RigidTransform
    X_SE: RigidTransform
    initial_pose_error: InitialPoseError
    q0: np.ndarray
    ports: dict[str, InputPort | OutputPort] = field(default_factory=dict)


def add_insertion_station(
    *,
    builder: DiagramBuilder,
    scenario: Scenario,
    seed: int | None = None,
    meshcat: Meshcat | None = None,
    initial_pose_error: InitialPoseError | None = None,
) -> StationHandles:
    """Add the station's plant, scene graph and port adapters to ``builder``.

    Args:
        builder: the caller's DiagramBuilder.
        scenario: a validated Scenario (not mutated).
        seed: seed of the initial pose error draw; defaults to ``scenario.seed``.
        meshcat: if given, adds default visualisation (illustration + contact).
        initial_pose_error: an exact start error that replaces the draw (for
            tests and benchmarks that need a given start pose).

    Returns:
        StationHandles; ``ports`` maps the names of docs/ARCHITECTURE.md to the
        ports that :func:`make_insertion_station` exports.
    """
    if not isinstance(builder, DiagramBuilder):  # Drake aborts the process on None
        raise TypeError(f"builder must be a DiagramBuilder, got {type(builder).__name__}")
    if not isinstance(scenario, Scenario):
        raise TypeError(f"scenario must be a Scenario, got {type(scenario).__name__}")
    if meshcat is not None and not isinstance(meshcat, Meshcat):
        raise TypeError(f"meshcat must be a Meshcat or None, got {type(meshcat).__name__}")
    scenario.validate()
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if initial_pose_error is None:
        rng = np.random.default_rng(scenario.seed if seed is None else seed)
        pose_error = sample_initial_pose_error(scenario.pose_error, rng)
    elif isinstance(initial_pose_error, InitialPoseError):
        pose_error = initial_pose_error
    else:
        raise TypeError(
            f"initial_pose_error must be an InitialPoseError, got {initial_pose_error!r}"
        )

    plant, scene_graph = AddMultibodyPlant(_plant_config(scenario), builder)
    parser = Parser(plant)
    models_sdf.add_models_package(parser)
    kind = scenario.robot.kind
    url = models_sdf.STAGE_URL if kind == "stage" else models_sdf.ARM_URL
    (robot,) = parser.AddModels(url=url)
    base = "stage_base" if kind == "stage" else "arm_link0"
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(base, robot))

    # scenario.contact.model picks the contact geometry of both parts.
    peg_sdf = models_sdf.write_peg(geometry=scenario.peg, contact=scenario.contact)
    hole_sdf = models_sdf.write_hole(peg=scenario.peg, hole=scenario.hole, contact=scenario.contact)
    (peg,) = parser.AddModels(file_name=str(peg_sdf))
    (hole,) = parser.AddModels(file_name=str(hole_sdf))
    frame_S = plant.GetFrameByName("ft_sensor", robot)
    frame_top = plant.GetFrameByName("peg_top", peg)
    sensor_joint = plant.WeldFrames(frame_S, frame_top, RigidTransform(_R_S_PART[kind]))
    X_WH = _hole_pose(peg_sdf, kind, scenario)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("hole_part", hole), X_WH)
    if kind == "stage":
        _set_stage_gains(plant, robot, scenario)
    plant.Finalize()

    frame_E = plant.GetBodyByName("peg", peg).body_frame()
    context = plant.CreateDefaultContext()
    X_SE = plant.CalcRelativeTransform(context, frame_S, frame_E)
    X_WE0 = X_WH @ initial_X_HE(scenario, pose_error)
    q0 = _solve_initial_q(plant, robot, kind, frame_E, X_WE0)
    plant.SetDefaultPositions(robot, q0)

    handles = StationHandles(
        plant=plant,
        scene_graph=scene_graph,
        robot_kind=kind,
        robot_instance=robot,
        peg_instance=peg,
        hole_instance=hole,
        frame_E=frame_E,
        frame_S=frame_S,
        X_WH=X_WH,
        X_SE=X_SE,
        initial_pose_error=pose_error,
        q0=q0,
    )
    _add_ports(builder, handles, sensor_joint.index(), kind)
    if meshcat is not None:
        from pydrake.visualization import AddDefaultVisualization

        AddDefaultVisualization(builder=builder, meshcat=meshcat)
    return handles


def make_insertion_station(
    scenario: Scenario,
    *,
    meshcat: Meshcat | None = None,
    seed: int | None = None,
    initial_pose_error: InitialPoseError | None = None,
) -> Diagram:
    """Build the station as a Diagram with the ports of docs/ARCHITECTURE.md.

    The plant is named "plant" inside the diagram
    (``station.GetSubsystemByName("plant")``); its default positions are the
    sampled initial pose, so ``station.CreateDefaultContext()`` starts there.
    """
    builder = DiagramBuilder()
    handles = add_insertion_station(
        builder=builder,
        scenario=scenario,
        seed=seed,
        meshcat=meshcat,
        initial_pose_error=initial_pose_error,
    )
    for name, port in handles.ports.items():
        if isinstance(port, InputPort):
            builder.ExportInput(port, name)
        else:
            builder.ExportOutput(port, name)
    diagram = builder.Build()
    diagram.set_name(f"insertion_station[{scenario.name}]")
    return diagram


# ---------------------------------------------------------------- building blocks


def _plant_config(scenario: Scenario) -> MultibodyPlantConfig:
    return MultibodyPlantConfig(
        time_step=scenario.time_step,
        discrete_contact_approximation=scenario.contact.approximation,
        contact_model="hydroelastic_with_fallback",
        contact_surface_representation="polygon",
    )


def _hole_pose(peg_sdf, kind: str, scenario: Scenario) -> RigidTransform:
    """X_WH. For the arm, robot.hole_position is p_WH. For the stage it is the
    offset of H from the point ``standoff`` below the part tip at q = 0, so the
    stage starts near the middle of its travel."""
    offset = np.asarray(scenario.robot.hole_position, dtype=float)
    if kind == "arm":
        return RigidTransform(RollPitchYaw(scenario.robot.hole_rpy), offset)
    # The plant is not finalised yet: compute the tip position at q = 0 from the
    # SDF poses on a scratch plant holding the same robot and part.
    scratch = MultibodyPlant(0.0)
    parser = Parser(scratch)
    models_sdf.add_models_package(parser)
    (robot,) = parser.AddModels(url=models_sdf.STAGE_URL)
    scratch.WeldFrames(scratch.world_frame(), scratch.GetFrameByName("stage_base", robot))
    (part,) = parser.AddModels(file_name=str(peg_sdf))
    scratch.WeldFrames(
        scratch.GetFrameByName("ft_sensor", robot), scratch.GetFrameByName("peg_top", part)
    )
    scratch.Finalize()
    context = scratch.CreateDefaultContext()
    p_WE = scratch.GetBodyByName("peg", part).EvalPoseInWorld(context).translation()
    return RigidTransform(p_WE - [0.0, 0.0, scenario.robot.standoff] + offset)


def _set_stage_gains(plant: MultibodyPlant, robot: ModelInstanceIndex, scenario: Scenario) -> None:
    r = scenario.robot
    for i, name in enumerate(STAGE_JOINTS):
        actuator = plant.GetJointActuatorByName(name, robot)
        kp, kd = (
            (r.stage_kp_linear, r.stage_kd_linear)
            if i < 3
            else (r.stage_kp_angular, r.stage_kd_angular)
        )
        actuator.set_controller_gains(PdControllerGains(p=kp, d=kd))


def initial_X_HE(scenario: Scenario, error: InitialPoseError) -> RigidTransform:
    """Start pose of E in H for a pose-error draw.

    R_HE = Rx(tilt x)·Ry(tilt y)·Rz(yaw); p_HEo = (x, y, standoff + h·sin|tilt|)
    with h the part's half extent, so the lowest point of the tilted tip stays
    above the hole's top face.
    """
    R_HE = (
        RotationMatrix.MakeXRotation(error.tilt_xy[0])
        @ RotationMatrix.MakeYRotation(error.tilt_xy[1])
        @ RotationMatrix.MakeZRotation(error.yaw)
    )
    peg = scenario.peg
    half_extent = peg.radius * (math.sqrt(2.0) if peg.shape == "square" else 1.0)
    half_extent += 0.5 * (peg.num_pins - 1) * peg.pitch
    tilt = math.hypot(*error.tilt_xy)
    lift = half_extent * math.sin(tilt)
    return RigidTransform(R_HE, [error.p_xy[0], error.p_xy[1], scenario.robot.standoff + lift])


def robot_positions_for(handles: StationHandles, X_WE: RigidTransform) -> np.ndarray:
    """Robot joint positions that put the part frame E at ``X_WE``.

    Stage: exact (rotary joints, then the prismatic ones along W). Arm:
    inverse kinematics from the home configuration, and if that finds none,
    from the station's own start ``handles.q0`` (a tilted hole frame puts
    some starts out of the home guess's reach). Independent of the plant's
    default positions.

    Raises:
        RuntimeError: the pose is out of reach.
    """
    return _solve_initial_q(
        handles.plant, handles.robot_instance, handles.robot_kind, handles.frame_E, X_WE,
        fallback_q=handles.q0,
    )


def _solve_initial_q(
    plant: MultibodyPlant,
    robot: ModelInstanceIndex,
    kind: str,
    frame_E: Frame,
    X_WE_desired: RigidTransform,
    fallback_q: np.ndarray | None = None,
) -> np.ndarray:
    if kind == "stage":
        return _stage_q_for(plant, robot, frame_E, X_WE_desired)
    return _arm_q_for(plant, robot, frame_E, X_WE_desired, fallback_q)


def _stage_q_for(plant, robot, frame_E, X_WE_desired) -> np.ndarray:
    # The rotary joints follow the prismatic ones and are set so that
    # R_WE = Rx(rx)·Ry(ry)·Rz(rz); the prismatic joints (along W's axes) then
    # shift E onto the desired position exactly.
    context = plant.CreateDefaultContext()
    q = np.zeros(6)
    plant.SetPositions(context, robot, q)  # the default may already be q0
    R0 = plant.CalcRelativeTransform(context, plant.world_frame(), frame_E).rotation()
    R_rel = R0.inverse() @ X_WE_desired.rotation()
    q[3:] = _xyz_euler(R_rel.matrix())
    plant.SetPositions(context, robot, q)
    p_now = plant.CalcRelativeTransform(context, plant.world_frame(), frame_E).translation()
    q[:3] = X_WE_desired.translation() - p_now
    plant.SetPositions(context, robot, q)
    X_check = plant.CalcRelativeTransform(context, plant.world_frame(), frame_E)
    if not X_check.IsNearlyEqualTo(X_WE_desired, 1e-9):
        raise RuntimeError("stage initial pose could not be reached (rotary axes coupling)")
    return q


def _xyz_euler(R: np.ndarray) -> tuple[float, float, float]:
    """Angles (a, b, c) with R = Rx(a)·Ry(b)·Rz(c)."""
    b = math.asin(max(-1.0, min(1.0, R[0, 2])))
    a = math.atan2(-R[1, 2], R[2, 2])
    c = math.atan2(-R[0, 1], R[0, 0])
    return a, b, c


def _arm_q_for(plant, robot, frame_E, X_WE_desired, fallback_q=None) -> np.ndarray:
    q_home = np.asarray(models_sdf.ARM_HOME_Q, dtype=float)
    for guess in (q_home, fallback_q):
        if guess is None:
            continue
        q = _arm_ik(plant, robot, frame_E, X_WE_desired, np.asarray(guess, dtype=float))
        if q is not None:
            return q
    raise RuntimeError(
        f"arm inverse kinematics found no configuration for the start pose "
        f"p_WE={X_WE_desired.translation().tolist()}"
    )


def _arm_ik(plant, robot, frame_E, X_WE_desired, q_guess) -> np.ndarray | None:
    """Joint positions reaching X_WE_desired, the nearest to ``q_guess`` from it; None if none."""
    from pydrake.multibody.inverse_kinematics import InverseKinematics
    from pydrake.solvers import Solve

    ik = InverseKinematics(plant)
    q_var = ik.q()
    ik.AddPositionConstraint(
        frame_E,
        np.zeros(3),
        plant.world_frame(),
        X_WE_desired.translation() - 1e-7,
        X_WE_desired.translation() + 1e-7,
    )
    ik.AddOrientationConstraint(
        frame_E, RotationMatrix(), plant.world_frame(), X_WE_desired.rotation(), 1e-6
    )
    full_home = plant.GetPositions(plant.CreateDefaultContext()).copy()
    plant.SetPositionsInArray(robot, q_guess, full_home)
    prog = ik.get_mutable_prog()
    prog.AddQuadraticErrorCost(np.eye(len(full_home)) * 1e-2, full_home, q_var)
    prog.SetInitialGuess(q_var, full_home)
    result = Solve(prog)
    if not result.is_success():
        return None
    return plant.GetPositionsFromArray(robot, result.GetSolution(q_var))


def _add_ports(builder: DiagramBuilder, h: StationHandles, sensor_joint: JointIndex, kind: str):
    plant, ports = h.plant, h.ports
    if kind == "stage":
        mux = builder.AddSystem(Multiplexer([6, 6]))
        mux.set_name("stage_desired_state")
        zero_v = builder.AddSystem(ConstantVectorSource(np.zeros(6)))
        builder.Connect(zero_v.get_output_port(), mux.get_input_port(1))
        builder.Connect(mux.get_output_port(), plant.get_desired_state_input_port(h.robot_instance))
        ports["stage_position_commanded"] = mux.get_input_port(0)
        # The z servo carries the static weight of its payload, as a real
        # stage's integrator would; without it the PD sags by m·g/kp.
        ff = builder.AddSystem(ConstantVectorSource(_stage_gravity_feedforward(h)))
        ff.set_name("stage_gravity_feedforward")
        builder.Connect(ff.get_output_port(), plant.get_actuation_input_port(h.robot_instance))
    else:
        ports["arm_torque_commanded"] = plant.get_actuation_input_port(h.robot_instance)
    ports["robot_state_measured"] = plant.get_state_output_port(h.robot_instance)

    sensor = builder.AddSystem(_SensorWrench(sensor_joint, _R_S_PART[kind]))
    builder.Connect(plant.get_reaction_forces_output_port(), sensor.get_input_port())
    ports["wrench_sensor_true"] = sensor.get_output_port()

    body = h.frame_E.body().index()
    kin = builder.AddSystem(_PartKinematics(body, h.X_WH))
    builder.Connect(plant.get_body_poses_output_port(), kin.GetInputPort("body_poses"))
    builder.Connect(
        plant.get_body_spatial_velocities_output_port(), kin.GetInputPort("body_velocities")
    )
    ports["X_WE"] = kin.GetOutputPort("X_WE")
    ports["V_WE"] = kin.GetOutputPort("V_WE")
    ports["X_WH"] = kin.GetOutputPort("X_WH")

    truth = builder.AddSystem(ContactWrenchOnPart(plant, body))
    builder.Connect(plant.get_contact_results_output_port(), truth.GetInputPort("contact_results"))
    builder.Connect(plant.get_body_poses_output_port(), truth.GetInputPort("body_poses"))
    ports["F_E_W_true"] = truth.get_output_port()
    ports["contact_results"] = plant.get_contact_results_output_port()
    ports["query_object"] = h.scene_graph.get_query_output_port()


def _stage_gravity_feedforward(h: StationHandles) -> np.ndarray:
    plant = h.plant
    z_joint = plant.GetJointByName("stage_z", h.robot_instance)
    context = plant.CreateDefaultContext()
    carried = plant.GetBodiesKinematicallyAffectedBy([z_joint.index()])
    mass = sum(plant.get_body(b).get_mass(context) for b in carried)
    gravity = -plant.gravity_field().gravity_vector()[2]
    ff = np.zeros(6)
    ff[2] = mass * gravity
    return ff


class _SensorWrench(LeafSystem):
    """Ideal F/T reading from the sensor weld's reaction force.

    Output (6): the wrench the part exerts on the sensor, about So, expressed
    in S, [τ (N·m); f (N)]. Drake reports the force on the child (the part)
    at the joint's child frame Jc (which coincides with So) expressed in Jc;
    we negate it and re-express it in S with R_SJc.
    """

    def __init__(self, joint_index: JointIndex, R_SJc: RotationMatrix):
        super().__init__()
        self._joint = int(joint_index)
        self._R_SJc = R_SJc.matrix()
        self.DeclareAbstractInputPort("reaction_forces", _abstract_spatial_forces())
        self.DeclareVectorOutputPort("wrench_sensor_true", 6, self._calc_wrench)

    def _calc_wrench(self, context, output):
        forces = self.get_input_port().Eval(context)
        F_Jc = forces[self._joint].get_coeffs()
        R = self._R_SJc
        output.SetFromVector(-np.concatenate([R @ F_Jc[:3], R @ F_Jc[3:]]))


class _PartKinematics(LeafSystem):
    """X_WE, V_WE (Drake order [ω; v], rad/s and m/s) and the constant X_WH."""

    def __init__(self, body_index, X_WH: RigidTransform):
        super().__init__()
        self._body = int(body_index)
        self._X_WH = X_WH
        self.DeclareAbstractInputPort("body_poses", _abstract_poses())
        self.DeclareAbstractInputPort("body_velocities", _abstract_velocities())
        self.DeclareAbstractOutputPort(
            "X_WE", lambda: _abstract_value(RigidTransform()), self._calc_X_WE
        )
        self.DeclareVectorOutputPort("V_WE", 6, self._calc_V_WE)
        self.DeclareAbstractOutputPort(
            "X_WH", lambda: _abstract_value(RigidTransform()), self._calc_X_WH
        )

    def _calc_X_WE(self, context, output):
        output.set_value(self.GetInputPort("body_poses").Eval(context)[self._body])

    def _calc_V_WE(self, context, output):
        V = self.GetInputPort("body_velocities").Eval(context)[self._body]
        output.SetFromVector(V.get_coeffs())

    def _calc_X_WH(self, context, output):
        output.set_value(self._X_WH)


class ContactWrenchOnPart(LeafSystem):
    """Net contact spatial force on the part, about Eo, expressed in W.

    Output (6): [τ (N·m); f (N)], summed over hydroelastic surfaces and
    point contacts that involve the part's body.
    """

    def __init__(self, plant: MultibodyPlant, body_index):
        super().__init__()
        self._body = body_index
        self._part_geometries = set(plant.GetCollisionGeometriesForBody(plant.get_body(body_index)))
        self.DeclareAbstractInputPort("contact_results", _abstract_value(ContactResults()))
        self.DeclareAbstractInputPort("body_poses", _abstract_poses())
        self.DeclareVectorOutputPort("F_E_W_true", 6, self._calc_wrench)

    def _calc_wrench(self, context, output):
        results = self.GetInputPort("contact_results").Eval(context)
        p_WEo = self.GetInputPort("body_poses").Eval(context)[int(self._body)].translation()
        total = np.zeros(6)
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            if surface.id_M() in self._part_geometries:
                sign = 1.0
            elif surface.id_N() in self._part_geometries:
                sign = -1.0
            else:
                continue
            F = info.F_Ac_W().Shift(p_WEo - surface.centroid())
            total += sign * F.get_coeffs()
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            if self._body not in (info.bodyA_index(), info.bodyB_index()):
                continue
            f_B = info.contact_force()  # on body B, at the contact point
            f = f_B if info.bodyB_index() == self._body else -f_B
            total[3:] += f
            total[:3] += np.cross(info.contact_point() - p_WEo, f)
        output.SetFromVector(total)


def _abstract_value(value):
    from pydrake.common.value import AbstractValue

    return AbstractValue.Make(value)


def _abstract_spatial_forces():
    from pydrake.multibody.math import SpatialForce

    return _abstract_value([SpatialForce()])


def _abstract_poses():
    return _abstract_value([RigidTransform()])


def _abstract_velocities():
    from pydrake.multibody.math import SpatialVelocity

    return _abstract_value([SpatialVelocity()])


__all__ = [
    "ARM_JOINTS",
    "ContactWrenchOnPart",
    "STAGE_JOINTS",
    "StationHandles",
    "add_insertion_station",
    "initial_X_HE",
    "make_insertion_station",
    "robot_positions_for",
]
