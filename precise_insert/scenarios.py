"""Typed scenario configs, presets for each seed's task, and YAML in/out.

A :class:`Scenario` nests one dataclass per component. It is plain data: the
station, controllers and environments read it and never mutate it. YAML goes
through ``pydrake.common.yaml`` so unknown keys fail loudly.

Units are SI throughout: metres, kilograms, seconds, radians, newtons, pascals.
"""

import copy
import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from precise_insert.atomic import write_text_atomically
from precise_insert.checks import at_most as _at_most
from precise_insert.checks import non_negative as _non_negative
from precise_insert.checks import number as _finite
from precise_insert.checks import positive as _positive
from precise_insert.configs.controllers import AdmittanceGains, ControllerConfig
from precise_insert.configs.estimation import EstimationConfig
from precise_insert.models_sdf.geometry import (
    CONTACT_APPROXIMATIONS,
    CONTACT_MODELS,
    HOLE_STYLES,
    PEG_SHAPES,
    ContactProperties,
    HoleGeometry,
    PegGeometry,
)
from precise_insert.models_sdf.parts.validate import check_pin_offsets

ROBOT_KINDS = ("stage", "arm")
POSE_ERROR_DISTRIBUTIONS = ("uniform", "normal", "ring8")
DEFAULT_SCENARIO = "micro_peg"

__all__ = [
    "ContactProperties",
    "ControllerConfig",
    "DEFAULT_SCENARIO",
    "EstimationConfig",
    "HoleGeometry",
    "InitialPoseError",
    "PegGeometry",
    "PRESETS",
    "PoseErrorConfig",
    "RobotConfig",
    "Scenario",
    "apply_overrides",
    "load_scenario",
    "make_scenario",
    "preset_names",
    "sample_initial_pose_error",
    "save_scenario",
    "scenario_from_yaml",
    "scenario_to_yaml",
]


@dataclass
class RobotConfig:
    """The robot carrying the part and where the hole sits.

    Attributes:
        kind: "stage" (6-axis micro-assembly stage, position-controlled through
            implicit PD actuators) or "arm" (7-DOF torque-controlled arm).
        hole_position: for the arm, p_WH, the hole frame origin (centre of
            the hole's top face) in world, m, [x, y, z]; for the stage, the
            offset of H from the point ``standoff`` below the part tip at
            q = 0, m (zero centres the hole under the tool mid-travel).
        hole_rpy: for the arm, the orientation of H in W as roll-pitch-yaw,
            rad (zero: the hole axis +z_H is vertical, every preset). A rotated
            frame is seed 002's hanging setup (§4.2.3); the env's policy sees
            and commands in H, so a policy is indifferent to it. The stage
            carries its hole upright: non-zero is refused there.
        standoff: gap between the peg tip and the hole's top face at the
            start, along the hole axis, m.
        stage_kp_linear: stage PD stiffness of x, y, z, N/m.
        stage_kd_linear: stage PD damping of x, y, z, N·s/m.
        stage_kp_angular: stage PD stiffness of rx, ry, rz, N·m/rad.
        stage_kd_angular: stage PD damping of rx, ry, rz, N·m·s/rad.
    """

    kind: str = "stage"
    hole_position: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    hole_rpy: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    standoff: float = 0.2e-3
    stage_kp_linear: float = 2.0e5
    stage_kd_linear: float = 2.0e3
    stage_kp_angular: float = 50.0
    stage_kd_angular: float = 0.5


@dataclass
class PoseErrorConfig:
    """Distribution of the part's initial pose error relative to the hole.

    Attributes:
        distribution: "uniform" (each value is a half width), "normal"
            (each value is a standard deviation) or "ring8" (seed 004 §V: one
            of eight initial inclinations: a tilt of exactly ``tilt`` about
            the horizontal axis at azimuth k·45°, k = 0…7 drawn uniformly;
            position and yaw uniform with half widths ``position_xy`` and
            ``yaw``).
        position_xy: lateral position error, per axis x and y, m.
        tilt: tilt error about x and about y, rad.
        yaw: rotation error about the hole axis, rad.
    """

    distribution: str = "uniform"
    position_xy: float = 0.0
    tilt: float = 0.0
    yaw: float = 0.0


@dataclass
class Scenario:
    """One insertion task: parts, contact, robot, errors, timing and seed.

    Attributes:
        name: preset name or a user label.
        description: one line saying which paper task this models.
        peg: geometry of the inserted part.
        hole: geometry of the receiving part.
        contact: hydroelastic and friction properties.
        robot: robot kind, hole placement and stage gains.
        pose_error: initial pose error distribution.
        controller: controller selection and gains.
        estimation: wrench source, sensor model and observer.
        time_step: plant (SAP) discrete step, s.
        control_period: controller update period, s; an integer multiple of
            ``time_step``.
        duration: default simulated time of one insertion attempt, s.
        insertion_depth: depth of the peg tip below the hole's top face that
            counts as inserted, m.
        seed: seed of every random draw made for this scenario.
        fidelity: "faithful" (the preset as validated) or "train" (the
            preset's cheaper tier, :data:`TRAIN_TIERS`, for training only;
            evaluate on "faithful"). Set it with ``--set fidelity=train``,
            which applies the tier's overrides at that point of the list.
    """

    name: str = DEFAULT_SCENARIO
    description: str = ""
    peg: PegGeometry = field(default_factory=PegGeometry)
    hole: HoleGeometry = field(default_factory=HoleGeometry)
    contact: ContactProperties = field(default_factory=ContactProperties)
    robot: RobotConfig = field(default_factory=RobotConfig)
    pose_error: PoseErrorConfig = field(default_factory=PoseErrorConfig)
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    estimation: EstimationConfig = field(default_factory=EstimationConfig)
    time_step: float = 1e-3
    control_period: float = 1e-3
    duration: float = 2.0
    insertion_depth: float = 2e-3
    seed: int = 0
    fidelity: str = "faithful"

    def validate(self) -> "Scenario":
        """Check every field; raise ValueError naming the field and value.

        Returns:
            self, so that ``make_scenario(...).validate()`` chains.
        """
        _validate_peg(self.peg)
        _validate_hole(self.hole, self.peg)
        _validate_contact(self.contact)
        _validate_robot(self.robot)
        _validate_pose_error(self.pose_error)
        self.controller.validate()
        self.estimation.validate()
        _positive("time_step", self.time_step)
        _positive("control_period", self.control_period)
        _positive("duration", self.duration)
        _positive("insertion_depth", self.insertion_depth)
        ratio = self.control_period / self.time_step
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            raise ValueError(
                f"time_step {self.time_step!r} s must divide control_period "
                f"{self.control_period!r} s an integer number of times"
            )
        if self.insertion_depth > self.hole.depth:
            raise ValueError(
                f"insertion_depth {self.insertion_depth!r} m exceeds hole.depth "
                f"{self.hole.depth!r} m"
            )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        if self.fidelity not in FIDELITY_TIERS:
            raise ValueError(f"fidelity must be one of {FIDELITY_TIERS}, got {self.fidelity!r}")
        return self

    @property
    def steps_per_control(self) -> int:
        """Number of plant steps per controller update."""
        return int(round(self.control_period / self.time_step))


# ---------------------------------------------------------------- validation


#: Upper bounds on the geometry (see _validate_peg / _validate_hole).
MAX_PEG_RADIUS = 0.1  # m
MAX_PEG_LENGTH = 0.5  # m
MAX_PEG_MASS = 5.0  # kg
MAX_DEPTH_OVER_PEG_LENGTH = 10.0
MAX_WIDTH_OVER_EXTENT = 100.0


def _validate_peg(peg: PegGeometry) -> None:
    if peg.shape not in PEG_SHAPES:
        raise ValueError(f"peg.shape must be one of {PEG_SHAPES}, got {peg.shape!r}")
    _positive("peg.radius", peg.radius)
    _positive("peg.length", peg.length)
    _positive("peg.mass", peg.mass)
    _non_negative("peg.chamfer", peg.chamfer)
    if peg.chamfer >= peg.radius:
        raise ValueError(f"peg.chamfer {peg.chamfer!r} m must be < peg.radius {peg.radius!r} m")
    if peg.chamfer >= peg.length:
        raise ValueError(f"peg.chamfer {peg.chamfer!r} m must be < peg.length {peg.length!r} m")
    if isinstance(peg.num_pins, bool) or not isinstance(peg.num_pins, int) or peg.num_pins < 1:
        raise ValueError(f"peg.num_pins must be an integer >= 1, got {peg.num_pins!r}")
    if peg.num_pins > 1:
        _positive("peg.pitch", peg.pitch)
    check_pin_offsets(peg, "peg")
    # The robots reach a few hundred mm and carry a few kg: parts beyond these
    # limits are typos (a unit slip), not insertion tasks.
    _at_most("peg.radius", peg.radius, MAX_PEG_RADIUS, "m")
    _at_most("peg.length", peg.length, MAX_PEG_LENGTH, "m")
    _at_most("peg.mass", peg.mass, MAX_PEG_MASS, "kg")


def _validate_hole(hole: HoleGeometry, peg: PegGeometry) -> None:
    if hole.style not in HOLE_STYLES:
        raise ValueError(f"hole.style must be one of {HOLE_STYLES}, got {hole.style!r}")
    _finite("hole.clearance", hole.clearance)
    if not isinstance(hole.top_face_rings, bool):
        raise TypeError(f"hole.top_face_rings must be a bool, got {hole.top_face_rings!r}")
    if hole.clearance <= 0 and not hole.interference:
        raise ValueError(
            f"hole.clearance must be > 0 unless hole.interference is true, got {hole.clearance!r} m"
        )
    if hole.clearance <= -peg.radius:
        raise ValueError(f"hole.clearance {hole.clearance!r} m removes the whole hole")
    _positive("hole.depth", hole.depth)
    _non_negative("hole.chamfer", hole.chamfer)
    _positive("hole.outer_half_width", hole.outer_half_width)
    _at_most("hole.clearance", hole.clearance, peg.radius, "m (peg.radius)")
    _at_most("hole.depth", hole.depth, MAX_DEPTH_OVER_PEG_LENGTH * peg.length,
             f"m ({MAX_DEPTH_OVER_PEG_LENGTH:g} x peg.length)")
    _at_most("hole.chamfer", hole.chamfer, peg.radius, "m (peg.radius)")
    if isinstance(hole.num_sides, bool) or not isinstance(hole.num_sides, int):
        raise ValueError(f"hole.num_sides must be an integer, got {hole.num_sides!r}")
    if hole.num_sides < 8:
        raise ValueError(f"hole.num_sides must be >= 8, got {hole.num_sides!r}")
    if hole.chamfer >= hole.depth:
        raise ValueError(f"hole.chamfer {hole.chamfer!r} m must be < hole.depth {hole.depth!r} m")
    hole_radius = peg.radius + hole.clearance
    mouth = hole_radius + hole.chamfer
    if peg.num_pins > 1 and peg.pitch <= 2.0 * mouth:
        raise ValueError(
            f"peg.pitch {peg.pitch!r} m makes neighbouring holes overlap: it must exceed "
            f"2·(radius + clearance + hole chamfer) = {2.0 * mouth!r} m"
        )
    half_extent = mouth + 0.5 * (peg.num_pins - 1) * peg.pitch
    _at_most("hole.outer_half_width", hole.outer_half_width,
             MAX_WIDTH_OVER_EXTENT * half_extent,
             f"m ({MAX_WIDTH_OVER_EXTENT:g} x the hole pattern's half extent)")
    if hole.outer_half_width <= half_extent * (math.sqrt(2.0) if peg.shape == "square" else 1):
        raise ValueError(
            f"hole.outer_half_width {hole.outer_half_width!r} m leaves no material around "
            f"the hole pattern (half extent {half_extent!r} m)"
        )


def _validate_contact(contact: ContactProperties) -> None:
    _positive("contact.peg_hydroelastic_modulus", contact.peg_hydroelastic_modulus)
    _non_negative("contact.hunt_crossley_dissipation", contact.hunt_crossley_dissipation)
    _non_negative("contact.mu_static", contact.mu_static)
    _non_negative("contact.mu_dynamic", contact.mu_dynamic)
    if contact.mu_dynamic > contact.mu_static:
        raise ValueError(
            f"contact.mu_dynamic {contact.mu_dynamic!r} must be <= contact.mu_static "
            f"{contact.mu_static!r}"
        )
    _positive("contact.peg_resolution_hint", contact.peg_resolution_hint)
    _non_negative("contact.hydroelastic_margin", contact.hydroelastic_margin)
    _non_negative("contact.relaxation_time", contact.relaxation_time)
    if contact.model not in CONTACT_MODELS:
        raise ValueError(f"contact.model must be one of {CONTACT_MODELS}, got {contact.model!r}")
    if contact.approximation not in CONTACT_APPROXIMATIONS:
        raise ValueError(
            f"contact.approximation must be one of {CONTACT_APPROXIMATIONS}, "
            f"got {contact.approximation!r}"
        )


def _validate_robot(robot: RobotConfig) -> None:
    if robot.kind not in ROBOT_KINDS:
        raise ValueError(f"robot.kind must be one of {ROBOT_KINDS}, got {robot.kind!r}")
    if len(robot.hole_position) != 3:
        raise ValueError(
            f"robot.hole_position must have 3 entries [x, y, z], got {robot.hole_position!r}"
        )
    for i, value in enumerate(robot.hole_position):
        _finite(f"robot.hole_position[{i}]", value)
    if len(robot.hole_rpy) != 3:
        raise ValueError(
            f"robot.hole_rpy must have 3 entries [roll, pitch, yaw], rad, got {robot.hole_rpy!r}"
        )
    for i, value in enumerate(robot.hole_rpy):
        _finite(f"robot.hole_rpy[{i}]", value)
    if robot.kind == "stage" and any(robot.hole_rpy):
        raise ValueError(
            f"robot.hole_rpy must be [0, 0, 0] for the stage (its hole is upright), "
            f"got {robot.hole_rpy!r}"
        )
    _non_negative("robot.standoff", robot.standoff)
    for name in ("stage_kp_linear", "stage_kd_linear", "stage_kp_angular", "stage_kd_angular"):
        _positive(f"robot.{name}", getattr(robot, name))


def _validate_pose_error(error: PoseErrorConfig) -> None:
    if error.distribution not in POSE_ERROR_DISTRIBUTIONS:
        raise ValueError(
            f"pose_error.distribution must be one of {POSE_ERROR_DISTRIBUTIONS}, "
            f"got {error.distribution!r}"
        )
    _non_negative("pose_error.position_xy", error.position_xy)
    _non_negative("pose_error.tilt", error.tilt)
    _non_negative("pose_error.yaw", error.yaw)
    if error.tilt >= math.pi / 4:
        raise ValueError(f"pose_error.tilt must be < pi/4 rad, got {error.tilt!r}")


# ---------------------------------------------------------------- pose error


@dataclass(frozen=True)
class InitialPoseError:
    """One draw of the part's initial pose error relative to the hole frame H.

    Attributes:
        p_xy: lateral offset of the peg axis from the hole axis in H, m, (2,).
        tilt_xy: tilt about H's x and y axes, rad, (2,).
        yaw: rotation about the hole axis, rad.
    """

    p_xy: tuple[float, float] = (0.0, 0.0)
    tilt_xy: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0


def sample_initial_pose_error(
    config: PoseErrorConfig, rng: np.random.Generator
) -> InitialPoseError:
    """Draw an initial pose error from ``config`` with the caller's generator.

    Args:
        config: the distribution.
        rng: a seeded numpy generator; five values are drawn in a fixed order
            (x, y, tilt x, tilt y, yaw) whatever the distribution.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    scales = np.array(
        [config.position_xy, config.position_xy, config.tilt, config.tilt, config.yaw]
    )
    if config.distribution == "uniform":
        draw = rng.uniform(-1.0, 1.0, size=5) * scales
    elif config.distribution == "ring8":
        unit = rng.uniform(-1.0, 1.0, size=5)
        draw = unit * scales
        k = min(7, math.floor(4.0 * (unit[2] + 1.0)))  # which of the eight inclinations
        draw[2:4] = config.tilt * math.cos(k * math.pi / 4), config.tilt * math.sin(k * math.pi / 4)
    else:
        draw = rng.standard_normal(5) * scales
    return InitialPoseError(
        p_xy=(float(draw[0]), float(draw[1])),
        tilt_xy=(float(draw[2]), float(draw[3])),
        yaw=float(draw[4]),
    )


# ---------------------------------------------------------------- presets


def _micro_peg() -> Scenario:
    # Seed 000, Table I: Ø5.990 mm plastic peg, 4 mm high; the paper's
    # clearance is diametral (peg 2 and peg 3 into hole 2 give 10 and 8 µm for
    # Ø5.990 and Ø5.992), so 10 µm there is 5 µm radial here. Alignment leaves
    # ≤ 50 µm and ≤ 1°. Chamfers of 0.1 mm are typical of turned plastic parts.
    return Scenario(
        name="micro_peg",
        description="seed 000: round plastic peg Ø5.990 mm into Ø6.000 mm hole on a 6-axis stage",
        peg=PegGeometry(shape="round", radius=2.995e-3, length=4e-3, chamfer=0.1e-3, mass=2e-3),
        hole=HoleGeometry(
            style="plate", clearance=5e-6, depth=3e-3, chamfer=0.1e-3, outer_half_width=6e-3
        ),
        # 0.2 mm edges put the peg's facet error at 1.6 µm, a third of the
        # clearance; the 0.5 mm default (10 µm) would be wider than the gap.
        # Measured (BENCHMARKS.md): 5 GPa and a 2 µm margin cut the probe's
        # penetration from 8.9 to 3.7 µm and travel from 2.09× to 1.17× the
        # clearance; a 4 µm margin jams the 1°-tilted seeded start.
        contact=ContactProperties(
            peg_resolution_hint=0.2e-3, peg_hydroelastic_modulus=5e9, hydroelastic_margin=2e-6
        ),
        robot=RobotConfig(kind="stage", standoff=0.2e-3),
        pose_error=PoseErrorConfig(distribution="uniform", position_xy=50e-6, tilt=math.radians(1)),
        # Issue 14 (BENCHMARKS.md, "Speed: per-preset steps"): any plant step above
        # 1 ms deepens the probe's penetration (3.78 µm at 1 ms, 3.85 at 2 ms, 3.91 at
        # 3 ms; "convex" 4.09–4.18 at 2–4 ms), so the plant keeps 1 ms and only the
        # strategy/controller runs slower: 2 ms, the stage admittance's bound
        # (d·h/M = 0.32 ≤ 0.5; at 5 ms 0.8 is refused).
        time_step=1e-3,
        control_period=2e-3,
        duration=3.0,
        insertion_depth=2e-3,
    )


def _pin_header() -> Scenario:
    # Seed 001: 4 pins Ø0.88 mm into Ø0.90 mm PCB holes (10 µm radial), 2.54 mm
    # pitch, 1.6 mm PCB. Header pins carry a pointed tip; 0.1 mm chamfer here.
    return Scenario(
        name="pin_header",
        description="seed 001: 4-pin header (Ø0.88 mm pins) into a PCB with Ø0.90 mm holes",
        peg=PegGeometry(
            shape="round",
            radius=0.44e-3,
            length=3e-3,
            chamfer=0.1e-3,
            mass=1e-3,
            num_pins=4,
            pitch=2.54e-3,
        ),
        hole=HoleGeometry(
            style="pcb",
            clearance=10e-6,
            depth=1.6e-3,
            chamfer=0.05e-3,
            outer_half_width=6e-3,
            num_sides=48,
        ),
        # The 0.5 GPa default contact is kept here: 5 GPa with a 4 µm margin cut
        # travel to 1.03× and penetration to 0 (BENCHMARKS.md) but made the four
        # rigidly held pins bind (radial forces of 1–6 N instead of
        # ~20 mN), which the recorded demonstrations and GMR results predate.
        contact=ContactProperties(peg_resolution_hint=0.1e-3),
        robot=RobotConfig(kind="stage", standoff=0.2e-3),
        pose_error=PoseErrorConfig(
            distribution="uniform", position_xy=30e-6, tilt=math.radians(0.5)
        ),
        # Issue 14 (BENCHMARKS.md): the stage's implicit PD and SAP keep the
        # fidelity figures up to 10 ms (penetration 5.59–5.67 µm vs 5.69 at 1 ms,
        # travel 1.64–1.65× vs 1.66×), but the env's stage admittance (seed 001's
        # base) refuses control periods above ~3 ms (d·h/M = 160/s·h ≤ 0.5): 2 ms.
        time_step=2e-3,
        control_period=2e-3,
        duration=1.5,
        insertion_depth=1.0e-3,
    )


def _triode() -> Scenario:
    # Seed 001's second task: a 3-pin triode at 2.54 mm pitch.
    scenario = _pin_header()
    scenario.name = "triode"
    scenario.description = "seed 001: 3-pin triode (2.54 mm pitch) into a PCB"
    scenario.peg.num_pins = 3
    return scenario


def _frame_insert() -> Scenario:
    # Seed 002: object into a frame with 3 mm tolerance (1.5 mm per side); the
    # goal noise σ = 15 mm belongs to the environment, not to the part pose.
    return Scenario(
        name="frame_insert",
        description="seed 002: square object into a frame, 3 mm tolerance, 7-DOF arm",
        peg=PegGeometry(shape="square", radius=10e-3, length=60e-3, chamfer=1e-3, mass=0.1),
        hole=HoleGeometry(
            style="frame", clearance=1.5e-3, depth=15e-3, chamfer=1e-3, outer_half_width=25e-3
        ),
        contact=ContactProperties(peg_resolution_hint=5e-3, peg_hydroelastic_modulus=1e8),
        robot=RobotConfig(kind="arm", hole_position=[0.5, 0.0, 0.1], standoff=5e-3),
        pose_error=PoseErrorConfig(
            distribution="uniform", position_xy=0.5e-3, tilt=math.radians(1)
        ),
        # Issue 14: 5 ms keeps the torque law's margins (ω·h 0.10, d·h/I 0.21;
        # 10 ms: 0.20, 0.41) and the fidelity figures (BENCHMARKS.md).
        time_step=5e-3,
        control_period=5e-3,
        duration=3.0,
        insertion_depth=10e-3,
    )


def _peg_skill() -> Scenario:
    # Seed 003: Ø39 mm peg into a Ø40 mm hole (0.5 mm radial); success at 20 mm.
    return Scenario(
        name="peg_skill",
        description="seed 003: Ø39 mm peg into a Ø40 mm hole with a 7-DOF arm",
        peg=PegGeometry(shape="round", radius=19.5e-3, length=60e-3, chamfer=1e-3, mass=0.2),
        hole=HoleGeometry(
            style="plate", clearance=0.5e-3, depth=25e-3, chamfer=1e-3, outer_half_width=40e-3
        ),
        contact=ContactProperties(peg_resolution_hint=4e-3, peg_hydroelastic_modulus=1e8),
        robot=RobotConfig(kind="arm", hole_position=[0.5, 0.0, 0.1], standoff=5e-3),
        pose_error=PoseErrorConfig(
            distribution="uniform", position_xy=0.3e-3, tilt=math.radians(1)
        ),
        # Issue 14: 5 ms keeps the torque law's margins (ω·h 0.10, d·h/I 0.21;
        # 10 ms: 0.20, 0.41) and the fidelity figures (BENCHMARKS.md).
        time_step=5e-3,
        control_period=5e-3,
        duration=5.0,
        insertion_depth=20e-3,
    )


def _shaft_bearing() -> Scenario:
    # Seed 004: eBike motor shaft into a ball bearing's bore; a tight fit with
    # friction that needs > 10 N of push. Ø12 mm shaft, 20 µm radial clearance.
    return Scenario(
        name="shaft_bearing",
        description="seed 004: motor shaft into a ball-bearing bore with a 7-DOF arm",
        peg=PegGeometry(shape="round", radius=6e-3, length=50e-3, chamfer=0.5e-3, mass=0.15),
        hole=HoleGeometry(
            style="bearing", clearance=20e-6, depth=8e-3, chamfer=0.3e-3, outer_half_width=14e-3
        ),
        # Issue 14 (BENCHMARKS.md, "shaft_bearing: a stiffer shaft at 2 ms"): the
        # micro_peg recipe (5 GPa hydroelastic modulus, 2 µm margin) penetrates 4.2 µm
        # (21 % of the clearance; 0.5 GPa at 1 ms: 7.8 µm, 39 %) at a 2 ms step with
        # travel 1.05× and 2.4× the CPU RTF; at 3 ms 12 µm, at 5 ms 17 µm.
        contact=ContactProperties(
            mu_static=0.4, mu_dynamic=0.4, peg_resolution_hint=0.6e-3,
            # Issue 24: under SAP's linear damping the 5 GPa shaft (2 µm margin)
            # rocks in the bore at the Nyquist rate of the 2 ms step, which no
            # observer follows (EKF insertion RMS 1.03 N, limit 0.92 N, seed 0).
            # SAP's Hunt–Crossley variant ("lagged") removes the rocking. With it
            # the 2 µm margin lets the shaft penetrate 198 % of the clearance, so
            # there is none and the shaft is stiffer: 10 GPa gives 47 % (5 GPa
            # 62 %; 20 GPa lifts the hybrid's preloaded press off the face), and
            # 100 s/m stops a 0.1 m/s touchdown bouncing (5 s/m bounces for 0.5 s;
            # 50 s/m leaves a 0.09 N limit cycle in the hybrid's press); EKF 0.74 N
            # against 0.85 N (BENCHMARKS.md, issue 24).
            peg_hydroelastic_modulus=1e10, hydroelastic_margin=0.0, approximation="lagged",
            hunt_crossley_dissipation=100.0,
        ),
        robot=RobotConfig(kind="arm", hole_position=[0.5, 0.0, 0.1], standoff=2e-3),
        pose_error=PoseErrorConfig(
            distribution="uniform", position_xy=0.1e-3, tilt=math.radians(1)
        ),
        time_step=2e-3,
        control_period=2e-3,
        duration=3.0,
        insertion_depth=6e-3,
    )


def _round_peg_20um() -> Scenario:
    # The simulation benchmark's reference scene: 5 mm radius, 20 µm radial.
    return Scenario(
        name="round_peg_20um",
        description="benchmark: Ø10 mm round peg, 20 µm radial clearance, 6-axis stage",
        peg=PegGeometry(shape="round", radius=5e-3, length=10e-3, chamfer=0.2e-3, mass=5e-3),
        hole=HoleGeometry(
            style="plate", clearance=20e-6, depth=5e-3, chamfer=0.2e-3, outer_half_width=10e-3
        ),
        # Measured (BENCHMARKS.md, sweep): a stiff peg (5 GPa) with a 10 µm
        # hydroelastic margin keeps penetration at 0 and travel at 1.02 ×
        # clearance; the 0.5 GPa default penetrated 13 µm.
        # Issue 14: one compliant convex piece at a 5 ms step keeps penetration at
        # 0.46 µm (2.3 %) and travel at 0.98×; 8 ms penetrates 6.1 µm (31 %), 6 ms
        # stops the probe at 0.80× (BENCHMARKS.md).
        contact=ContactProperties(
            peg_hydroelastic_modulus=5e9, hydroelastic_margin=1e-5, model="convex"
        ),
        robot=RobotConfig(kind="stage", standoff=0.2e-3),
        pose_error=PoseErrorConfig(
            distribution="uniform", position_xy=50e-6, tilt=math.radians(0.5)
        ),
        time_step=5e-3,
        control_period=5e-3,
        duration=1.5,
        insertion_depth=3e-3,
        # Issue 24: at 5 ms the admittance's contact loop needs D = 3000 N·s/m for
        # PM >= 45° over k/10..10 k (1300, the 2 ms default, gives PM 23° at 10 k).
        controller=ControllerConfig(admittance=AdmittanceGains(damping=[3e3] * 3 + [0.1] * 3)),
    )


PRESETS: dict[str, Callable[[], Scenario]] = {
    "micro_peg": _micro_peg,
    "pin_header": _pin_header,
    "triode": _triode,
    "frame_insert": _frame_insert,
    "peg_skill": _peg_skill,
    "shaft_bearing": _shaft_bearing,
    "round_peg_20um": _round_peg_20um,
}


def preset_names() -> list[str]:
    """Names accepted by :func:`make_scenario`."""
    return list(PRESETS)


def make_scenario(name: str = DEFAULT_SCENARIO, *, seed: int | None = None) -> Scenario:
    """Return a fresh, validated copy of the preset ``name``.

    Raises:
        ValueError: the preset is unknown.
    """
    if name not in PRESETS:
        raise ValueError(f"unknown scenario preset {name!r}; choose one of {preset_names()}")
    scenario = PRESETS[name]()
    if seed is not None:
        scenario.seed = seed
    return scenario.validate()


# ---------------------------------------------------------------- YAML


def scenario_to_yaml(scenario: Scenario) -> str:
    """Serialise ``scenario`` to YAML text (every field written)."""
    from pydrake.common.yaml import yaml_dump_typed

    return yaml_dump_typed(scenario)


def scenario_from_yaml(text: str, *, defaults: Scenario | None = None) -> Scenario:
    """Parse YAML text over ``defaults`` (a preset, or ``Scenario()``).

    A top-level ``preset: NAME`` key is not supported; pass the preset as
    ``defaults`` instead. Unknown keys raise ValueError naming them.
    """
    import yaml
    from pydrake.common.yaml import yaml_load_typed

    if not text.strip():
        raise ValueError("scenario YAML is empty (give at least one field)")
    base = copy.deepcopy(defaults) if defaults is not None else Scenario()
    try:
        scenario = yaml_load_typed(schema=Scenario, data=text, defaults=base)
    except RuntimeError as err:  # pydrake reports unknown keys as RuntimeError
        raise ValueError(f"scenario YAML: {err}") from None
    except yaml.YAMLError as err:  # malformed YAML: say where
        where = getattr(err, "problem_mark", None)
        at = f" at line {where.line + 1}, column {where.column + 1}" if where else ""
        problem = getattr(err, "problem", None) or err
        raise ValueError(f"scenario YAML is malformed{at}: {problem}") from None
    except AssertionError as err:  # pydrake asserts that a group's value is a mapping
        raise ValueError(f"scenario YAML: a group needs a mapping of fields, got {err}") from None
    return scenario.validate()


def load_scenario(path: str | Path, *, defaults: Scenario | None = None) -> Scenario:
    """Read a scenario YAML file; errors name the file."""
    path = Path(path)
    if not path.is_file():
        what = "is not a file" if path.exists() else "does not exist"
        raise ValueError(f"scenario file {str(path)!r} {what}")
    try:
        return scenario_from_yaml(path.read_text(), defaults=defaults)
    except (ValueError, TypeError) as err:
        raise ValueError(f"{path}: {err}") from None


def save_scenario(scenario: Scenario, path: str | Path) -> None:
    """Write ``scenario`` as YAML atomically (temp file, then rename)."""
    write_text_atomically(path, scenario_to_yaml(scenario))


FIDELITY_TIERS = ("faithful", "train")
#: Each preset's cheaper "train" tier as ``--set`` assignments, with what was measured
#: (BENCHMARKS.md, "Speed under the fidelity contract"). Train on it, evaluate faithfully.
TRAIN_TIERS: dict[str, list[str]] = {
    # 3.5x CPU RTF; penetration 47 % (faithful 75 %), travel 1.06x; the stage strategy
    # inserts 26/30 seeded starts (faithful 30/30): the stiffer peg jams more often.
    "micro_peg": [
        "time_step=2e-3",
        "contact.peg_hydroelastic_modulus=5e10",
        "contact.model=convex",
    ],
    # Coarser pins and bores: 2.4x CPU on two four-pin demonstrator episodes, but alone they
    # halve the peak radial force (10-16 mN against 26-43) and a NAF trained there lost 30
    # points on the faithful header under s001's 30 mN stop. The pins' modulus 2e9 Pa
    # (faithful 5e8) gives the force back: NAF trained here, 20 evaluation seeds, 12/20 here
    # and 11/20 faithful (drop 5 points), peak radial force 33.7 vs 35.2 mN (BENCHMARKS.md,
    # "pin_header train tier ...", 2026-12-24).
    "pin_header": [
        "contact.peg_resolution_hint=2e-4",
        "hole.num_sides=24",
        "contact.peg_hydroelastic_modulus=2e9",
    ],
    # bench sim: 2.7x CPU RTF (0.511 -> 1.375, 2026-12-24), penetration 70 % of the 20 um
    # clearance (faithful 47 %), travel 1.14x (1.27x), inserted from the seeded start and at
    # zero pose error; the hybrid loop at 4 ms: PM 116 deg, GM 6.35 dB, stable over k/10..10k.
    "shaft_bearing": [
        "time_step=4e-3",
        "control_period=4e-3",
        "contact.peg_resolution_hint=1.2e-3",
        "hole.num_sides=32",
    ],
}


def _train_tier(scenario: Scenario) -> list[str]:
    if scenario.name not in TRAIN_TIERS:
        raise ValueError(
            f"fidelity=train: preset {scenario.name!r} has no train tier; "
            f"presets with one: {sorted(TRAIN_TIERS)}"
        )
    return list(TRAIN_TIERS[scenario.name])


def apply_overrides(scenario: Scenario, assignments: Sequence[str]) -> Scenario:
    """Return a copy of ``scenario`` with ``dotted.key=value`` assignments applied.

    Values are parsed as YAML scalars or flow sequences (``robot.hole_position=[0.5,0,0.1]``)
    and type-checked against the field's current type.

    Raises:
        ValueError: malformed assignment, unknown key or bad value (named).
    """
    import yaml

    result = copy.deepcopy(scenario)
    pending = list(assignments)
    while pending:
        assignment = pending.pop(0)
        key, sep, raw = assignment.partition("=")
        if not sep or not key:
            raise ValueError(f"--set expects dotted.key=value, got {assignment!r}")
        if key.strip() == "fidelity" and raw.strip() == "train" and result.fidelity != "train":
            pending[:0] = _train_tier(result)  # the tier's fields, at this point of the list
            result.fidelity = "train"
            continue
        if key.strip() == "fidelity" and raw.strip() == "faithful" and result.fidelity == "train":
            raise ValueError(
                "fidelity=faithful cannot undo a train tier already applied; start from the preset"
            )
        *parents, leaf = key.strip().split(".")
        target = result
        for part in parents:
            if not dataclasses.is_dataclass(target) or not hasattr(target, part):
                raise ValueError(f"unknown scenario key {key!r}")
            target = getattr(target, part)
        if not dataclasses.is_dataclass(target) or leaf not in {
            f.name for f in dataclasses.fields(target)
        }:
            raise ValueError(f"unknown scenario key {key!r}")
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ValueError(f"cannot parse value {raw!r} for {key!r}") from None
        if isinstance(value, str):
            value = _maybe_float(value)
        setattr(target, leaf, _coerce(key, getattr(target, leaf), value))
    return result.validate()


def _maybe_float(text: str) -> object:
    # YAML 1.1 reads "2e-5" as a string; numbers without a dot are still numbers here.
    try:
        return float(text)
    except ValueError:
        return text


def _coerce(key: str, current: object, value: object) -> object:
    if dataclasses.is_dataclass(current):
        raise ValueError(f"{key!r} is a group; set one of its fields instead")
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{key} expects true/false, got {value!r}")
        return value
    if isinstance(current, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{key} expects an integer, got {value!r}")
        return value
    if isinstance(current, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{key} expects a number, got {value!r}")
        return float(value)
    if isinstance(current, str):
        if not isinstance(value, str):
            raise ValueError(f"{key} expects a string, got {value!r}")
        return value
    if isinstance(current, list):
        if isinstance(value, list):  # YAML 1.1 reads 4e-6 (no dot) as a string
            value = [_maybe_float(v) if isinstance(v, str) else v for v in value]
        if not isinstance(value, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
        ):
            raise ValueError(f"{key} expects a list of numbers, got {value!r}")
        return [float(v) for v in value]
    raise ValueError(f"{key} cannot be set from the command line")
