"""Validation: observers and the F/T sensor against the station's true wrench.

One simulated run on an arm scenario goes through the four phases of
:mod:`precise_insert.estimation.validation_rig` (free motion, constant
contact with a −15 N step, sliding, insertion), each scored on its own time
window of :data:`PHASES`. The arm is driven by the rig's gravity-compensated,
critically damped Cartesian impedance + force feed-forward controller with a
gentle approach (validation only). By default a free-motion calibration
(:mod:`.friction_calibration`) first identifies the joint friction, which both
observers then subtract (``identify_friction=False`` leaves it unmodelled).
Disturbances on the plant: joint friction (viscous 0.05 N·m·s/rad + Coulomb 0.1 N·m, tanh with
v_s = 0.01 rad/s) on the plant; Gaussian noise on the measured joint torques
(σ 0.02 N·m) and joint velocities (σ 1e-3 rad/s); the measured joint
positions are quantised like a 20-bit encoder's (Δ = 2π/2²⁰ rad).
"""

import copy
import time
from dataclasses import dataclass, field

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from precise_insert.configs.estimation import ObserverConfig
from precise_insert.estimation.friction_calibration import run_friction_calibration
from precise_insert.estimation.ft_sensor import FTSensorModel
from precise_insert.estimation.lowpass import ButterworthLowpass
from precise_insert.estimation.observers import EkfContactWrenchObserver, MomentumObserver
from precise_insert.estimation.plant_effects import Disturbances, add_arm_disturbances
from precise_insert.estimation.validation_rig import (
    DURATION,
    FORCE_STEP,
    PHASES,
    ValidationController,
    speed_at_contacts,
)

__all__ = [
    "DURATION",
    "FORCE_STEP",
    "PHASES",
    "Disturbances",
    "RunLog",
    "criterion",
    "impact_mask",
    "run_validation",
    "score",
    "speed_at_contacts",
    "whole_run_rms",
]


@dataclass
class RunLog:
    """Logged signals of one validation run (columns are log samples)."""

    t: np.ndarray
    truth: np.ndarray  # (6, N) F_E_W_true
    ekf: np.ndarray  # (6, N)
    momentum: np.ndarray  # (6, N)
    sensed: np.ndarray  # (3, N) filtered sensor force, tared, rotated to W
    V_WE: np.ndarray = None  # (6, N) spatial velocity of E in W, Drake order
    cost_per_step_s: dict = field(default_factory=dict)
    wall_s: float = 0.0
    friction: dict | None = None  # identified friction + calibration info, or None
    #: (6, N) F_E_W of each extra EKF of ``run_validation(ekf_variants=...)``, by name
    variants: dict = field(default_factory=dict)


def run_validation(
    scenario,
    *,
    seed: int | None = None,
    disturbances: Disturbances | None = None,
    duration: float = DURATION,
    identify_friction: bool = True,
    observer_config: ObserverConfig | None = None,
    ekf_variants: dict | None = None,
) -> RunLog:
    """Simulate the phased run on an arm scenario and log truth and estimates.

    Args:
        scenario: an arm scenario (``robot.kind == "arm"``).
        seed: noise/station seed (default: the scenario's).
        disturbances: the plant's unmodelled friction and measurement noise.
        duration: simulated time, s.
        identify_friction: first run the free-motion calibration of
            :mod:`.friction_calibration` and give both observers the
            identified friction model (replacing any in the config).
        observer_config: observer parameters (default:
            ``scenario.estimation.observer``); never modified.
        ekf_variants: optional {name: ObserverConfig} of extra EKFs run on the
            same measured signals (side by side; the identified friction
            replaces theirs too); logged in ``RunLog.variants``.
    """
    from precise_insert.station import add_insertion_station

    if scenario.robot.kind != "arm":
        raise ValueError(
            f"the estimator validation needs robot.kind 'arm', got {scenario.robot.kind!r}"
        )
    dist = disturbances or Disturbances()
    seed = scenario.seed if seed is None else seed
    est = scenario.estimation
    observer_config = copy.deepcopy(observer_config or est.observer)
    variants = {name: copy.deepcopy(cfg) for name, cfg in (ekf_variants or {}).items()}
    for name, cfg in variants.items():
        if not isinstance(cfg, ObserverConfig):
            raise TypeError(
                f"ekf_variants[{name!r}] must be an ObserverConfig, got {type(cfg).__name__}"
            )
    friction = None
    if identify_friction:
        fit, info = run_friction_calibration(scenario, seed=seed, disturbances=dist)
        for cfg in (observer_config, *variants.values()):
            cfg.friction_viscous = [float(x) for x in fit.viscous]
            cfg.friction_coulomb = [float(x) for x in fit.coulomb]
            cfg.friction_stribeck_velocity = fit.stribeck_velocity
        friction = {"identified": fit.as_dict(), "calibration": info}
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
            duration=duration,
        )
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
        disturbances=dist,
        period=period,
        seed=seed,
    )
    observers = {}
    specs = [("ekf", EkfContactWrenchObserver, observer_config)]
    specs.append(("momentum", MomentumObserver, observer_config))
    specs += [(name, EkfContactWrenchObserver, cfg) for name, cfg in variants.items()]
    for name, cls, cfg in specs:
        obs = builder.AddSystem(
            cls(plant=plant, frame_E=h.frame_E, config=cfg, robot_instance=robot)
        )
        builder.Connect(state_measured, obs.GetInputPort("robot_state_measured"))
        builder.Connect(torque_measured, obs.GetInputPort("joint_torque_measured"))
        observers[name] = obs
    sensor = builder.AddSystem(FTSensorModel(est.sensor, seed=seed))
    lowpass = builder.AddSystem(ButterworthLowpass(est.lowpass, size=6))
    builder.Connect(h.ports["wrench_sensor_true"], sensor.get_input_port())
    builder.Connect(sensor.GetOutputPort("wrench_sensor_measured"), lowpass.get_input_port())
    logs = {
        "truth": LogVectorOutput(h.ports["F_E_W_true"], builder, period),
        "ekf": LogVectorOutput(observers["ekf"].GetOutputPort("F_E_W_estimated"), builder, period),
        "momentum": LogVectorOutput(
            observers["momentum"].GetOutputPort("F_E_W_estimated"), builder, period
        ),
        "sensed": LogVectorOutput(lowpass.get_output_port(), builder, period),
        "state": LogVectorOutput(state, builder, period),
        "V_WE": LogVectorOutput(h.ports["V_WE"], builder, period),
    }
    for name in variants:
        logs[f"variant:{name}"] = LogVectorOutput(
            observers[name].GetOutputPort("F_E_W_estimated"), builder, period
        )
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
        if name in ("ekf", "momentum")
    }
    return RunLog(
        t=t,
        truth=data["truth"],
        ekf=data["ekf"],
        momentum=data["momentum"],
        sensed=sensed,
        V_WE=data["V_WE"],
        cost_per_step_s=costs,
        wall_s=wall,
        friction=friction,
        variants={name: data[f"variant:{name}"] for name in variants},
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
        observer.calc_discrete_update(context, values)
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


#: Issue 4's criterion (SI units): insertion RMS ≤ this fraction of the window's
#: peak true force; 63 % lag of the −15 N step ≤ LAG_LIMIT s; constant-contact
#: bias ≤ BIAS_LIMIT N (2 % of 15 N); whole-run EKF/momentum RMS ratio < 1.
RMS_FRACTION_OF_PEAK = 0.05
LAG_LIMIT = 10e-3
BIAS_LIMIT = 0.02 * abs(FORCE_STEP)


def criterion(log: RunLog, rows: list[dict] | None = None) -> dict:
    """The EKF's figures against issue 4's criterion, and which parts fail.

    Args:
        log: one validation run.
        rows: :func:`score` of ``log`` (computed when omitted).

    Returns:
        {"insertion_rms_N", "insertion_rms_limit_N", "lag_s" (None: no
        crossing), "momentum_lag_s", "bias_N", "whole_run_ratio", "failed"
        (names of the failed parts), "met"}.
    """
    by = {(r["scenario"], r["observer"]): r for r in (rows if rows is not None else score(log))}
    ins, step = by[("insertion", "ekf")], by[("constant_contact", "ekf")]
    rms = whole_run_rms(log, exclude_impacts=False)
    out = {
        "insertion_rms_N": ins["rms_error_N"],
        "insertion_rms_limit_N": RMS_FRACTION_OF_PEAK * ins["peak_force_N"],
        "lag_s": step["rise_time_s"],
        "momentum_lag_s": by[("constant_contact", "momentum")]["rise_time_s"],
        "bias_N": step["bias_N"],
        "whole_run_ratio": rms["ekf"] / rms["momentum"],
    }
    failed = []
    if not out["insertion_rms_N"] <= out["insertion_rms_limit_N"]:
        failed.append("insertion_rms")
    if out["lag_s"] is None or out["lag_s"] > LAG_LIMIT + 1e-9:
        failed.append("lag")
    if not out["bias_N"] <= BIAS_LIMIT:
        failed.append("bias")
    if not out["whole_run_ratio"] < 1.0:
        failed.append("whole_run_ratio")
    out["failed"] = failed
    out["met"] = not failed
    return out
