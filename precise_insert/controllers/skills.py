"""Skills of seed 003 §III-A: approach, slide, pivot, push; monitors; a sequencer.

A skill turns an observation into a desired pose of E (for an impedance or
hybrid controller) and checks its monitors. Readings of the paper:

- approach: straight down along −z_W at ``approach_speed`` until the contact
  force along the peg axis reaches ``contact_force`` ("done").
- slide: the tip moves in the xy plane at ``slide_speed`` along the direction
  to the ideal hole position rotated by ω about +z_W; the peg is tilted by
  ``slide_tilt`` so that its axis leans into the sliding direction; the
  z reference follows a force law ż_ref = k (F_contact − F_ref) with k the
  paper's "PD factor" read as m/(N·s). Transition ("found") when the tip is
  within ``found_radius`` of the true hole centre in xy and dipped
  ``found_depth`` below the top face.
- pivot: rotate about x_E and/or y_E by ``pivot_angle`` at ``pivot_speed``,
  holding the tip position ("done" at the angle).
- push: move along −z_E at ``push_speed``; "success" at ``success_depth``.

Every skill stops on a timeout (3.5 s) or when |F| exceeds
``force_threshold`` ("force_limit"). Skill state (start time, start pose, the
slide's z reference) lives in the skill object for the duration of one run;
the sequencer creates fresh skills from parameters, so runs do not interact.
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
    """

    t: float
    X_WE: RigidTransform
    F_E_W: np.ndarray
    p_WH: np.ndarray
    p_WH_ideal: np.ndarray


def axial_contact_force(obs: SkillObservation) -> float:
    """Contact force pushing the peg back along +z_E, N (positive when pressing)."""
    return float(obs.X_WE.rotation().matrix()[:, 2] @ obs.F_E_W[3:])


def hole_found(obs: SkillObservation, cfg: SkillConfig) -> bool:
    """Seed 003 transition: within ``found_radius`` in xy and ``found_depth`` deep."""
    d = obs.X_WE.translation() - obs.p_WH
    return bool(np.hypot(d[0], d[1]) <= cfg.found_radius and -d[2] >= cfg.found_depth)


class Skill:
    """Base skill: start, reference, monitors.

    Args:
        name: skill name.
        config: SkillConfig (validated).
    """

    def __init__(self, name: str, config: SkillConfig) -> None:
        self.name = name
        self.cfg = config.validate()
        self.t0 = 0.0
        self.X_start = RigidTransform()

    def start(self, obs: SkillObservation) -> None:
        """Remember the start time and pose."""
        self.t0, self.X_start = obs.t, obs.X_WE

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
        return RigidTransform(self.X_start.rotation(), self.X_start.translation() - [0, 0, dz])

    def goal_reached(self, obs):
        return "done" if axial_contact_force(obs) >= self.cfg.contact_force else None


class Slide(Skill):
    """Slide along the surface at angle ω to the ideal hole direction, under a force law."""

    def __init__(self, config: SkillConfig) -> None:
        super().__init__("slide", config)
        self._z_ref = 0.0
        self._t_last = 0.0
        self.direction = np.array([1.0, 0.0, 0.0])

    def start(self, obs):
        super().start(obs)
        self._z_ref, self._t_last = obs.X_WE.translation()[2], obs.t
        to_hole = obs.p_WH_ideal[:2] - obs.X_WE.translation()[:2]
        base = math.atan2(to_hole[1], to_hole[0]) if np.linalg.norm(to_hole) > 1e-12 else 0.0
        ang = base + self.cfg.slide_angle
        self.direction = np.array([math.cos(ang), math.sin(ang), 0.0])

    def tilt(self) -> RotationMatrix:
        """Rotation tilting +z toward the sliding direction by ``slide_tilt``."""
        axis = np.cross([0.0, 0.0, 1.0], self.direction)
        return RotationMatrix(AngleAxis(self.cfg.slide_tilt, axis / np.linalg.norm(axis)))

    def reference(self, obs):
        dt = obs.t - self._t_last
        self._t_last = obs.t
        self._z_ref += self.cfg.pd_factor * (axial_contact_force(obs) - self.cfg.contact_force) * dt
        p = self.X_start.translation() + self.cfg.slide_speed * (obs.t - self.t0) * self.direction
        return RigidTransform(self.tilt() @ self.X_start.rotation(), [p[0], p[1], self._z_ref])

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
        R = self.X_start.rotation() @ RotationMatrix(AngleAxis(self.angle(obs.t), self.axis_E))
        return RigidTransform(R, self.X_start.translation())

    def goal_reached(self, obs):
        return "done" if abs(self.angle(obs.t)) >= abs(self.cfg.pivot_angle) else None


class Push(Skill):
    """Push along −z_E at ``push_speed``; success at ``success_depth`` below the hole top."""

    def __init__(self, config: SkillConfig) -> None:
        super().__init__("push", config)

    def reference(self, obs):
        z_E = self.X_start.rotation().matrix()[:, 2]
        p = self.X_start.translation() - self.cfg.push_speed * (obs.t - self.t0) * z_E
        return RigidTransform(self.X_start.rotation(), p)

    def goal_reached(self, obs):
        depth = obs.p_WH[2] - obs.X_WE.translation()[2]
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
    """Outcome of one skill run: name, outcome, start and end time (s), final tip position (m)."""

    name: str
    outcome: str
    t_start: float
    t_end: float
    p_WE_end: list[float]


def run_skill_sequence(
    skills: Sequence[SkillSpec],
    base: SkillConfig,
    advance: Callable[[RigidTransform], SkillObservation],
    first: SkillObservation,
    stop_on: tuple[str, ...] = ("timeout", "force_limit", "success"),
) -> list[SkillReport]:
    """Run skills in order; each ends on its monitors; stop early on ``stop_on``.

    Args:
        skills: the parameterised skills.
        base: SkillConfig the overrides apply to.
        advance: sends a desired pose for one control period and returns the
            next observation (wraps a simulator, a station or a test model).
        first: observation at the start.
        stop_on: outcomes that end the whole sequence.

    Returns:
        One :class:`SkillReport` per skill run.
    """
    reports: list[SkillReport] = []
    obs = first
    for spec in skills:
        skill = spec.make(base)
        skill.start(obs)
        outcome = "running"
        while outcome == "running":
            obs = advance(skill.reference(obs))
            outcome = skill.monitor(obs)
        reports.append(
            SkillReport(skill.name, outcome, skill.t0, obs.t, obs.X_WE.translation().tolist())
        )
        if outcome in stop_on:
            break
    return reports
