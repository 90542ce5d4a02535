"""Wrench sources: true, sensed (F/T model + Butterworth), estimated (EKF), as one builder.

Usable by anyone wiring a station by hand (the environments use it).

``add_wrench_source`` returns an output port carrying the contact spatial
force on the part, about Eo, expressed in W, Drake order [τ; f] (N·m, N), for
the scenario's ``estimation.wrench_source``:

- "true": the station's ``F_E_W_true``;
- "sensed": ``wrench_sensor_true`` → :class:`FTSensorModel` →
  :class:`ButterworthLowpass` → :class:`SensedContactWrench` (re-expressed in
  W, shifted to Eo, the part's weight removed analytically);
- "estimated": :class:`EkfContactWrenchObserver` on the robot state and the
  controller's commanded torque (arm only).
"""

from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, DiagramBuilder, OutputPort

from precise_insert.estimation.sensed_wrench import SensedContactWrench

__all__ = ["WrenchSource", "add_wrench_source", "episode_sensor_seed", "reset_wrench_source"]


@dataclass
class WrenchSource:
    """The systems behind one wrench source.

    Attributes:
        kind: "true", "sensed" or "estimated".
        port: output port of F_E_W (6, about Eo, in W, Drake order).
        sensor: the FTSensorModel ("sensed" only).
        lowpass: the ButterworthLowpass ("sensed" only).
        converter: the SensedContactWrench ("sensed" only).
        observer: the EKF observer ("estimated" only).
    """

    kind: str
    port: OutputPort
    sensor: object = None
    lowpass: object = None
    converter: object = None
    observer: object = None


def add_wrench_source(
    *,
    builder: DiagramBuilder,
    station,
    scenario,
    torque_port: OutputPort | None = None,
) -> WrenchSource:
    """Add the systems of ``scenario.estimation.wrench_source`` and return its port.

    Args:
        builder: the builder holding the station.
        station: StationHandles.
        scenario: the Scenario (estimation config, seed).
        torque_port: the controller's ``arm_torque_commanded`` (needed by "estimated").

    Raises:
        ValueError: "estimated" on the stage or without ``torque_port``.
    """
    est = scenario.estimation
    kind = est.wrench_source
    if kind == "true":
        return WrenchSource(kind, station.ports["F_E_W_true"])
    if kind == "sensed":
        from precise_insert.estimation.ft_sensor import FTSensorModel
        from precise_insert.estimation.lowpass import ButterworthLowpass

        plant = station.plant
        sensor = builder.AddSystem(FTSensorModel(est.sensor, seed=scenario.seed))
        lowpass = builder.AddSystem(ButterworthLowpass(est.lowpass, size=6))
        body = station.frame_E.body()
        ctx = plant.CreateDefaultContext()
        convert = builder.AddSystem(
            SensedContactWrench(
                X_SE=station.X_SE,
                mass=body.get_mass(ctx),
                p_ECm=body.CalcCenterOfMassInBodyFrame(ctx),
                gravity_W=plant.gravity_field().gravity_vector(),
            )
        )
        builder.Connect(station.ports["wrench_sensor_true"], sensor.get_input_port())
        builder.Connect(sensor.GetOutputPort("wrench_sensor_measured"), lowpass.get_input_port())
        builder.Connect(lowpass.get_output_port(), convert.GetInputPort("wrench_sensor_estimated"))
        builder.Connect(station.ports["X_WE"], convert.GetInputPort("X_WE"))
        return WrenchSource(
            kind, convert.get_output_port(), sensor=sensor, lowpass=lowpass, converter=convert
        )
    if station.robot_kind != "arm":
        raise ValueError(
            f"estimation.wrench_source 'estimated' needs an arm (EKF on joint torques), "
            f"got robot.kind {station.robot_kind!r}"
        )
    if torque_port is None:
        raise ValueError("estimation.wrench_source 'estimated' needs the controller's torque port")
    from precise_insert.estimation.observers import EkfContactWrenchObserver

    observer = builder.AddSystem(
        EkfContactWrenchObserver(
            plant=station.plant,
            frame_E=station.frame_E,
            config=est.observer,
            robot_instance=station.robot_instance,
        )
    )
    builder.Connect(
        station.ports["robot_state_measured"], observer.GetInputPort("robot_state_measured")
    )
    builder.Connect(torque_port, observer.GetInputPort("joint_torque_measured"))
    return WrenchSource(kind, observer.GetOutputPort("F_E_W_estimated"), observer=observer)


def episode_sensor_seed(rng: np.random.Generator) -> int:
    """One draw from the episode's generator: a sensor seed in [0, 2⁵³)."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return int(rng.integers(0, 2**53))


def reset_wrench_source(
    source: WrenchSource,
    root_context: Context,
    X_WE: RigidTransform,
    *,
    rng: np.random.Generator | None = None,
    seed: int | None = None,
) -> None:
    """Start the sensor chain in the steady state of the part hanging at rest at X_WE.

    With ``rng`` (the episode's generator; one integer is drawn, see
    :func:`episode_sensor_seed`) or an explicit ``seed``, the F/T sensor's
    noise/drift seed parameter is set for this episode, so episodes do not
    repeat one noise sequence while the same generator state still gives the
    same readings bitwise. Without either, the sensor keeps the seed in the
    context (after a restore from the default context: the scenario seed).

    Without this the Butterworth filter starts from zero while the untared
    sensor reads the part's weight, a start-up transient that looks like a
    contact. The sensor and the filter each get their ``set_steady_state``
    with the reading. No-op for the other sources (the EKF initialises
    itself on its first sample).

    Args:
        source: what :func:`add_wrench_source` returned.
        root_context: the diagram's context.
        rng: the episode's generator (mutually exclusive with ``seed``).
        seed: explicit sensor seed, an integer in [0, 2⁵³).
        X_WE: the part's start pose (the reading is
            :meth:`SensedContactWrench.static_reading`; a discrete plant reports
            zero reaction forces before its first step).
    """
    if rng is not None and seed is not None:
        raise ValueError(f"give rng or seed, not both (seed {seed!r})")
    if source.kind != "sensed":
        return
    if rng is not None:
        seed = episode_sensor_seed(rng)
    sensor_ctx = source.sensor.GetMyMutableContextFromRoot(root_context)
    if seed is not None:
        source.sensor.set_seed(sensor_ctx, seed)
    reading = source.converter.static_reading(X_WE)
    source.sensor.set_steady_state(sensor_ctx, reading)
    source.lowpass.set_steady_state(
        source.lowpass.GetMyMutableContextFromRoot(root_context), reading
    )
