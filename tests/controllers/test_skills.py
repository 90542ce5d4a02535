"""Skills of seed 003 on a kinematic peg model: references, monitors, sequencer."""

import math

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from precise_insert.configs.controllers import SkillConfig
from precise_insert.controllers.skills import (
    Pivot,
    SkillObservation,
    SkillSpec,
    Slide,
    hole_found,
    run_skill_sequence,
)

H = 1e-3
K_ENV = 1e4  # N/m, surface stiffness of the kinematic model
HOLE_R = 2e-3  # m, hole radius of the kinematic model
P_WH = np.array([0.0, 0.0, 0.0])


class KinematicPeg:
    """Tip follows the reference; a surface at z = 0 with a hole of radius HOLE_R at P_WH."""

    def __init__(self, p0):
        self.t = 0.0
        self.X = RigidTransform(np.asarray(p0, dtype=float))

    def observe(self, F=None):
        F = np.zeros(6) if F is None else F
        return SkillObservation(self.t, self.X, F, P_WH, P_WH + [1e-3, 0.0, 0.0])

    def advance(self, X_ref):
        self.t += H
        p = X_ref.translation().copy()
        F = np.zeros(6)
        r = np.hypot(*(p[:2] - P_WH[:2]))
        inside = r < HOLE_R
        if self.X.translation()[2] < 0 and r >= HOLE_R:  # walls keep a dipped tip in the hole
            p[:2] = P_WH[:2] + (p[:2] - P_WH[:2]) * (0.999 * HOLE_R / r)
            inside = True
        if not inside and p[2] < 0:
            F[5] = -K_ENV * p[2]
            p[2] = 0.0
        self.X = RigidTransform(X_ref.rotation(), p)
        return self.observe(F)


def test_approach_stops_at_contact_force():
    cfg = SkillConfig(contact_force=5.0, approach_speed=10e-3)
    peg = KinematicPeg([0.01, 0.0, 5e-3])
    reports = run_skill_sequence([SkillSpec("approach")], cfg, peg.advance, peg.observe())
    assert reports[0].outcome == "done", reports
    t_expect = (5e-3 + 5.0 / K_ENV) / 10e-3
    assert abs(reports[0].t_end - t_expect) < 2 * H, (
        f"contact at {reports[0].t_end} s, want {t_expect}"
    )


def test_slide_direction_tilt_and_force_law_on_fixed_inputs():
    cfg = SkillConfig(
        slide_angle=math.radians(30), slide_speed=4e-3, contact_force=5.0, pd_factor=5e-4
    )
    slide = Slide(cfg)
    start = SkillObservation(0.0, RigidTransform([0.01, 0.0, 0.0]), np.zeros(6), P_WH, P_WH)
    slide.start(start)
    # Ideal hole along −x from the start; ω = 30° rotates that about +z.
    assert np.allclose(
        slide.direction[:2], [math.cos(math.pi + math.pi / 6), math.sin(math.pi + math.pi / 6)]
    )
    F = np.array([0, 0, 0, 0, 0, 7.0])  # 2 N above the reference
    X = slide.reference(SkillObservation(0.1, start.X_WE, F, P_WH, P_WH))
    assert np.allclose(X.translation()[:2], [0.01, 0.0] + 0.1 * 4e-3 * slide.direction[:2])
    assert math.isclose(X.translation()[2], 5e-4 * 2.0 * 0.1), "z reference ignores the force law"
    X = slide.reference(SkillObservation(cfg.slide_tilt_time, start.X_WE, F, P_WH, P_WH))
    z_E = X.rotation().matrix()[:, 2]
    assert math.isclose(math.degrees(math.acos(z_E[2])), 15.0, abs_tol=1e-9)
    assert z_E[:2] @ slide.direction[:2] > 0, "peg does not lean into the sliding direction"


def _tilt_deg(X):
    return math.degrees(math.acos(np.clip(X.rotation().matrix()[2, 2], -1.0, 1.0)))


def test_slide_ramps_the_tilt_smoothly_instead_of_stepping():
    cfg = SkillConfig(slide_tilt_time=0.4)
    slide = Slide(cfg)
    start = SkillObservation(0.0, RigidTransform([0.01, 0.0, 0.0]), np.zeros(6), P_WH, P_WH)
    slide.start(start)
    tilts = [
        _tilt_deg(slide.reference(SkillObservation(t, start.X_WE, np.zeros(6), P_WH, P_WH)))
        for t in np.arange(0.0, 0.6, H)
    ]
    assert tilts[0] < 1e-3, f"tilt jumps to {tilts[0]}° at the first step"
    # Cubic ramp: 3s² − 2s³ of 15° at s = t/T; half way at T/2.
    assert math.isclose(tilts[200], 7.5, abs_tol=1e-6), f"tilt {tilts[200]}° at T/2"
    assert all(math.isclose(a, 15.0, abs_tol=1e-9) for a in tilts[400:]), "ramp does not end at 15°"
    steps = np.diff(tilts)
    assert steps.min() >= -1e-12, "tilt ramp is not monotone"
    # Max slope of the cubic is 1.5·15°/T per second: 0.05625° per 1 ms step.
    assert steps.max() <= 1.5 * 15.0 / 0.4 * H + 1e-9, f"tilt step {steps.max()}° per ms"


def test_next_slide_starts_from_upright_not_from_the_previous_tilt():
    cfg = SkillConfig(slide_tilt_time=0.0)
    tilted = RigidTransform(RotationMatrix.MakeYRotation(math.radians(15.0)), [0.01, 0.0, 0.0])
    slide = Slide(cfg)
    obs = SkillObservation(0.0, tilted, np.zeros(6), P_WH, P_WH + [0.0, 0.02, 0.0])
    slide.start(obs, X_commanded=tilted)
    X = slide.reference(SkillObservation(0.01, tilted, np.zeros(6), P_WH, obs.p_WH_ideal))
    assert math.isclose(_tilt_deg(X), 15.0, abs_tol=1e-9), f"tilts add up: {_tilt_deg(X)}°"


def test_slide_position_starts_at_the_commanded_pose_not_a_noisy_measured_one():
    cfg = SkillConfig(slide_angle=0.0, slide_speed=5e-3, slide_tilt_time=0.0)
    X_commanded = RigidTransform([0.01, 0.0, 2e-4])
    believed = RigidTransform([0.01, 0.02, 0.0])  # one joint-noise sample: 2 cm off in y
    slide = Slide(cfg)
    slide.start(SkillObservation(0.0, believed, np.zeros(6), P_WH, P_WH), X_commanded)
    # the direction comes from where the robot believes it is (toward the ideal hole) ...
    assert np.allclose(slide.direction[:2], -np.array([0.01, 0.02]) / np.hypot(0.01, 0.02))
    first = slide.reference(SkillObservation(H, believed, np.zeros(6), P_WH, P_WH))
    # ... the reference continues the command: no 2 cm jump toward the noisy sample
    expected = X_commanded.translation()[:2] + H * 5e-3 * slide.direction[:2]
    assert np.allclose(first.translation()[:2], expected, atol=1e-12), (
        f"slide reference jumps to {first.translation()[:2]} from the commanded "
        f"{X_commanded.translation()[:2]}")
    z_expected = 2e-4 + cfg.pd_factor * (0.0 - cfg.contact_force) * H  # the force law, no force
    assert math.isclose(first.translation()[2], z_expected), "z starts off the commanded height"


class AliasingPeg(KinematicPeg):
    """Like a Drake output port: each observation returns the *same* pose, updated in place."""

    def __init__(self, p0):
        super().__init__(p0)
        self._X_cache = RigidTransform(self.X)

    def observe(self, F=None):
        self._X_cache.set_translation(self.X.translation())
        self._X_cache.set_rotation(self.X.rotation())
        F = np.zeros(6) if F is None else F
        return SkillObservation(self.t, self._X_cache, F, P_WH, P_WH + [1e-3, 0.0, 0.0])


def test_skills_copy_the_start_pose_so_an_aliased_observation_keeps_the_speed():
    cfg = SkillConfig(approach_speed=10e-3, contact_force=5.0)
    peg = AliasingPeg([0.01, 0.0, 5e-3])
    reports = run_skill_sequence([SkillSpec("approach")], cfg, peg.advance, peg.observe())
    t_expect = (5e-3 + 5.0 / K_ENV) / 10e-3  # constant speed; an alias would accelerate
    assert abs(reports[0].t_end - t_expect) < 2 * H, (
        f"contact at {reports[0].t_end} s, want {t_expect} s: the reference ran away"
    )


def test_sequence_carries_the_commanded_pose_into_the_next_skill():
    cfg = SkillConfig(contact_force=5.0, slide_speed=5e-3, pd_factor=1e-3)
    peg = KinematicPeg([0.01, 0.0, 1e-3])
    reports = run_skill_sequence(
        [SkillSpec("approach"), SkillSpec("slide", {"timeout": 0.05})],
        cfg,
        peg.advance,
        peg.observe(),
    )
    assert [r.outcome for r in reports] == ["done", "timeout"], reports
    approach_end = reports[0].X_WE_commanded_end.translation()
    assert approach_end[2] < -4e-4, (
        f"approach should end pressing below the surface: {approach_end}"
    )
    # The slide's first z reference continues from the approach's last one (force kept).
    slide = Slide(cfg)
    obs = peg.observe()
    slide.start(obs, reports[0].X_WE_commanded_end)
    z0 = slide.reference(SkillObservation(obs.t, obs.X_WE, np.zeros(6), P_WH, P_WH))
    assert abs(z0.translation()[2] - approach_end[2]) < 1e-9 + cfg.pd_factor * 5.0 * H, (
        f"slide z reference restarted at {z0.translation()[2]} instead of {approach_end[2]}"
    )


def test_monitors_fire_at_their_conditions():
    cfg = SkillConfig()

    def at(p, F=None, t=0.0):
        F = np.zeros(6) if F is None else F
        return SkillObservation(t, RigidTransform(p), F, P_WH, P_WH)

    assert hole_found(at([2.4e-3, 0, -2.1e-3]), cfg)
    assert not hole_found(at([2.6e-3, 0, -2.1e-3]), cfg), "found outside 2.5 mm"
    assert not hole_found(at([0, 0, -1.9e-3]), cfg), "found before a 2 mm dip"
    slide = Slide(cfg)
    slide.start(at([0.01, 0, 0]))
    assert slide.monitor(at([0.01, 0, 0], t=3.49)) == "running"
    assert slide.monitor(at([0.01, 0, 0], t=3.5)) == "timeout"
    assert slide.monitor(at([0.01, 0, 0], F=np.array([0, 0, 0, 0, 0, 51.0]))) == "force_limit"
    pivot = Pivot(SkillConfig(pivot_angle=math.radians(4), pivot_speed=math.radians(8)))
    pivot.start(at([0, 0, 0]))
    assert pivot.monitor(at([0, 0, 0], t=0.49)) == "running"
    assert pivot.monitor(at([0, 0, 0], t=0.5)) == "done"


def test_sequence_finds_and_inserts_on_kinematic_model():
    cfg = SkillConfig(contact_force=5.0, slide_speed=5e-3, pd_factor=1e-3)
    peg = KinematicPeg([6e-3, 0.0, 2e-3])
    seq = [
        SkillSpec("approach"),
        SkillSpec("slide"),
        SkillSpec("pivot", {"pivot_angle": -math.radians(15.0), "pivot_speed": 1.0}),
        SkillSpec("push", {"push_speed": 10e-3}),
    ]
    reports = run_skill_sequence(seq, cfg, peg.advance, peg.observe())
    outcomes = [r.outcome for r in reports]
    assert outcomes == ["done", "found", "done", "success"], reports
    assert P_WH[2] - reports[-1].p_WE_end[2] >= 20e-3, "success reported before 20 mm depth"
