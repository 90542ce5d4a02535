"""Validation rig: observers and the F/T sensor against the station's true wrench.

One simulated run on an arm scenario goes through four phases, each scored on
its own time window (times in s, offsets of the part frame E from its start
pose in W, m):

1. ``free_motion`` [0.05, 0.5): E moves 10 mm along +x in the air.
2. ``constant_contact`` [0.8, 1.3): E is lowered onto the hole part's top face
   (0.5 mm impedance preload) and at 0.8 s a −15 N feed-forward force along
   z_W steps on (the hybrid controller's constant part in seed 004).
3. ``sliding`` [1.3, 1.7): pressing on, E slides 3 mm along +y.
4. ``insertion`` [2.1, 2.9): E is lifted, moved to 0.4 mm off the hole axis
   (inside the chamfers) and pushed in with −15 N: lateral chamfer/wall contact.

The arm is driven by a small gravity-compensated Cartesian impedance + force
feed-forward controller defined here (validation only). Disturbances the
observers do not model: joint friction (viscous 0.05 N·m·s/rad + Coulomb
0.1 N·m, tanh with v_s = 0.01 rad/s) on the plant; Gaussian noise on the
measured joint torques (σ 0.02 N·m) and joint velocities (σ 1e-3 rad/s).
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import LogVectorOutput

from precise_insert.estimation.ft_sensor import FTSensorModel
from precise_insert.estimation.lowpass import ButterworthLowpass
from precise_insert.estimation.observers import EkfContactWrenchObserver, MomentumObserver
from precise_insert.estimation.plant_effects import AdditiveNoise, JointFriction

FORCE_STEP = -15.0  # N along z_W
PHASES = {
    "free_motion": (0.05, 0.5, None),
    "constant_contact": (0.8, 1.3, 0.8),
    "sliding": (1.3, 1.7, None),
    "insertion": (2.1, 2.9, None),
}
DURATION = 2.9


@dataclass
class Disturbances:
    """Unmodelled effects in the validation diagram (SI units)."""

    viscous: float = 0.05  # N·m·s/rad
    coulomb: float = 0.1  # N·m
    stribeck_velocity: float = 0.01  # rad/s
    torque_noise_std: float = 0.02  # N·m
    velocity_noise_std: float = 1e-3  # rad/s


def _smooth(t: float, t0: float, t1: float) -> float:
    """0 before t0, 1 after t1, cosine blend in between."""
    if t <= t0:
        return 0.0
    if t >= t1:
        return 1.0
    return 0.5 - 0.5 * math.cos(math.pi * (t - t0) / (t1 - t0))


def schedule(t: float, top_height: float) -> tuple[np.ndarray, float]:
    """Desired offset of E from its start (m, W) and the z feed-forward force (N).

    Args:
        t: time, s.
        top_height: start height of E above the hole's top face, m.
    """
    dx = 10e-3 * _smooth(t, 0.0, 0.4) + (0.4e-3 - 10e-3) * _smooth(t, 1.8, 2.1)
    dy = 3e-3 * _smooth(t, 1.3, 1.6) - 3e-3 * _smooth(t, 1.8, 2.1)
    press = -(top_height + 0.5e-3)
    dz = press * _smooth(t, 0.5, 0.7) - press * _smooth(t, 1.7, 1.8)
    dz += -(top_height + 8e-3) * _smooth(t, 2.1, 2.7)
    force = FORCE_STEP if (0.8 <= t < 1.7 or t >= 2.1) else 0.0
    return np.array([dx, dy, dz]), force


class ValidationController(LeafSystem):
    """τ = −τ_g + Jᵀ·(K·e − D·V + F_ff) − d_q·v, updated every period.

    Inputs ``robot_state_measured`` (2n); output ``arm_torque_commanded`` (n).
    K = diag(50 N·m/rad ×3, 2000 N/m ×3), D = diag(3 N·m·s/rad ×3, 60 N·s/m ×3).
    """

    def __init__(
        self,
        *,
        plant,
        frame_E,
        robot_instance,
        X_WE0: RigidTransform,
        top_height: float,
        period: float,
    ) -> None:
        super().__init__()
        self._plant, self._frame = plant, frame_E
        self._instance = robot_instance
        self._ctx = plant.CreateDefaultContext()
        self._X0 = X_WE0
        self._top = top_height
        n = plant.num_velocities(robot_instance)
        self._n = n
        self._K = np.array([50.0] * 3 + [2000.0] * 3)
        self._D = np.array([3.0] * 3 + [60.0] * 3)
        self._state = self.DeclareVectorInputPort("robot_state_measured", 2 * n)
        index = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("arm_torque_commanded", index)

    def _update(self, context: Context, discrete_state) -> None:
        x = self._state.Eval(context)
        n, plant, ctx = self._n, self._plant, self._ctx
        plant.SetPositions(ctx, self._instance, x[:n])
        plant.SetVelocities(ctx, self._instance, x[n:])
        world = plant.world_frame()
        X_WE = plant.CalcRelativeTransform(ctx, world, self._frame)
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, self._frame, np.zeros(3), world, world
        )
        J = plant.GetVelocitiesFromArray(self._instance, J.T).T if J.shape[1] != n else J
        V = J @ x[n:]
        offset, force = schedule(context.get_time(), self._top)
        e_p = self._X0.translation() + offset - X_WE.translation()
        R_err = RotationMatrix(self._X0.rotation().matrix() @ X_WE.rotation().matrix().T)
        aa = R_err.ToAngleAxis()
        e_r = aa.axis() * aa.angle()
        F = self._K * np.concatenate([e_r, e_p]) - self._D * V
        F[5] += force
        tau_g = plant.GetVelocitiesFromArray(
            self._instance, plant.CalcGravityGeneralizedForces(ctx)
        )
        tau = -tau_g + J.T @ F - 0.5 * x[n:]
        discrete_state.get_mutable_vector(0).SetFromVector(tau)


@dataclass
class RunLog:
    """Logged signals of one validation run (columns are log samples)."""

    t: np.ndarray
    truth: np.ndarray  # (6, N) F_E_W_true
    ekf: np.ndarray  # (6, N)
    momentum: np.ndarray  # (6, N)
    sensed: np.ndarray  # (3, N) filtered sensor force, tared, rotated to W
    cost_per_step_s: dict = field(default_factory=dict)
    wall_s: float = 0.0


def run_validation(
    scenario,
    *,
    seed: int | None = None,
    disturbances: Disturbances | None = None,
    duration: float = DURATION,
) -> RunLog:
    """Simulate the phased run on an arm scenario and log truth and estimates."""
    from precise_insert.station import add_insertion_station

    if scenario.robot.kind != "arm":
        raise ValueError(
            f"the estimator validation needs robot.kind 'arm', got {scenario.robot.kind!r}"
        )
    dist = disturbances or Disturbances()
    seed = scenario.seed if seed is None else seed
    est = scenario.estimation
    builder = DiagramBuilder()
    h = add_insertion_station(builder=builder, scenario=scenario, seed=seed)
    plant, robot = h.plant, h.robot_instance
    n = plant.num_velocities(robot)
    ctx0 = plant.CreateDefaultContext()
    X_WE0 = plant.CalcRelativeTransform(ctx0, plant.world_frame(), h.frame_E)
    top = X_WE0.translation()[2] - h.X_WH.translation()[2]
    period = scenario.control_period
    ctrl = builder.AddSystem(
        ValidationController(
            plant=plant,
            frame_E=h.frame_E,
            robot_instance=robot,
            X_WE0=X_WE0,
            top_height=top,
            period=period,
        )
    )
    state = h.ports["robot_state_measured"]
    builder.Connect(state, ctrl.get_input_port())
    builder.Connect(ctrl.get_output_port(), h.ports["arm_torque_commanded"])
    friction = builder.AddSystem(
        JointFriction(
            num_positions=n,
            viscous=[dist.viscous] * n,
            coulomb=[dist.coulomb] * n,
            stribeck_velocity=dist.stribeck_velocity,
        )
    )
    builder.Connect(state, friction.get_input_port())
    builder.Connect(friction.get_output_port(), plant.get_applied_generalized_force_input_port())
    torque_noise = builder.AddSystem(
        AdditiveNoise(
            std=[dist.torque_noise_std] * n, period=period, seed=seed, stream=1, name="joint_torque"
        )
    )
    state_noise = builder.AddSystem(
        AdditiveNoise(
            std=[0.0] * n + [dist.velocity_noise_std] * n,
            period=period,
            seed=seed,
            stream=2,
            name="robot_state",
        )
    )
    builder.Connect(ctrl.get_output_port(), torque_noise.get_input_port())
    builder.Connect(state, state_noise.get_input_port())
    observers = {}
    for name, cls in (("ekf", EkfContactWrenchObserver), ("momentum", MomentumObserver)):
        obs = builder.AddSystem(
            cls(plant=plant, frame_E=h.frame_E, config=est.observer, robot_instance=robot)
        )
        builder.Connect(state_noise.get_output_port(), obs.GetInputPort("robot_state_measured"))
        builder.Connect(torque_noise.get_output_port(), obs.GetInputPort("joint_torque_measured"))
        observers[name] = obs
    sensor = builder.AddSystem(FTSensorModel(est.sensor, seed=seed))
    lowpass = builder.AddSystem(ButterworthLowpass(est.lowpass, size=6))
    builder.Connect(h.ports["wrench_sensor_measured"], sensor.get_input_port())
    builder.Connect(sensor.GetOutputPort("wrench_sensor_measured"), lowpass.get_input_port())
    logs = {
        "truth": LogVectorOutput(h.ports["F_E_W_true"], builder, period),
        "ekf": LogVectorOutput(observers["ekf"].GetOutputPort("F_E_W_estimated"), builder, period),
        "momentum": LogVectorOutput(
            observers["momentum"].GetOutputPort("F_E_W_estimated"), builder, period
        ),
        "sensed": LogVectorOutput(lowpass.get_output_port(), builder, period),
        "state": LogVectorOutput(state, builder, period),
    }
    diagram = builder.Build()
    simulator = Simulator(diagram)
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    root = simulator.get_context()
    data = {k: v.FindLog(root).data() for k, v in logs.items()}
    t = logs["truth"].FindLog(root).sample_times()
    sensed = _sensor_force_in_world(plant, robot, h.frame_S, data["state"], data["sensed"], t)
    costs = {
        name: _cost_per_update(obs, obs.GetMyContextFromRoot(root))
        for name, obs in observers.items()
    }
    return RunLog(
        t=t,
        truth=data["truth"],
        ekf=data["ekf"],
        momentum=data["momentum"],
        sensed=sensed,
        cost_per_step_s=costs,
        wall_s=wall,
    )


def _sensor_force_in_world(plant, robot, frame_S, states, wrench_S, t) -> np.ndarray:
    """Sensed force re-expressed in W and tared over the first 50 ms (3, N)."""
    ctx = plant.CreateDefaultContext()
    n = plant.num_positions(robot)
    forces = np.zeros((3, states.shape[1]))
    for k in range(states.shape[1]):
        plant.SetPositions(ctx, robot, states[:n, k])
        R_WS = plant.CalcRelativeRotationMatrix(ctx, plant.world_frame(), frame_S)
        forces[:, k] = R_WS.matrix() @ wrench_S[3:, k]
    tare = forces[:, (t > 0.02) & (t < 0.05)].mean(axis=1)
    return forces - tare[:, None]


def _cost_per_update(observer, context: Context, repeats: int = 200) -> float:
    """Mean wall time of one observer update at the final state, s."""
    values = observer.AllocateDiscreteVariables()
    start = time.perf_counter()
    for _ in range(repeats):
        observer._update(context, values)
    return (time.perf_counter() - start) / repeats


def rise_lag(t, truth, estimate, t_step, final_window=(0.2, 0.45)) -> float | None:
    """Lag of the estimate's 63 % crossing behind the truth's after a step, s."""
    before = (t >= t_step - 0.03) & (t < t_step)
    after = (t >= t_step + final_window[0]) & (t < t_step + final_window[1])
    y0, y1 = truth[before].mean(), truth[after].mean()
    level = y0 + 0.632 * (y1 - y0)
    sign = np.sign(y1 - y0)

    def crossing(y):
        hit = (t >= t_step) & (sign * (y - level) >= 0)
        return t[np.argmax(hit)] if hit.any() else None

    t_true, t_est = crossing(truth), crossing(estimate)
    if t_true is None or t_est is None:
        return None
    return float(t_est - t_true)


def impact_mask(t: np.ndarray, truth: np.ndarray, jump: float = 20.0, hold: float = 0.02):
    """True within ``hold`` s after any one-sample jump of the true force > ``jump`` N.

    Impacts in the simulation put hundreds of newtons into one 1 ms sample (an
    impulse); no causal observer sampled at that rate can reproduce it, and
    such samples would dominate every RMS figure. Rows report the error with
    and without these windows.
    """
    step = np.linalg.norm(np.diff(truth[3:], axis=1), axis=0)
    mask = np.zeros(len(t), dtype=bool)
    for k in np.flatnonzero(step > jump) + 1:
        mask |= (t >= t[k] - 1e-9) & (t < t[k] + hold)
    return mask


def _rms(est: np.ndarray, truth: np.ndarray, window: np.ndarray) -> float:
    err = est[3:, window] - truth[3:, window]
    return float(np.sqrt(np.mean(np.sum(err**2, axis=0)))) if window.any() else float("nan")


def score(log: RunLog) -> list[dict]:
    """Rows {scenario, observer, rms_error_N, peak_force_N, bias_N, rise_time_s, …}.

    rms_error_N and peak_force_N use every sample of the phase window; the
    ``*_excluding_impacts`` fields leave out :func:`impact_mask`. bias_N is
    the norm of the mean force error over the window (from 0.2 s after the
    force step in a step phase). rise_time_s is the lag of the estimate's 63 %
    crossing of the f_z step behind the truth's own 63 % crossing.
    """
    impacts = impact_mask(log.t, log.truth)
    rows = []
    for phase, (t0, t1, t_step) in PHASES.items():
        window = (log.t >= t0) & (log.t < t1)
        calm = window & ~impacts
        true_f = np.linalg.norm(log.truth[3:], axis=0)
        steady = window & (log.t >= (t_step + 0.2 if t_step is not None else t0))
        for name in ("ekf", "momentum"):
            est = getattr(log, name)
            bias = np.linalg.norm((est[3:, steady] - log.truth[3:, steady]).mean(axis=1))
            rise = None
            if t_step is not None:
                rise = rise_lag(log.t, log.truth[5], est[5], t_step)
            rows.append(
                {
                    "scenario": phase,
                    "observer": name,
                    "rms_error_N": _rms(est, log.truth, window),
                    "peak_force_N": float(true_f[window].max()),
                    "bias_N": float(bias),
                    "rise_time_s": rise,
                    "cost_per_step_s": float(log.cost_per_step_s[name]),
                    "rms_error_excluding_impacts_N": _rms(est, log.truth, calm),
                    "peak_force_excluding_impacts_N": float(true_f[calm].max()),
                }
            )
    return rows


def whole_run_rms(log: RunLog, *, exclude_impacts: bool) -> dict:
    """RMS force error of each observer over t ≥ 0.05 s, N."""
    window = log.t >= 0.05
    if exclude_impacts:
        window &= ~impact_mask(log.t, log.truth)
    return {name: _rms(getattr(log, name), log.truth, window) for name in ("ekf", "momentum")}
