"""Free-motion friction calibration run of the arm (before the validation run).

What a real arm does once before contact estimation: lift the tool clear of
the workpiece, move every joint through a multi-sine trajectory (a fast part
for the viscous slope, a slow part inside the Stribeck region for v_s), log
what the observers measure (noisy q, v and measured τ) and fit the friction
with :func:`precise_insert.estimation.friction_id.identify_joint_friction`.
The plant's true friction parameters are never read; the run checks that the
part never touched anything (the fit assumes τ_ext = 0).

Schedule (s): 0–``LIFT_TIME`` cosine blend from the start pose to q_up (E
``LIFT_HEIGHT`` higher, by differential inverse kinematics); then
``FAST_TIME`` of sines with joint speed amplitude ``FAST_SPEED``; then
``SLOW_TIME`` with ``SLOW_SPEED``. Joint j oscillates at its own frequency.
"""

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from precise_insert.estimation.dynamics import RigidBodyTerms
from precise_insert.estimation.friction_id import FrictionFit, identify_joint_friction
from precise_insert.estimation.plant_effects import Disturbances, add_arm_disturbances

LIFT_HEIGHT = 0.08  # m, E above its start height before exciting the joints
LIFT_TIME = 0.4  # s
FAST_TIME = 2.5  # s
SLOW_TIME = 2.0  # s
FAST_SPEED = 0.3  # rad/s, joint speed amplitude of the fast part
SLOW_SPEED = 0.03  # rad/s, of the slow part
NATURAL_FREQUENCY = 30.0  # rad/s, of the joint PD loops
#: Noise stream offset: the calibration's noise is independent of the validation's.
STREAM_OFFSET = 10


def calibration_duration() -> float:
    """Length of the calibration run, s."""
    return LIFT_TIME + FAST_TIME + SLOW_TIME


def _lifted_positions(plant, frame_E, instance, q0: np.ndarray, height: float) -> np.ndarray:
    """q with E raised by ``height`` along z_W, orientation kept (5 Newton steps)."""
    ctx = plant.CreateDefaultContext()
    world = plant.world_frame()
    every_v = np.arange(plant.num_velocities(), dtype=float)
    index = plant.GetVelocitiesFromArray(instance, every_v).astype(int)
    plant.SetPositions(ctx, instance, q0)
    p_goal = plant.CalcRelativeTransform(ctx, world, frame_E).translation() + [0, 0, height]
    R_goal = plant.CalcRelativeTransform(ctx, world, frame_E).rotation()
    q = q0.copy()
    for _ in range(5):
        plant.SetPositions(ctx, instance, q)
        X = plant.CalcRelativeTransform(ctx, world, frame_E)
        aa = (R_goal @ X.rotation().inverse()).ToAngleAxis()
        error = np.concatenate([aa.axis() * aa.angle(), p_goal - X.translation()])
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, frame_E, np.zeros(3), world, world
        )[:, index]
        q = q + np.linalg.pinv(J) @ error
    return q


def calibration_reference(t: float, q0: np.ndarray, q_up: np.ndarray):
    """Desired (q, v) of the calibration at time t (rad, rad/s), shapes (n,)."""
    n = q0.size
    if t < LIFT_TIME:
        s = t / LIFT_TIME
        blend = 0.5 - 0.5 * np.cos(np.pi * s)
        rate = 0.5 * np.pi * np.sin(np.pi * s) / LIFT_TIME
        return q0 + blend * (q_up - q0), rate * (q_up - q0)
    tau = t - LIFT_TIME
    fast = tau < FAST_TIME
    omega = 2 * np.pi * ((1.0 + 0.37 * np.arange(n)) if fast else (0.4 + 0.13 * np.arange(n)))
    speed = FAST_SPEED if fast else SLOW_SPEED
    tau = tau if fast else tau - FAST_TIME
    # q = q_up + (speed/ω)·sin(ωτ): starts at q_up with speed amplitude `speed`.
    return q_up + speed / omega * np.sin(omega * tau), speed * np.cos(omega * tau)


class CalibrationController(LeafSystem):
    """τ = −τ_g(q) + M_d·(ω²·(q_d − q) + 2ω·(v_d − v)) joint PD, zero-order hold.

    .. pydrake_system::

        name: CalibrationController
        input_ports:
        - robot_state_measured
        output_ports:
        - arm_torque_commanded

    M_d = diag of M(q_up) (kg·m²), ω = ``NATURAL_FREQUENCY``; explicit
    actuation check 2ω·h ≈ 0.06 at h = 1 ms. The torque is discrete state.
    """

    def __init__(self, *, plant, instance, q0: np.ndarray, q_up: np.ndarray, period: float):
        """Args: finalized plant, arm instance, start and lifted q (rad), period (s)."""
        super().__init__()
        self._plant, self._instance = plant, instance
        self._ctx = plant.CreateDefaultContext()
        self._q0, self._q_up = np.asarray(q0, float), np.asarray(q_up, float)
        n = self._q0.size
        self._n = n
        plant.SetPositions(self._ctx, instance, self._q_up)
        every_v = np.arange(plant.num_velocities(), dtype=float)
        index = plant.GetVelocitiesFromArray(instance, every_v).astype(int)
        self._Md = np.diag(plant.CalcMassMatrix(self._ctx))[index]
        self._state = self.DeclareVectorInputPort("robot_state_measured", 2 * n)
        state = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("arm_torque_commanded", state)

    def _update(self, context: Context, discrete_state) -> None:
        x = self._state.Eval(context)
        n, w = self._n, NATURAL_FREQUENCY
        q_d, v_d = calibration_reference(context.get_time(), self._q0, self._q_up)
        self._plant.SetPositions(self._ctx, self._instance, x[:n])
        tau_g = self._plant.GetVelocitiesFromArray(
            self._instance, self._plant.CalcGravityGeneralizedForces(self._ctx)
        )
        tau = -tau_g + self._Md * (w**2 * (q_d - x[:n]) + 2 * w * (v_d - x[n:]))
        discrete_state.get_mutable_vector(0).SetFromVector(tau)


def run_friction_calibration(
    scenario, *, seed: int, disturbances: Disturbances
) -> tuple[FrictionFit, dict]:
    """Simulate the calibration on the scenario's station and fit the friction.

    Args:
        scenario: an arm scenario (the same station as the validation run).
        seed: noise seed (streams offset by ``STREAM_OFFSET``).
        disturbances: the simulated plant's friction and noise (the fit only
            sees their effect on the measured signals).

    Returns:
        (fit, info): the identified friction and {"duration_s", "max_contact_force_N",
        "max_joint_speed_rad_per_s", "wall_s"}.
    """
    import time

    from precise_insert.station import add_insertion_station

    builder = DiagramBuilder()
    h = add_insertion_station(builder=builder, scenario=scenario, seed=seed)
    plant, robot = h.plant, h.robot_instance
    n = plant.num_velocities(robot)
    q0 = plant.GetPositions(plant.CreateDefaultContext(), robot)
    q_up = _lifted_positions(plant, h.frame_E, robot, q0, LIFT_HEIGHT)
    period = scenario.control_period
    ctrl = builder.AddSystem(
        CalibrationController(plant=plant, instance=robot, q0=q0, q_up=q_up, period=period)
    )
    state = h.ports["robot_state_measured"]
    builder.Connect(state, ctrl.get_input_port())
    builder.Connect(ctrl.get_output_port(), h.ports["arm_torque_commanded"])
    state_measured, torque_measured = add_arm_disturbances(
        builder=builder,
        plant=plant,
        state=state,
        torque=ctrl.get_output_port(),
        num_joints=n,
        disturbances=disturbances,
        period=period,
        seed=seed,
        stream_offset=STREAM_OFFSET,
    )
    # Logged at the plant step: the identification's momentum balance is the plant's.
    step = plant.time_step()
    logs = {
        "x": LogVectorOutput(state_measured, builder, step),
        "tau": LogVectorOutput(torque_measured, builder, step),
        "truth": LogVectorOutput(h.ports["F_E_W_true"], builder, step),
    }
    diagram = builder.Build()
    simulator = Simulator(diagram)
    start = time.perf_counter()
    simulator.AdvanceTo(calibration_duration())
    wall = time.perf_counter() - start
    root = simulator.get_context()
    data = {k: log.FindLog(root).data() for k, log in logs.items()}
    contact = float(np.max(np.linalg.norm(data["truth"], axis=0)))
    if contact > 1e-9:
        raise RuntimeError(f"the friction calibration touched the part ({contact!r} N)")
    terms = RigidBodyTerms(plant=plant, frame_E=h.frame_E, robot_instance=robot)
    x = data["x"]
    fit = identify_joint_friction(
        terms=terms, q=x[:n], v=x[n:], tau=data["tau"], period=step
    )
    info = {
        "duration_s": calibration_duration(),
        "max_contact_force_N": contact,
        "max_joint_speed_rad_per_s": float(np.max(np.abs(x[n:]))),
        "wall_s": wall,
    }
    return fit, info
