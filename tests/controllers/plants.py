"""Small test plants: a 6-DOF gantry (x, y, z prismatic; rx, ry, rz revolute)."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import HalfSpace, Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlantSceneGraph,
    ContactModel,
    ContactResults,
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.multibody.tree import PrismaticJoint, RevoluteJoint, SpatialInertia, UnitInertia
from pydrake.systems.framework import DiagramBuilder, LeafSystem

LINK_MASS = 1.0  # kg, each translational link
ROT_INERTIA = 0.01  # kg·m², each rotational link about every axis
ROT_MASS = 0.2  # kg, each rotational link
AXES = [np.array(a, dtype=float) for a in ([1, 0, 0], [0, 1, 0], [0, 0, 1])]


def _inertia(mass: float, inertia: float) -> SpatialInertia:
    return SpatialInertia(mass, np.zeros(3), UnitInertia(*([inertia / mass] * 3), 0, 0, 0))


def add_gantry(plant: MultibodyPlant, effort_limit: float = 200.0):
    """Add the gantry; returns (model_instance, frame_E of the last link)."""
    instance = plant.AddModelInstance("gantry")
    parent = plant.world_body()
    for i in range(6):
        trans = i < 3
        body = plant.AddRigidBody(
            f"link{i}",
            instance,
            _inertia(LINK_MASS, 0.01) if trans else _inertia(ROT_MASS, ROT_INERTIA),
        )
        cls = PrismaticJoint if trans else RevoluteJoint
        joint = plant.AddJoint(cls(f"j{i}", parent.body_frame(), body.body_frame(), AXES[i % 3]))
        actuator = plant.AddJointActuator(f"a{i}", joint)
        actuator.set_effort_limit(effort_limit)
        parent = body
    return instance, parent.body_frame()


def z_mass() -> float:
    """Apparent mass along z at the origin, kg (z link and all rotational links)."""
    return LINK_MASS + 3 * ROT_MASS


def make_gantry_diagram(time_step: float = 1e-3, effort_limit: float = 200.0):
    """Builder with a discrete plant holding the gantry (finalized)."""
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    instance, frame_E = add_gantry(plant, effort_limit)
    return builder, plant, scene_graph, instance, frame_E


def identity_pose(p=(0.0, 0.0, 0.0)) -> RigidTransform:
    return RigidTransform(np.asarray(p, dtype=float))


class ContactWrenchOnBody(LeafSystem):
    """F_E_W: net contact spatial force on a body about its origin, in W (point contact).

    Input ``contact_results``; output ``F_E_W`` (6, Drake order [τ; f]).
    Test helper only (the station provides F_E_W_true).
    """

    def __init__(self, plant: MultibodyPlant, body_index, frame_E):
        super().__init__()
        self._plant, self._body, self._frame = plant, body_index, frame_E
        self._ctx = plant.CreateDefaultContext()
        self._cr = self.DeclareAbstractInputPort(
            "contact_results", AbstractValue.Make(ContactResults())
        )
        self._x = self.DeclareVectorInputPort("state", plant.num_multibody_states())
        self.DeclareVectorOutputPort("F_E_W", 6, self._calc)

    def _calc(self, context, output):
        self._plant.SetPositionsAndVelocities(self._ctx, self._x.Eval(context))
        p_WEo = self._plant.CalcRelativeTransform(
            self._ctx, self._plant.world_frame(), self._frame
        ).translation()
        results = self._cr.Eval(context)
        F = np.zeros(6)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            f = np.asarray(info.contact_force())  # on body B, in W
            if info.bodyA_index() == self._body:
                f = -f
            elif info.bodyB_index() != self._body:
                continue
            F[3:] += f
            F[:3] += np.cross(np.asarray(info.contact_point()) - p_WEo, f)
        output.SetFromVector(F)


def make_gantry_over_table(
    time_step: float = 1e-3, gap: float = 5e-3, radius: float = 5e-3, mu: float = 0.3
):
    """Gantry whose tool carries a sphere above a rigid half-space (point contact).

    The table top is at z = −(gap + radius); returns (builder, plant, instance,
    frame_E, wrench_system) with the wrench system's ports connected.
    """
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    instance, frame_E = add_gantry(plant)
    plant.set_contact_model(ContactModel.kPoint)
    friction = CoulombFriction(mu, mu)
    plant.RegisterCollisionGeometry(
        frame_E.body(), RigidTransform(), Sphere(radius), "tip", friction
    )
    X_WT = HalfSpace.MakePose(np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -(gap + radius)]))
    plant.RegisterCollisionGeometry(plant.world_body(), X_WT, HalfSpace(), "table", friction)
    plant.Finalize()
    wrench = builder.AddSystem(ContactWrenchOnBody(plant, frame_E.body().index(), frame_E))
    builder.Connect(plant.get_contact_results_output_port(), wrench.get_input_port(0))
    builder.Connect(plant.get_state_output_port(), wrench.get_input_port(1))
    return builder, plant, instance, frame_E, wrench
