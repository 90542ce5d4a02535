"""Skills of seed 003 §III-A: approach, slide, pivot, push; monitors; a sequencer.

A skill turns an observation into a desired pose of E (for an impedance or
hybrid controller) and checks its monitors. Readings of the paper:

- approach: straight down along −z_W at ``approach_speed`` until the contact
  force along the peg axis reaches ``contact_force`` ("done").
- slide: the tip moves in the xy plane at ``slide_speed`` along the direction
  from the measured tip to the ideal hole position, rotated by ω about +z_W
  (seed 003 eq 6). The peg is tilted by ``slide_tilt`` from upright so that
  its top leans into the sliding direction (its leading rim is then the
  lowest point, the contact the paper reduces "from 3D to 2D"); the tilt is
  ramped in smoothly over ``slide_tilt_time`` (a step of 15° gave a 57 N
  contact spike on the Ø39 mm peg). The paper's force regulation ("a
  constant contact force on the reached surface", "the PD controller's k
  factor and reference force F_e,Z ... along the peg's longitudinal axis")
  is read as a force-to-velocity law on the z reference,
  ż_ref = k (F_axial − F_ref), k in m/(N·s) (range 1e-4…1e-3): pressing less
  than F_ref lowers the reference, pressing more raises it; under an
  impedance controller this is an integral force loop. Transition ("found")
  when the tip is within ``found_radius`` of the true hole centre in xy and
  dipped ``found_depth`` below the top face.
- pivot: rotate about x_E and/or y_E by ``pivot_angle`` at ``pivot_speed``,
  holding the tip position ("done" at the angle).
- push: move along −z_E at ``push_speed``; "success" at ``success_depth``.

Every skill stops on a timeout (3.5 s) or when |F| exceeds
``force_threshold`` ("force_limit"). Skill state (start time, start pose, the
slide's z reference) lives in the skill object for the duration of one run;
the sequencer creates fresh skills from parameters, so runs do not interact.

Continuity: a skill starts its reference from the pose commanded last (the
previous skill's final reference, passed to :meth:`Skill.start`), not from
the measured pose, so the force an impedance controller holds (the
reference sits below the surface by F/K) carries over from one skill to the
next instead of dropping to zero. Observations are copied on start: a pose
evaluated from a Drake output port may alias the port's cache.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

from precise_insert.configs.controllers import SkillConfig

OUTCOMES = ("running", "done", "found", "success", "timeout", "force_limit")


@dataclass
class SkillObservation:
    """What a skill sees each control step.

    Attributes:
        t: time, s.
        X_WE: measured pose of the part frame E (origin at the peg tip).
        F_E_W: (6,) contact spatial force on E at Eo in W, Drake order, N·m / N.
        p_WH: (3,) true hole frame origin (top-face centre) in W, m (monitors only).
        p_WH_ideal: (3,) ideal (nominal) hole position in W, m (skills' input).
        X_WE_true: true pose of E, for the success monitors only ("found",
            push "success": physical outcomes judged against the true hole);
            None = ``X_WE``. Differs from ``X_WE`` when the robot's measured
            pose carries a positioning error (Skill-v0's joint noise): the
            skills' references and directions use ``X_WE``, what the robot
            believes.
    """

    t: float
    X_WE: RigidTransform
    F_E_W: np.ndarray
    p_WH: np.ndarray
    p_WH_ideal: np.ndarray
    X_WE_true: RigidTransform | None = None


def true_pose(obs: SkillObservation) -> RigidTransform:
    """``obs.X_WE_true``, or ``obs.X_WE`` when the observation has no separate true pose."""
    return obs.X_WE if obs.X_WE_true is None else obs.X_WE_true


def axial_contact_force(obs: SkillObservation) -> float:
    """Contact force pushing the peg back along +z_E, N (positive when pressing)."""
    return float(obs.X_WE.rotation().matrix()[:, 2] @ obs.F_E_W[3:])


def hole_found(obs: SkillObservation, cfg: SkillConfig) -> bool:
    """Seed 003 transition: within ``found_radius`` in xy and ``found_depth`` deep.

    Judged on the true pose (:func:`true_pose`) against the true hole.
    """
    d = true_pose(obs).translation() - obs.p_WH
    return bool(np.hypot(d[0], d[1]) <= cfg.found_radius and -d[2] >= cfg.found_depth)


class Skill:
    """Base skill: start, reference, monitors.

    Args:
        name: skill name.
        config: SkillConfig (validated).
    """

    def __init__(self, name: str, config: SkillConfig) -> None:
        if not isinstance(config, SkillConfig):
            raise TypeError(f"config must be a SkillConfig, got {type(config).__name__}")
        self.name = name
        self.cfg = config.validate()
        self.t0 = 0.0
        self.X_start = RigidTransform()
        self.X_ref0 = RigidTransform()

    def start(self, obs: SkillObservation, X_commanded: RigidTransform | None = None) -> None:
        """Remember the start time, the measured start pose and the reference's start.

        Args:
            obs: observation at the start.
            X_commanded: pose of E commanded last (the previous skill's final
                reference); None = the measured pose.
        """
        self.t0 = obs.t
        self.X_start = RigidTransform(obs.X_WE)  # a copy: never alias a port's cache
        self.X_ref0 = RigidTransform(self.X_start if X_commanded is None else X_commanded)

    def reference(self, obs: SkillObservation) -> RigidTransform:  # pragma: no cover
        """Desired pose of E in W at this observation."""
        raise NotImplementedError

    def goal_reached(self, obs: SkillObservation) -> str | None:
        """Skill-specific terminal outcome or None."""
        return None

    def monitor(self, obs: SkillObservation) -> str:
        """Outcome after this observation (one of :data:`OUTCOMES`)."""
        if np.linalg.norm(obs.F_E_W[3:]) > self.cfg.force_threshold:
            return "force_limit"
        reached = self.goal_reached(obs)
        if reached is not None:
            return reached
        if obs.t - self.t0 >= self.cfg.timeout:
            return "timeout"
        return "running"


class Approach(Skill):
    """Move down along −z_W until the axial contact force reaches ``contact_force``."""

    def __init__(self, config: SkillConfig) -> None:
        super().__init__("approach", config)

    def reference(self, obs):
        dz = self.cfg.approach_speed * (obs.t - self.t0)
        return RigidTransform(self.X_ref0.rotation(), self.X_ref0.translation() - [0, 0, dz])

    def goal_reached(self, obs):
        return "done" if axial_contact_force(obs) >= self.cfg.contact_force else None


def upright(R_WE: RotationMatrix) -> RotationMatrix:
    """R_WE rotated by the smallest rotation that brings its z axis onto +z_W."""
    z = R_WE.matrix()[:, 2]
    axis = np.cross(z, [0.0, 0.0, 1.0])
    norm = float(np.linalg.norm(axis))
    angle = math.atan2(norm, float(z[2]))
    if norm < 1e-12:
        return R_WE if z[2] > 0 else RotationMatrix(AngleAxis(math.pi, [1.0, 0.0, 0.0])) @ R_WE
    return RotationMatrix(AngleAxis(angle, axis / norm)) @ R_WE


def smoothstep(s: float) -> float:
    """3s² − 2s³ on [0, 1] (zero slope at both ends), clamped outside."""
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


class Slide(Skill):
    """Slide along the surface at angle ω to the ideal hole direction, under a force law."""

    def __init__(self, config: SkillConfig) -> None:
        super().__init__("slide", config)
        self._z_ref = 0.0
        self._t_last = 0.0
        self.direction = np.array([1.0, 0.0, 0.0])
        self._R_from = RotationMatrix()
        self._R_to = RotationMatrix()
        self._ramp_axis = np.array([1.0, 0.0, 0.0])
        self._ramp_angle = 0.0

    def start(self, obs, X_commanded=None):
        super().start(obs, X_commanded)
        p_tip = self.X_start.translation()
        self._z_ref, self._t_last = self.X_ref0.translation()[2], obs.t
        to_hole = obs.p_WH_ideal[:2] - p_tip[:2]
        base = math.atan2(to_hole[1], to_hole[0]) if np.linalg.norm(to_hole) > 1e-12 else 0.0
        ang = base + self.cfg.slide_angle
        self.direction = np.array([math.cos(ang), math.sin(ang), 0.0])
        self._R_from = self.X_ref0.rotation()
        self._R_to = self.tilt() @ upright(self._R_from)
        aa = (self._R_from.inverse() @ self._R_to).ToAngleAxis()
        self._ramp_axis, self._ramp_angle = np.array(aa.axis()), float(aa.angle())

    def tilt(self) -> RotationMatrix:
        """Rotation tilting +z toward the sliding direction by ``slide_tilt``."""
        axis = np.cross([0.0, 0.0, 1.0], self.direction)
        return RotationMatrix(AngleAxis(self.cfg.slide_tilt, axis / np.linalg.norm(axis)))

    def orientation(self, t: float) -> RotationMatrix:
        """Commanded R_WE at time t: start orientation → tilted upright, smoothly ramped."""
        T = self.cfg.slide_tilt_time
        s = 1.0 if T <= 0 else smoothstep((t - self.t0) / T)
        if s >= 1.0:
            return self._R_to
        return self._R_from @ RotationMatrix(AngleAxis(s * self._ramp_angle, self._ramp_axis))

    def reference(self, obs):
        dt = obs.t - self._t_last
        self._t_last = obs.t
        self._z_ref += self.cfg.pd_factor * (axial_contact_force(obs) - self.cfg.contact_force) * dt
        # Anchored on the pose commanded last, not the measured one: with joint noise the
        # measured start is one noisy sample, and a reference that jumps to it by ~2 cm
        # lifts the peg off the surface (seed 003 commands velocities, which never jump).
        p = self.X_ref0.translation() + self.cfg.slide_speed * (obs.t - self.t0) * self.direction
        return RigidTransform(self.orientation(obs.t), [p[0], p[1], self._z_ref])

    def goal_reached(self, obs):
        return "found" if hole_found(obs, self.cfg) else None


class Pivot(Skill):
    """Rotate about x_E and/or y_E (``axes`` weights) by ``pivot_angle`` at ``pivot_speed``."""

    def __init__(self, config: SkillConfig, axes=(1.0, 0.0)) -> None:
        super().__init__("pivot", config)
        a = np.array([axes[0], axes[1], 0.0], dtype=float)
        if not np.linalg.norm(a) > 0:
            raise ValueError(f"pivot axes must not be zero, got {axes!r}")
        self.axis_E = a / np.linalg.norm(a)

    def angle(self, t: float) -> float:
        """Pivot angle reached at time t, rad."""
        sign = math.copysign(1.0, self.cfg.pivot_angle)
        return sign * min(abs(self.cfg.pivot_angle), self.cfg.pivot_speed * (t - self.t0))

    def reference(self, obs):
        R = self.X_ref0.rotation() @ RotationMatrix(AngleAxis(self.angle(obs.t), self.axis_E))
        return RigidTransform(R, self.X_ref0.translation())

    def goal_reached(self, obs):
        return "done" if abs(self.angle(obs.t)) >= abs(self.cfg.pivot_angle) else None


class Push(Skill):
    """Push along −z_E at ``push_speed``; success at ``success_depth`` below the hole top."""

    def __init__(self, config: SkillConfig) -> None:
        super().__init__("push", config)

    def reference(self, obs):
        z_E = self.X_ref0.rotation().matrix()[:, 2]
        p = self.X_ref0.translation() - self.cfg.push_speed * (obs.t - self.t0) * z_E
        return RigidTransform(self.X_ref0.rotation(), p)

    def goal_reached(self, obs):
        depth = obs.p_WH[2] - true_pose(obs).translation()[2]
        return "success" if depth >= self.cfg.success_depth else None


SKILLS = {"approach": Approach, "slide": Slide, "pivot": Pivot, "push": Push}


@dataclass
class SkillSpec:
    """One parameterised skill of a sequence: its kind and overrides of SkillConfig."""

    kind: str
    overrides: dict | None = None

    def make(self, base: SkillConfig) -> Skill:
        """Fresh skill object with ``base`` updated by the overrides (base untouched)."""
        if self.kind not in SKILLS:
            raise ValueError(f"skill kind must be one of {tuple(SKILLS)}, got {self.kind!r}")
        return SKILLS[self.kind](replace(base, **(self.overrides or {})))


@dataclass
class SkillReport:
    """Outcome of one skill run.

    Attributes:
        name: skill name.
        outcome: one of :data:`OUTCOMES`.
        t_start: start time, s.
        t_end: end time, s.
        p_WE_end: (3,) final measured tip position in W, m.
        X_WE_commanded_end: the last reference the skill commanded (the next
            skill's start reference).
    """

    name: str
    outcome: str
    t_start: float
    t_end: float
    p_WE_end: list[float]
    X_WE_commanded_end: RigidTransform | None = None


def run_skill_sequence(
    skills: Sequence[SkillSpec],
    base: SkillConfig,
    advance: Callable[[RigidTransform], SkillObservation],
    first: SkillObservation,
    stop_on: tuple[str, ...] = ("timeout", "force_limit", "success"),
    X_commanded: RigidTransform | None = None,
) -> list[SkillReport]:
    """Run skills in order; each ends on its monitors; stop early on ``stop_on``.

    Args:
        skills: the parameterised skills.
        base: SkillConfig the overrides apply to.
        advance: sends a desired pose for one control period and returns the
            next observation (wraps a simulator, a station or a test model).
        first: observation at the start.
        stop_on: outcomes that end the whole sequence.
        X_commanded: pose commanded before the first skill (None = the
            measured pose of ``first``); each later skill starts from the
            previous one's last reference.

    Returns:
        One :class:`SkillReport` per skill run.
    """
    reports: list[SkillReport] = []
    obs = first
    for spec in skills:
        skill = spec.make(base)
        skill.start(obs, X_commanded)
        outcome = "running"
        while outcome == "running":
            X_commanded = skill.reference(obs)
            obs = advance(X_commanded)
            outcome = skill.monitor(obs)
        reports.append(
            SkillReport(
                skill.name,
                outcome,
                skill.t0,
                obs.t,
                obs.X_WE.translation().tolist(),
                RigidTransform(X_commanded) if X_commanded is not None else None,
            )
        )
        if outcome in stop_on:
            break
    return reports
