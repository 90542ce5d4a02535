"""Shared core of the environments: one station diagram and one Simulator per env.

:class:`StationSim` owns the diagram (station + controller + wrench source),
one :class:`Simulator` reused across episodes, and a saved default context.
``reset(q0)`` restores that context (time, state, parameters), puts the robot
at ``q0`` and lets the env reset controller states; it does not rebuild the
diagram (building costs ~0.3 s, a reset ~1 ms). ``advance(dt)`` runs
``AdvanceTo`` over the 1 kHz controller and turns a RuntimeError of the
simulator into a failure message for a "simulator_failure" truncation.

Commands reach the diagram through exported input ports whose values are
fixed in the Context before each ``advance`` (zero-order hold over one policy
period), so no Python runs between controller ticks except the controllers.
"""

import copy
import os
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Context, DiagramBuilder, InputPort

from precise_insert.controllers.wiring import ControllerWiring
from precise_insert.estimation.wrench_source import (
    WrenchSource,
    add_wrench_source,
    reset_wrench_source,
)
from precise_insert.scenarios import (
    InitialPoseError,
    Scenario,
    apply_overrides,
    load_scenario,
    make_scenario,
    sample_initial_pose_error,
)
from precise_insert.station import (
    StationHandles,
    add_insertion_station,
    initial_X_HE,
    robot_positions_for,
)


def load_env_scenario(source, overrides: list[str], field_name: str = "env.scenario") -> Scenario:
    """The scenario of an env config, with ``dotted.key=value`` overrides, validated.

    Args:
        source: a preset name, the path of a scenario YAML file (a string
            ending in ``.yaml``/``.yml``, or an ``os.PathLike``), or a
            Scenario (copied, never mutated).
        overrides: ``dotted.key=value`` assignments applied on top.
        field_name: the config field named in errors.

    Raises:
        ValueError: unknown preset or unreadable file (naming ``field_name``),
            or a bad override.
    """
    if isinstance(source, Scenario):
        scenario = copy.deepcopy(source).validate()
    elif isinstance(source, os.PathLike) or (
        isinstance(source, str) and source.endswith((".yaml", ".yml"))
    ):
        try:
            scenario = load_scenario(source)
        except ValueError as err:
            raise ValueError(f"{field_name}: {err}") from None
    elif isinstance(source, str) and source:
        scenario = make_scenario(source)
    else:
        raise ValueError(
            f"{field_name} must be a preset name, a scenario YAML file or a Scenario, "
            f"got {source!r}"
        )
    if overrides:
        scenario = apply_overrides(scenario, list(overrides))
    return scenario


def sample_robot_start(
    handles: StationHandles,
    scenario: Scenario,
    rng: np.random.Generator,
    X_HE: RigidTransform | None = None,
):
    """An episode's robot start: a pose-error draw (5 values from ``rng``) or a given X_HE.

    The one start draw of every env (:meth:`StationSim.sample_q0`) and of
    :meth:`precise_insert.envs.learned_controller.LearnedController.start_episode`.

    Returns:
        (q0 (nq_robot,), the InitialPoseError or None).
    """
    error: InitialPoseError | None = None
    if X_HE is None:
        error = sample_initial_pose_error(scenario.pose_error, rng)
        X_HE = initial_X_HE(scenario, error)
    q0 = robot_positions_for(handles, handles.X_WH @ X_HE)
    return np.asarray(q0, dtype=float), error


def set_robot_start(
    handles: StationHandles,
    root: Context,
    q0: np.ndarray,
    reset_hooks: list[Callable[[Context, np.ndarray], None]] = (),
) -> None:
    """Put the robot at rest at ``q0`` (rad / m) in ``root`` and run the controller hooks.

    The one robot start of every env (:meth:`StationSim.reset`) and of the
    shared env wiring (:meth:`precise_insert.envs.learned_controller.EnvWiring.start`).
    """
    plant_ctx = handles.plant.GetMyMutableContextFromRoot(root)
    handles.plant.SetPositions(plant_ctx, handles.robot_instance, q0)
    nv = handles.plant.num_velocities(handles.robot_instance)
    handles.plant.SetVelocities(plant_ctx, handles.robot_instance, np.zeros(nv))
    for hook in reset_hooks:
        hook(root, q0)


@dataclass
class SimParts:
    """What a ``wire`` function of :func:`build_sim` added around the station.

    Attributes:
        controller: the controller LeafSystem.
        wrench: the wrench source.
        inputs: input ports to export from the diagram by name (fixed by the
            env before each ``advance``).
        reset_hooks: callables (root_context, q0) for :meth:`StationSim.reset`.
        commands: output ports to export by name: the values the controller's
            command inputs receive where a system drives them.
        systems: anything else the env needs (e.g. the
            :class:`~precise_insert.envs.learned_controller.EnvWiring`).
    """

    controller: object
    wrench: WrenchSource
    inputs: dict[str, InputPort]
    reset_hooks: list[Callable[[Context, np.ndarray], None]] = field(default_factory=list)
    commands: dict = field(default_factory=dict)
    systems: object = None


@dataclass
class StationSim:
    """A built station diagram with its simulator, ready for repeated episodes.

    Attributes:
        scenario: the scenario (a private copy).
        handles: StationHandles of the station inside the diagram.
        diagram: the built Diagram.
        simulator: the one Simulator of this env.
        controller: the controller LeafSystem.
        wrench: the wrench source (its port is F_E_W, about Eo, in W).
        inputs: exported input ports by name (what :meth:`fix` sets).
        reset_hooks: callables (root_context, q0) run on every reset after
            the robot state is set, e.g. to start a controller's state at q0.
        commands: exported output ports by name carrying what the
            controller's command inputs receive (``stage_position_desired``,
            ``residual_desired``, ``F_E_E_desired``, ``X_WE_desired``) where a
            system of the diagram drives them; ``port.Eval(sim.context)``.
        systems: the env wiring of :func:`build_sim`'s ``wire`` (or None).
    """

    scenario: Scenario
    handles: StationHandles
    diagram: object
    simulator: Simulator
    controller: object
    wrench: WrenchSource
    inputs: dict[str, InputPort]
    reset_hooks: list[Callable[[Context, np.ndarray], None]] = field(default_factory=list)
    commands: dict = field(default_factory=dict)
    systems: object = None

    def __post_init__(self) -> None:
        self._default = self.simulator.get_context().Clone()
        plant = self.handles.plant
        self._plant_ctx_of = plant.GetMyMutableContextFromRoot
        self._X_HW = self.handles.X_WH.inverse()

    # ------------------------------------------------------------- episodes
    @property
    def context(self) -> Context:
        """The simulator's root context."""
        return self.simulator.get_context()

    @property
    def time(self) -> float:
        """Simulated time of the current episode, s."""
        return self.context.get_time()

    def sample_q0(self, rng: np.random.Generator, X_HE: RigidTransform | None = None):
        """Robot start configuration for a fresh pose-error draw (or a given X_HE).

        Args:
            rng: the env's generator; five values are drawn (see
                ``sample_initial_pose_error``) unless ``X_HE`` is given.
            X_HE: explicit start pose of E in H (then nothing is drawn).

        Returns:
            (q0 (nq_robot,), the InitialPoseError or None).
        """
        return sample_robot_start(self.handles, self.scenario, rng, X_HE)

    def restore_default(self) -> None:
        """Restore the saved default context (time 0, default state and parameters)."""
        self.context.SetTimeStateAndParametersFrom(self._default)

    def reset(self, q0: np.ndarray, rng: np.random.Generator | None = None) -> None:
        """Restore the default context and put the robot at rest at ``q0``.

        With ``rng`` (the episode's generator), the F/T sensor draws this
        episode's noise seed from it (one integer), so episodes do not repeat
        one noise sequence. Fix the command inputs, then call
        ``simulator.Initialize()``.
        """
        self.restore_default()
        set_robot_start(self.handles, self.context, q0, self.reset_hooks)
        if self.wrench.kind == "sensed":
            reset_wrench_source(self.wrench, self.context, self.X_WE(), rng=rng)

    def fix(self, name: str, value) -> None:
        """Fix the exported input ``name`` to ``value`` (vector or abstract)."""
        self.inputs[name].FixValue(self.context, value)

    def advance(self, duration: float) -> str | None:
        """Advance by ``duration`` s; returns None, or the failure message.

        A plant state that became NaN/inf without any system raising is a
        failure too ("non-finite plant state"), so no NaN reaches an observation.
        """
        target = self.time + duration
        try:
            self.simulator.AdvanceTo(target)
        except RuntimeError as err:
            text = str(err).strip().splitlines()
            return text[0] if text else type(err).__name__
        plant_ctx = self._plant_ctx_of(self.context)
        if not np.isfinite(self.handles.plant.GetPositionsAndVelocities(plant_ctx)).all():
            return f"non-finite plant state at t = {self.time:.6g} s"
        return None

    # ------------------------------------------------------------- readings
    def eval(self, port):
        """Evaluate an output port of a subsystem in the current context."""
        return port.Eval(port.get_system().GetMyContextFromRoot(self.context))

    def X_WE(self) -> RigidTransform:
        """Measured pose of the part frame E in W (a copy: the port's cached
        value changes as the simulation advances)."""
        return RigidTransform(self.eval(self.handles.ports["X_WE"]))

    def X_HE(self) -> RigidTransform:
        """Pose of E in the hole frame H."""
        return self._X_HW @ self.X_WE()

    def F_true(self) -> np.ndarray:
        """(6,) true contact wrench on the part about Eo in W, Drake order, N·m / N."""
        return np.array(self.eval(self.handles.ports["F_E_W_true"]), dtype=float)

    def F_observed(self) -> np.ndarray:
        """(6,) contact wrench from the scenario's wrench source, about Eo in W."""
        return np.array(self.eval(self.wrench.port), dtype=float)

    def depth(self) -> float:
        """Depth of the tip below the hole's top face, m (−p_HE.z)."""
        return float(-self.X_HE().translation()[2])


def add_env_controller(
    *,
    builder: DiagramBuilder,
    station: StationHandles,
    scenario: Scenario,
    add_controller: Callable[[DiagramBuilder, StationHandles, Scenario], ControllerWiring],
) -> tuple[ControllerWiring, WrenchSource]:
    """The controller and wrench source an env puts around its station (the one wiring).

    Adds the controller of ``add_controller`` (an env adder of
    :mod:`precise_insert.controllers.wiring`), then the scenario's wrench
    source (the EKF reads the arm controller's ``arm_torque_commanded``), and
    feeds the controller's ``wrench_input`` from it. Used by
    :func:`build_station_sim` and by
    :func:`precise_insert.envs.learned_controller.add_learned_controller`.

    Returns:
        (the ControllerWiring, the WrenchSource).
    """
    wiring = add_controller(builder, station, scenario)
    torque = None
    if station.robot_kind == "arm":
        torque = wiring.controller.GetOutputPort("arm_torque_commanded")
    wrench = add_wrench_source(
        builder=builder, station=station, scenario=scenario, torque_port=torque
    )
    if wiring.wrench_input is not None:
        builder.Connect(wrench.port, wiring.wrench_input)
    return wiring, wrench


def build_sim(
    *,
    scenario: Scenario,
    wire: Callable[[DiagramBuilder, StationHandles, Scenario], SimParts],
) -> StationSim:
    """Build station + what ``wire`` adds into one diagram with a Simulator.

    Args:
        scenario: validated Scenario (copied; not mutated).
        wire: ``f(builder, handles, scenario) -> SimParts``: adds the
            controller, the wrench source and anything else around the
            station; its ``inputs`` and ``commands`` are exported by name.
    """
    scenario = copy.deepcopy(scenario).validate()
    builder = DiagramBuilder()
    handles = add_insertion_station(builder=builder, scenario=scenario)
    parts = wire(builder, handles, scenario)
    exported = {name: builder.ExportInput(port, name) for name, port in parts.inputs.items()}
    outputs = {name: builder.ExportOutput(port, name) for name, port in parts.commands.items()}
    diagram = builder.Build()
    diagram.set_name(f"env[{scenario.name}]")
    return StationSim(
        scenario=scenario,
        handles=handles,
        diagram=diagram,
        simulator=Simulator(diagram),
        controller=parts.controller,
        wrench=parts.wrench,
        inputs={name: diagram.get_input_port(index) for name, index in exported.items()},
        reset_hooks=list(parts.reset_hooks),
        commands={name: diagram.get_output_port(index) for name, index in outputs.items()},
        systems=parts.systems,
    )


def build_station_sim(
    *,
    scenario: Scenario,
    add_controller: Callable[[DiagramBuilder, StationHandles, Scenario], ControllerWiring],
) -> StationSim:
    """Build station + controller + wrench source into one diagram with a Simulator.

    Args:
        scenario: validated Scenario (copied; not mutated).
        add_controller: an env adder of :mod:`precise_insert.controllers.wiring`,
            ``f(builder, handles, scenario) -> ControllerWiring``; its inputs
            are exported by name, its ``wrench_input`` is fed with the wrench
            source, and its ``reset_hooks`` run on every reset.
    """

    def wire(builder, handles, scenario):
        wiring, wrench = add_env_controller(
            builder=builder, station=handles, scenario=scenario, add_controller=add_controller
        )
        return SimParts(wiring.controller, wrench, dict(wiring.inputs), list(wiring.reset_hooks))

    return build_sim(scenario=scenario, wire=wire)


def policy_period(policy_hz: float, scenario: Scenario, field_name: str) -> float:
    """1/policy_hz rounded to a whole number of control periods, s.

    15 Hz over a 1 ms controller gives 67 ms (14.93 Hz): the policy acts on
    controller ticks, so its period is a multiple of the control period.
    """
    ratio = 1.0 / (policy_hz * scenario.control_period)
    if round(ratio) < 1:
        raise ValueError(
            f"{field_name} {policy_hz!r} Hz is faster than the controller "
            f"({1.0 / scenario.control_period!r} Hz)"
        )
    return round(ratio) * scenario.control_period
