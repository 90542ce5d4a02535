"""Assemble the sampled-data loop of a linear plant and a discrete controller law.

Blocks (all ``control.StateSpace``, dt = h, signals connected by name):

- ``plant``: :func:`~.analysis_sampled.sampled_plant` of the continuous
  robot + contact spring (+ servo): inputs the command ``u`` and the external
  force ``w`` on Eo, outputs the sampled state ``y_*``, ``z_E`` and
  ``f_contact``;
- ``sensor``: the force measurement path ``f_contact → F_meas``
  (:func:`measurement_model`), present when the law reads a force;
- ``controller``: the discrete law (:class:`~.analysis_linearize.LinearController`).

A loop gain is taken at a named break point: ``"force_measured_z"`` (the
controller's force input) or ``"command_z"`` (the scalar c·u of the command
entering the plant along b; for the arm the task-space z force, for the
stage the z servo target).
"""

import math
from dataclasses import dataclass

import control as ct
import numpy as np
from scipy import signal

from precise_insert.controllers.analysis_linearize import LinearController
from precise_insert.controllers.analysis_model import LinearPlant
from precise_insert.controllers.analysis_sampled import (
    Timing,
    breaker,
    measurement_path,
    names,
    rename_inputs,
    rename_outputs,
    sampled_plant,
)

BREAK_POINTS = ("force_measured_z", "command_z")


@dataclass(frozen=True)
class MeasurementModel:
    """The force path between contact and controller, at the control period.

    Attributes:
        source: "true", "sensed" or "estimated".
        delay_steps: whole control periods of latency.
        filter_tf: (num, den) discrete filter in z, or None.
        description: one line for results.
    """

    source: str
    delay_steps: int
    filter_tf: tuple | None
    description: str


def measurement_model(estimation, control_period: float) -> MeasurementModel:
    """Force path of the scenario's ``estimation`` config at the control period h.

    - "true": the plant's contact wrench, sampled at t_k (no delay, no filter).
    - "sensed": F/T sensor with ``latency`` plus one sample per discrete block
      of the Drake chain (sensor, filter: simultaneous updates), then the
      Butterworth low-pass (designed by scipy at 1/h).
    - "estimated": the EKF approximated as a first-order observer lag
      y_k = (1 − a) y_{k−1} + a f_k, a = 1 − exp(−K_O h) with K_O the
      momentum-observer gain (measured lags 6–8 ms, configs/estimation.py),
      plus one sample for the observer block.
    """
    h = float(control_period)
    src = estimation.wrench_source
    if src == "true":
        return MeasurementModel("true", 0, None, "true contact force sampled at t_k")
    if src == "sensed":
        lat = int(round(estimation.sensor.latency / h)) if estimation.sensor.latency_enabled else 0
        lp = estimation.lowpass
        b, a = signal.butter(lp.order, lp.cutoff_hz, btype="lowpass", fs=1.0 / h)
        return MeasurementModel(
            "sensed",
            lat + 2,
            (b, a),
            f"F/T sensor latency {lat} + 2 block samples, Butterworth order {lp.order} "
            f"at {lp.cutoff_hz:g} Hz",
        )
    if src == "estimated":
        a = 1.0 - math.exp(-estimation.observer.momentum_gain * h)
        return MeasurementModel(
            "estimated",
            1,
            (np.array([a, 0.0]), np.array([1.0, a - 1.0])),
            f"observer as a first-order lag K_O = {estimation.observer.momentum_gain:g}/s "
            "+ 1 block sample",
        )
    raise ValueError(f"estimation.wrench_source must be true|sensed|estimated, got {src!r}")


TRUE_FORCE = MeasurementModel("true", 0, None, "true contact force sampled at t_k")


@dataclass
class LoopModels:
    """Named models of one sampled-data loop.

    Attributes:
        plant: lifted ZOH plant (states [x; u_held]).
        controller: discrete controller law.
        sensor: force measurement path (None when the law reads no force).
        closed_loop: inputs w (N) and the references, outputs z_E (m),
            f_contact (N), F_meas (N, if any) and u.
        loop_gain: SISO L at ``break_point`` (negative-feedback convention).
        break_point: where L was taken.
    """

    plant: ct.StateSpace
    controller: ct.StateSpace
    sensor: ct.StateSpace | None
    closed_loop: ct.StateSpace
    loop_gain: ct.StateSpace
    break_point: str


def controller_ss(lc: LinearController, dt: float, n_u: int) -> ct.StateSpace:
    """``control.StateSpace`` of the law: inputs r, outputs u (n_u)."""
    return ct.ss(
        lc.A,
        lc.B,
        lc.C,
        lc.D,
        dt,
        inputs=list(lc.input_names),
        outputs=names("u", n_u),
        states=list(lc.state_names),
        name="controller",
    )


def loop_plant(lp: LinearPlant, timing: Timing, discretization: str) -> ct.StateSpace:
    """The loop's lifted plant block (inputs ``u``, ``w``; outputs ``lp.output_names``)."""
    return sampled_plant(
        A=lp.A,
        B_u=lp.B_u,
        B_w=lp.B_w,
        C=lp.C,
        timing=timing,
        state_names=lp.state_names,
        input_name="u",
        disturbance_name="w",
        output_names=lp.output_names,
        discretization=discretization,
        A_implicit=lp.A_implicit,
    )


def build_loop(
    lp: LinearPlant,
    lc: LinearController,
    timing: Timing,
    *,
    measurement: MeasurementModel = TRUE_FORCE,
    break_point: str,
    break_dirs: tuple[np.ndarray, np.ndarray] | None = None,
    discretization: str = "zoh",
) -> LoopModels:
    """Closed loop and loop gain; ``break_dirs`` = (b, c) for ``"command_z"``."""
    if break_point not in BREAK_POINTS:
        raise ValueError(f"break_point must be one of {BREAK_POINTS}, got {break_point!r}")
    h, n_u = timing.control_period, lp.B_u.shape[1]
    plant = loop_plant(lp, timing, discretization)
    ctrl = controller_ss(lc, h, n_u)
    sensor = None
    blocks = [plant, ctrl]
    if lc.uses_force:
        sensor = measurement_path(
            dt=h,
            delay_steps=measurement.delay_steps,
            filter_tf=measurement.filter_tf,
            input_name="f_contact",
            output_name="F_meas",
        )
        blocks.append(sensor)
    refs = [s for s in lc.input_names if s in ("z_des", "f_ref")]
    outs = ["z_E", "f_contact"] + (["F_meas"] if sensor is not None else []) + names("u", n_u)
    closed = ct.interconnect(
        blocks,
        inplist=["w"] + refs,
        outlist=outs,
        inputs=["w"] + refs,
        outputs=outs,
        name="closed_loop",
        check_unused=False,
    )
    if break_point == "force_measured_z":
        if sensor is None:
            raise ValueError("break_point 'force_measured_z' needs a law that reads a force")
        opened = [plant, rename_inputs(ctrl, {"F_meas": "F_meas_in"}), sensor]
        G = ct.interconnect(opened, inplist=["F_meas_in"], outlist=["F_meas"], check_unused=False)
    else:
        if break_dirs is None:
            raise ValueError("break_point 'command_z' needs break_dirs = (b, c)")
        raw = {s: s.replace("u", "u_raw", 1) for s in ctrl.output_labels}
        brk = breaker(dt=h, b=break_dirs[0], c=break_dirs[1], signal="u", break_name="s")
        opened = [plant, rename_outputs(ctrl, raw), brk] + ([sensor] if sensor else [])
        G = ct.interconnect(opened, inplist=["s_in"], outlist=["s"], check_unused=False)
    L = ct.ss(  # L = −G: the loop closes with +1 at the break, i.e. 1/(1 + L)
        G.A,
        G.B,
        -G.C,
        -G.D,
        h,
        inputs=["e"],
        outputs=["L_e"],
        states=list(G.state_labels),
        name="loop_gain",
    )
    return LoopModels(plant, ctrl, sensor, closed, L, break_point)
