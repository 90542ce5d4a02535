"""Small test plants and diagrams for the observer tests."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput

SLIDER_MASS = 2.0  # kg

_SLIDER_SDF = f"""<?xml version="1.0"?>
<sdf version="1.7"><model name="slider">
 <link name="slider">
  <inertial><mass>{SLIDER_MASS}</mass>
   <inertia><ixx>1e-3</ixx><iyy>1e-3</iyy><izz>1e-3</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>
   </inertia></inertial>
 </link>
 <joint name="z" type="prismatic"><parent>world</parent><child>slider</child>
  <axis><xyz>0 0 1</xyz></axis></joint>
</model></sdf>"""

_INERTIA = "<ixx>0.01</ixx><iyy>0.01</iyy><izz>1e-3</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz>"
_PENDULUM_SDF = f"""<?xml version="1.0"?>
<sdf version="1.7"><model name="pendulum">
 <link name="upper">
  <inertial><pose>0 0 -0.25 0 0 0</pose><mass>1.5</mass><inertia>{_INERTIA}</inertia></inertial>
 </link>
 <link name="lower"><pose>0 0 -0.5 0 0 0</pose>
  <inertial><pose>0 0 -0.2 0 0 0</pose><mass>1.0</mass><inertia>{_INERTIA}</inertia></inertial>
 </link>
 <frame name="tip" attached_to="lower"><pose>0 0 -0.4 0 0 0</pose></frame>
 <joint name="shoulder" type="revolute"><parent>world</parent><child>upper</child>
  <axis><xyz>0 1 0</xyz><dynamics><damping>0.2</damping></dynamics></axis></joint>
 <joint name="elbow" type="revolute"><parent>upper</parent><child>lower</child>
  <axis><xyz>0 1 0</xyz><dynamics><damping>0.05</damping></dynamics></axis></joint>
</model></sdf>"""


def add_plant(builder: DiagramBuilder, kind: str, time_step: float = 1e-3):
    """Add the slider (1-DOF prismatic along z) or a damped double pendulum (about y)."""
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    text = _SLIDER_SDF if kind == "slider" else _PENDULUM_SDF
    instance = Parser(plant).AddModelsFromString(text, "sdf")[0]
    plant.Finalize()
    frame_E = plant.GetFrameByName("slider") if kind == "slider" else plant.GetFrameByName("tip")
    return plant, instance, frame_E


class TipForce(LeafSystem):
    """Applies a constant world-frame spatial force at a body point from time t_on."""

    def __init__(self, body, p_BoBq_B, F_W, t_on: float):
        super().__init__()
        self._body_index = body.index()
        self._p = np.asarray(p_BoBq_B, dtype=float)
        self._F = SpatialForce(np.asarray(F_W, dtype=float))
        self._t_on = t_on
        self.DeclareAbstractOutputPort(
            "spatial_forces",
            lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]),
            self._calc,
        )

    def _calc(self, context, output):
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._body_index
        force.p_BoBq_B = self._p
        force.F_Bq_W = (
            self._F if context.get_time() >= self._t_on - 1e-12 else SpatialForce(np.zeros(6))
        )
        output.set_value([force])


class Corrupt(LeafSystem):
    """Passes a vector through, replacing it by NaN (or inf) in [t0, t1)."""

    def __init__(self, size: int, t0: float, t1: float, value: float = np.nan):
        super().__init__()
        self._t0, self._t1, self._value = t0, t1, value
        self.DeclareVectorInputPort("u", size)
        self.DeclareVectorOutputPort("y", size, self._calc)

    def _calc(self, context, output):
        u = self.get_input_port().Eval(context)
        bad = self._t0 - 1e-12 <= context.get_time() < self._t1 - 1e-12
        output.SetFromVector(np.full(len(u), self._value) if bad else u)


def build_observed(kind, *, actuation, observers, force=None, corrupt=None, q0=None):
    """Plant + constant actuation + optional tip force + observers + logs.

    Args:
        kind: "slider" or "pendulum".
        actuation: constant actuation vector, fed to the plant and the observers.
        observers: callables (plant, frame_E) -> observer system.
        force: optional (F_W 6-vector, t_on) applied at frame E's origin.
        corrupt: optional (t0, t1) window of NaN on the observers' state input.
        q0: initial positions.

    Returns:
        (simulator, plant, frame_E, observer systems, dict of loggers).
    """
    builder = DiagramBuilder()
    plant, _instance, frame_E = add_plant(builder, kind)
    tau = builder.AddSystem(ConstantVectorSource(np.asarray(actuation, dtype=float)))
    builder.Connect(tau.get_output_port(), plant.get_actuation_input_port())
    if force is not None:
        body = frame_E.body()
        p_BE = frame_E.GetFixedPoseInBodyFrame().translation()
        tip = builder.AddSystem(TipForce(body, p_BE, force[0], force[1]))
        builder.Connect(tip.get_output_port(), plant.get_applied_spatial_force_input_port())
    state = plant.get_state_output_port()
    if corrupt is not None:
        bad = builder.AddSystem(Corrupt(state.size(), *corrupt))
        builder.Connect(state, bad.get_input_port())
        state = bad.get_output_port()
    systems, logs = [], {}
    for i, make in enumerate(observers):
        obs = builder.AddSystem(make(plant, frame_E))
        builder.Connect(state, obs.GetInputPort("robot_state_measured"))
        builder.Connect(tau.get_output_port(), obs.GetInputPort("joint_torque_measured"))
        for name in ("tau_ext_estimated", "F_E_W_estimated", "observer_status_estimated"):
            logs[(i, name)] = LogVectorOutput(obs.GetOutputPort(name), builder, 1e-3)
        systems.append(obs)
    logs["state"] = LogVectorOutput(plant.get_state_output_port(), builder, 1e-3)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    if q0 is not None:
        plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), q0)
    return simulator, plant, frame_E, systems, logs
