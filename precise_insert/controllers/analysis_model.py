"""The linear analysis model: a continuous plant about an equilibrium, with a contact spring.

Drake cannot linearise through SAP contact, so contact is replaced by a linear
spring of stiffness ``k_env`` acting on Eo along world z (with a preload, the
force the controller pushes with). The robot is linearised with Drake's
``Linearize`` about (q0, v = 0) and the spring's generalized force by central
differences. For a scenario, the model is the scenario's own robot (arm or
stage) carrying its part (the payload's mass and inertia) at the scenario's
start pose; the stage's joint servos (implicit PD actuators in the
simulation) enter as continuous PD forces kp (q_cmd − q) − kd v.

Units: m, rad, s, N, N/m, kg.
"""

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, JacobianWrtVariable, ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Linearize

_EPS_Q = 1e-6  # rad or m, central-difference step of the spring stiffness


@dataclass
class AnalysisModel:
    """A finalized continuous plant, the controlled frame and the equilibrium.

    Attributes:
        plant: continuous MultibodyPlant (time_step 0) holding only the robot and
            its payload (no contact geometry is used).
        frame_E: controlled frame (+z along the tool axis, away from the part).
        instance: robot model instance.
        q0: (n,) equilibrium configuration, rad / m.
        servo_kp: (n,) joint servo stiffness of a position-controlled robot
            (the stage), N/m or N·m/rad; None for a torque-controlled arm.
        servo_kd: (n,) joint servo damping, N·s/m or N·m·s/rad; None for the arm.
        description: what the model is (robot, payload, pose).
    """

    plant: MultibodyPlant
    frame_E: Frame
    instance: ModelInstanceIndex
    q0: np.ndarray
    servo_kp: np.ndarray | None = None
    servo_kd: np.ndarray | None = None
    description: str = "user plant"
    extras: dict = field(default_factory=dict)


def scenario_analysis_model(scenario) -> AnalysisModel:
    """The scenario's robot with its part welded as in the station, at the start pose.

    The station is built once (scratch builder) for q0 and the grasp X_S,top;
    the analysis plant re-parses the same robot and part SDF continuously.
    """
    from precise_insert import models_sdf
    from precise_insert.station import add_insertion_station

    handles = add_insertion_station(builder=DiagramBuilder(), scenario=scenario)
    sctx = handles.plant.CreateDefaultContext()
    top = handles.plant.GetFrameByName("peg_top", handles.peg_instance)
    X_S_top = handles.plant.CalcRelativeTransform(sctx, handles.frame_S, top)

    kind = scenario.robot.kind
    plant = MultibodyPlant(0.0)
    parser = Parser(plant)
    models_sdf.add_models_package(parser)
    (robot,) = parser.AddModels(url=models_sdf.STAGE_URL if kind == "stage" else models_sdf.ARM_URL)
    base = "stage_base" if kind == "stage" else "arm_link0"
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(base, robot))
    peg_sdf = models_sdf.write_peg(geometry=scenario.peg, contact=scenario.contact)
    (peg,) = parser.AddModels(file_name=str(peg_sdf))
    plant.WeldFrames(
        plant.GetFrameByName("ft_sensor", robot), plant.GetFrameByName("peg_top", peg), X_S_top
    )
    plant.Finalize()
    q0 = np.asarray(handles.q0, dtype=float)
    plant.SetDefaultPositions(robot, q0)
    frame_E = plant.GetBodyByName("peg", peg).body_frame()
    kp = kd = None
    if kind == "stage":
        r = scenario.robot
        kp = np.array([r.stage_kp_linear] * 3 + [r.stage_kp_angular] * 3)
        kd = np.array([r.stage_kd_linear] * 3 + [r.stage_kd_angular] * 3)
    return AnalysisModel(
        plant=plant,
        frame_E=frame_E,
        instance=robot,
        q0=q0,
        servo_kp=kp,
        servo_kd=kd,
        description=(
            f"scenario {scenario.name!r}: {kind} carrying its part "
            f"({scenario.peg.mass:g} kg) at the start pose q0 = {np.round(q0, 6).tolist()}"
        ),
    )


@dataclass
class LinearPlant:
    """ẋ = A x + B_u u + B_w w; y = C x (continuous), about the equilibrium.

    Attributes:
        A: (2n, 2n) with the contact spring inside.
        B_u: (2n, n) command input: joint torque (arm) or servo target (stage).
        B_w: (2n, 1) external world-z force on Eo, N.
        C: (2n + 2, 2n) outputs [q; v; z of Eo (m); contact force on E along world z (N)].
        state_names, output_names: labels.
        u0: (n,) equilibrium command (torque, or servo target).
        J: (6, n) spatial velocity Jacobian of Eo in W at q0.
        M: (n, n) mass matrix at q0.
        A_implicit: (2n, 2n) the part of A that Drake's SAP step treats
            implicitly (contact spring, stage PD actuators); None = all explicit.
    """

    A: np.ndarray
    B_u: np.ndarray
    B_w: np.ndarray
    C: np.ndarray
    state_names: list[str]
    output_names: list[str]
    u0: np.ndarray
    J: np.ndarray
    M: np.ndarray
    A_implicit: np.ndarray | None = None


def _jacobian(plant, ctx, frame_E) -> np.ndarray:
    return plant.CalcJacobianSpatialVelocity(
        ctx,
        JacobianWrtVariable.kV,
        frame_E,
        np.zeros(3),
        plant.world_frame(),
        plant.world_frame(),
    )


def spring_generalized_force(model: AnalysisModel, q, *, k_env: float, preload: float):
    """(n,) generalized force of the spring on Eo: Jᵀ [0, 0, 0, 0, 0, preload − k Δz]."""
    plant = model.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, model.instance, model.q0)
    z0 = plant.CalcRelativeTransform(ctx, plant.world_frame(), model.frame_E).translation()[2]
    plant.SetPositions(ctx, model.instance, q)
    z = plant.CalcRelativeTransform(ctx, plant.world_frame(), model.frame_E).translation()[2]
    J = _jacobian(plant, ctx, model.frame_E)
    return J[5] * (preload - k_env * (z - z0))


def linear_plant(model: AnalysisModel, *, k_env: float, preload: float) -> LinearPlant:
    """Linearise robot + spring (+ servo) about (q0, v = 0); see :class:`LinearPlant`."""
    if not (isinstance(k_env, (int, float)) and math.isfinite(k_env) and k_env >= 0):
        raise ValueError(f"k_env must be a finite stiffness >= 0 N/m, got {k_env!r}")
    plant, inst, q0 = model.plant, model.instance, model.q0
    n = plant.num_velocities(inst)
    if plant.num_velocities() != n or plant.num_positions() != n:
        raise ValueError("the analysis plant must hold the robot's joints only (nq = nv = n)")
    ctx = plant.CreateDefaultContext()
    plant.SetPositions(ctx, inst, q0)
    tau_g = plant.CalcGravityGeneralizedForces(ctx)
    spring0 = spring_generalized_force(model, q0, k_env=k_env, preload=preload)
    tau0 = -tau_g - spring0  # actuation (generalized force) holding the equilibrium
    B_act = plant.MakeActuationMatrix()
    u_act0 = np.linalg.lstsq(B_act, tau0, rcond=None)[0]
    # The spring is not in the Drake plant: linearise it at rest under gravity alone and add
    # the spring's stiffness (with the preload's ∂Jᵀ/∂q term) below.
    plant.get_actuation_input_port().FixValue(ctx, np.linalg.lstsq(B_act, -tau_g, rcond=None)[0])
    lin = Linearize(
        plant,
        ctx,
        plant.get_actuation_input_port().get_index(),
        plant.get_state_output_port().get_index(),
        equilibrium_check_tolerance=1e-6 * (1.0 + np.abs(tau_g).max()),
    )
    A = np.array(lin.A())
    B = np.array(lin.B())  # (2n, n_act): M⁻¹ B_act in the v rows
    M = plant.CalcMassMatrix(ctx)
    K_s = np.zeros((n, n))
    for i in range(n):
        dq = np.zeros(n)
        dq[i] = _EPS_Q
        K_s[:, i] = (
            spring_generalized_force(model, q0 + dq, k_env=k_env, preload=preload)
            - spring_generalized_force(model, q0 - dq, k_env=k_env, preload=preload)
        ) / (2 * _EPS_Q)
    Minv = np.linalg.inv(M)
    A[n:, :n] += Minv @ K_s
    A_imp = np.zeros_like(A)
    A_imp[n:, :n] = Minv @ K_s
    J = _jacobian(plant, ctx, model.frame_E)
    if model.servo_kp is not None:
        kp, kd = np.asarray(model.servo_kp, float), np.asarray(model.servo_kd, float)
        A[:, :n] -= B @ np.diag(kp)
        A[:, n:] -= B @ np.diag(kd)
        A_imp[:, :n] -= B @ np.diag(kp)
        A_imp[:, n:] -= B @ np.diag(kd)
        B_u = B @ np.diag(kp)
        u0 = q0 + np.linalg.lstsq(B_act, tau0, rcond=None)[0] / kp
    else:
        B_u, u0 = B, u_act0
    B_w = np.zeros((2 * n, 1))
    B_w[n:, 0] = Minv @ J[5]
    C = np.zeros((2 * n + 2, 2 * n))
    C[: 2 * n] = np.eye(2 * n)
    C[2 * n, :n] = J[5]
    C[2 * n + 1, :n] = -k_env * J[5]
    states = list(plant.GetStateNames(inst, add_model_instance_prefix=False))
    return LinearPlant(
        A=A,
        B_u=B_u,
        B_w=B_w,
        C=C,
        state_names=states,
        output_names=[f"y_{s}" for s in states] + ["z_E", "f_contact"],
        u0=u0,
        J=J,
        M=M,
        A_implicit=A_imp,
    )
