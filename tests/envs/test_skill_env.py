"""SkillEnv: checker, observation layout, action mapping, determinism, the paper's start."""

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from precise_insert.configs.envs import SKILL_SCENARIO_OVERRIDES, SkillEnvConfig
from precise_insert.envs.skill import OBS_SIZE, SkillEnv, skill_parameters, start_position

FAST = [*SKILL_SCENARIO_OVERRIDES, "controller.skills.timeout=0.1"]
NOMINAL_START = 45e-3 * np.array([math.sqrt(0.5), math.sqrt(0.5)])  # seed 003 Fig. 2, m


@pytest.fixture(scope="module")
def env():
    return SkillEnv(SkillEnvConfig(max_skills=3, scenario_overrides=FAST))


def test_check_env(env):
    check_env(env, skip_render_check=True)


def test_observation_layout_and_offset(env):
    obs, info = env.reset(seed=11)
    assert obs.shape == (OBS_SIZE,) == (28,)
    assert np.array_equal(obs[:3], np.zeros(3)), "p_ideal is the origin of observed positions"
    off = info["hole_offset"]
    assert np.all(np.abs(off) <= 0.010), f"hole offset {off} outside ±10 mm"
    p_rel = env.believed_X_WE().translation() - env._p_ideal  # joint noise on by default
    scale = env.config.position_scale
    assert np.allclose(obs[5:8], p_rel / scale, atol=1e-6), "newest sample is the tip position"


def test_same_seed_same_episode(env):
    a = [env.reset(seed=5)[0]]
    a += [env.step(np.array([0.2, -0.5]))[0]]
    b = [env.reset(seed=5)[0]]
    b += [env.step(np.array([0.2, -0.5]))[0]]
    assert np.array_equal(np.stack(a), np.stack(b))


def test_action_maps_onto_paper_ranges():
    lo = skill_parameters(np.full(4, -1.0))
    hi = skill_parameters(np.full(4, 1.0))
    assert lo == pytest.approx(
        {
            "slide_angle": -math.pi / 4,
            "slide_speed": 2.5e-3,
            "pd_factor": 1e-4,
            "contact_force": 1.0,
        }
    )
    assert hi == pytest.approx(
        {"slide_angle": math.pi / 4, "slide_speed": 10e-3, "pd_factor": 1e-3, "contact_force": 20.0}
    )
    assert set(skill_parameters(np.zeros(2))) == {"slide_angle", "slide_speed"}


def test_episode_ends_with_a_reason(env):
    env.reset(seed=0)
    for _ in range(3):
        _, r, te, tr, info = env.step(np.zeros(2))
        assert -1.0 < r <= 0.0, f"distance reward {r} outside (-1, 0]"
        if te or tr:
            break
    reason = info.get("termination_reason") or info.get("truncation_reason")
    assert reason in ("inserted", "force_limit", "left_workspace", "jammed", "time_limit"), info


def test_step_reports_the_largest_radial_force_of_the_skill():
    # noise off: max_radial_force is of the noise-free samples, the observation is noisy
    quiet = dict(force_noise_std=0.0, joint_noise_std=0.0, joint_offset_std=0.0)
    env = SkillEnv(SkillEnvConfig(max_skills=3, scenario_overrides=FAST, **quiet))
    env.reset(seed=3)
    obs, _, _, _, info = env.step(np.array([0.0, 0.5]))
    f_max = info["max_radial_force"]
    newest = float(obs[3]) * env.config.force_scale  # F_xy of the newest sample (lag 0)
    assert math.isfinite(f_max) and f_max >= 0.0, info
    assert f_max >= newest * (1 - 1e-6) - 1e-9, f"max {f_max} N below the newest sample {newest} N"


def test_start_position_is_45_mm_at_45_degrees_plus_jitter():
    cfg = SkillEnvConfig()
    assert start_position(cfg, np.zeros(2)) == pytest.approx(NOMINAL_START)
    assert np.hypot(*start_position(cfg, np.zeros(2))) == pytest.approx(45e-3)
    assert start_position(cfg, np.array([1.0, -1.0])) == pytest.approx(
        NOMINAL_START + [5e-3, -5e-3]
    )


def test_reset_starts_the_tip_at_the_papers_start_on_the_plate():
    env = SkillEnv(SkillEnvConfig(max_skills=1))  # the approach needs the default 3.5 s timeout
    for seed in (21,):
        _, info = env.reset(seed=seed)
        p_rel = env.sim.X_WE().translation() - env._p_ideal  # tip relative to the ideal hole
        lateral = p_rel[:2] - NOMINAL_START
        # ±5 mm jitter; the approach moves along −z only (0.5 mm slack for its drift)
        assert np.all(np.abs(lateral) <= 5.5e-3), f"seed {seed}: start {p_rel[:2]} m"
        assert info["approach_outcome"] == "done", info
        assert abs(env.sim.depth()) < 1e-3, f"tip not on the plate surface: depth {env.sim.depth()}"
        d_true = np.hypot(*(p_rel[:2] - info["hole_offset"]))
        assert d_true < 70e-3, f"start {d_true} m outside the K = 70 mm zone"
    env.close()


def test_reset_option_places_the_hole(env):
    _, info = env.reset(seed=23, options={"hole_offset": [4e-3, -2e-3]})
    assert info["hole_offset"] == pytest.approx([4e-3, -2e-3])
    with pytest.raises(ValueError, match="hole_offset"):
        env.reset(seed=23, options={"hole_offset": [0.02, 0.0]})
    with pytest.raises(ValueError, match="hole_offset"):
        env.reset(seed=23, options={"hole_offset": [float("nan"), 0.0]})


@pytest.mark.parametrize(
    ("field", "value", "error"),
    [
        ("start_distance", -1e-3, ValueError),
        ("start_angle", 4.0, ValueError),
        ("start_jitter", "5 mm", TypeError),
    ],
)
def test_bad_start_fields_are_named(field, value, error):
    with pytest.raises(error, match=field):
        SkillEnvConfig(**{field: value}).validate()


def test_a_plate_too_small_for_the_start_is_refused():
    with pytest.raises(ValueError, match="outer_half_width"):
        SkillEnv(SkillEnvConfig(scenario_overrides=["hole.outer_half_width=0.04"]))
