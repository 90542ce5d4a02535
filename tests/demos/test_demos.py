"""Scripted demonstrations: the demonstrators' laws, recording on the envs, the .npz format."""

import json
import math

import numpy as np
import pytest

from precise_insert.demos import (
    CONTINUOUS_ENV_ID,
    DISCRETE_ENV_ID,
    DiscreteDemonstrator,
    DiscreteDemoParams,
    StageStepDemonstrator,
    StageStepDemoParams,
    load_demonstrations,
    make_demo_env,
    record_demonstrations,
    save_demonstrations,
)
from precise_insert.envs.observation import depth_from_observation, forces_from_observation

# A fast pin_header: one pin, 50 µm standoff, inserted at 0.3 mm (~0.15 s per step).
FAST_PIN = ["peg.num_pins=1", "robot.standoff=5e-5", "insertion_depth=3e-4"]
FAST_PEG = ["robot.standoff=5e-5", "insertion_depth=3e-4"]
# Measured: the fast pin_header episodes of seeds 3 and 4 take 32 and 33 steps
# (0.35 mm of travel at ≤ 40 µm per step needs ≥ 9); max radial force 97 mN.
# Before issue 24 they took 19 steps at ~15 mN: the stable stage admittance
# (D = 1300 N·s/m, K = 2e3 N/m) follows a target at D/K = 0.65 s, so 40 µm
# steps at 15 Hz outrun it, and a lateral correction at speed v now costs
# D·v of side force (80 N·s/m before).
STEP_BUDGET = 36
RADIAL_FORCE_BOUND = 0.15  # N


@pytest.fixture(scope="module")
def pin_env():
    env = make_demo_env(
        CONTINUOUS_ENV_ID, scenario="pin_header", scenario_overrides=FAST_PIN, max_episode_steps=40
    )
    yield env
    env.close()


@pytest.fixture(scope="module")
def pin_demos(pin_env):
    return record_demonstrations(pin_env, StageStepDemonstrator(), episodes=2, seed=3)


@pytest.fixture(scope="module")
def pin_file(pin_demos, tmp_path_factory):
    return save_demonstrations(pin_demos, tmp_path_factory.mktemp("demos") / "pin.npz")


# --------------------------------------------------------------- demonstrator laws


def test_stage_step_law_known_values():
    p = StageStepDemoParams()
    demo = StageStepDemonstrator(p)
    free = demo.act(np.zeros(3), depth=-1e-3)
    assert np.array_equal(free, [0.0, 0.0, -p.step_down]), f"free-space step {free}"
    near = demo.act(np.zeros(3), depth=0.0)
    assert np.array_equal(near, [0.0, 0.0, -p.approach_step]), f"approach-zone step {near}"
    assert demo.act(np.zeros(3))[2] == -p.step_down, "without depth there is no approach zone"
    # Halfway between the radial thresholds: half the descent, lateral along the force.
    f_mid = 0.5 * (p.radial_force_low + p.radial_force_high)
    mid = demo.act(np.array([0.0, -f_mid, 0.0]), depth=-1e-3)
    assert math.isclose(mid[2], -0.5 * p.step_down, rel_tol=1e-12), f"half descent: {mid}"
    assert math.isclose(mid[1], -p.lateral_gain * f_mid, rel_tol=1e-12), f"lateral: {mid}"
    assert mid[0] == 0.0
    # Large radial force: no descent, lateral step of bounded length along the force.
    big = demo.act(np.array([0.3, 0.4, 0.0]))
    assert big[2] == 0.0, f"descends under 0.5 N radial force: {big}"
    assert math.isclose(np.hypot(big[0], big[1]), p.lateral_step_max, rel_tol=1e-12)
    assert math.isclose(big[1] / big[0], 0.4 / 0.3, rel_tol=1e-12), "not along the force"
    # Large axial force on the part (pressing down): back off upward.
    back = demo.act(np.array([0.0, 0.0, 2 * p.axial_force_backoff]))
    assert back[2] == p.backoff_step, f"no back-off under axial force: {back}"


@pytest.mark.parametrize(
    ("name", "value"),
    [("step_down", -1e-6), ("lateral_gain", float("nan")), ("backoff_step", "x")],
)
def test_stage_step_params_validation_names_field(name, value):
    with pytest.raises((ValueError, TypeError), match=f"demonstrator.{name}") as err:
        StageStepDemonstrator(StageStepDemoParams(**{name: value}))
    assert repr(value) in str(err.value), err.value


def test_radial_thresholds_must_be_ordered():
    with pytest.raises(ValueError, match="radial_force_high"):
        StageStepDemoParams(radial_force_low=0.02, radial_force_high=0.01).validate()


@pytest.mark.parametrize(
    ("force", "index"),
    [
        ([0.01, 0.01, 5.0], 0),
        ([0.2, 0.1, 0.0], 1),
        ([-0.2, 0.1, 0.0], 2),
        ([0.1, 0.2, 0.0], 3),
        ([0.1, -0.2, 0.0], 4),
    ],
)
def test_discrete_demonstrator_moves_along_the_radial_force(force, index):
    assert DiscreteDemonstrator().act(np.array(force)) == index


def test_discrete_demonstrator_scores_with_the_env_action_table():
    from precise_insert.configs.controllers import DiscreteActionConfig
    from precise_insert.controllers.discrete_actions import DiscreteActionSet

    # Seed 000's table [d_x, d_y, θ_x, θ_y] as printed in the paper (§IV-C).
    paper = np.array(
        [[0, 0, 0, 0], [1, 0, -1, 0], [-1, 0, 1, 0], [0, 1, 0, -1], [0, -1, 0, 1]], dtype=float
    )
    table = np.array([DiscreteActionSet(DiscreteActionConfig()).action_vector(i) for i in range(5)])
    assert np.array_equal(np.sign(table[:, [0, 1, 3, 4]]), paper), table
    assert np.all(table[:, 2] < 0), "seed 000: every action descends"
    demo = DiscreteDemonstrator()
    p = demo.params
    force, moment = np.array([0.02, -0.05, 1.0]), np.array([3e-4, 7e-4])
    g = np.array([0.02, -0.05, 0.0, 0.0]) / p.radial_force_threshold
    g[2:] = moment / p.moment_threshold
    np.testing.assert_allclose(demo.scores(force, moment), paper @ g, err_msg="scores != table @ g")


@pytest.mark.parametrize(
    ("moment", "index"),
    [([1e-3, 0.0], 2), ([-1e-3, 0.0], 1), ([0.0, 1e-3], 4), ([0.0, -1e-3], 3), ([1e-4, 0.0], 0)],
)
def test_discrete_demonstrator_rotates_along_the_moment(moment, index):
    # M_T = 0.5 mN·m: 1 mN·m is 2 units (act), 0.1 mN·m is 0.2 units (go straight down).
    got = DiscreteDemonstrator().act(np.zeros(3), moment=np.array(moment))
    assert got == index, f"moment {moment} N·m gave action {got}, expected {index}"


def test_discrete_demonstrator_weighs_moment_against_coupled_translation():
    demo = DiscreteDemonstrator()
    # F_x = 2 units along +x (action 1 = +d_x, −θ_x); M_x = 4 units asks +θ_x
    # (action 2): scores 2 − 4 = −2 and −2 + 4 = 2, so the tilt correction wins.
    force, moment = np.array([0.06, 0.0, 0.0]), np.array([2e-3, 0.0])
    assert np.allclose(demo.scores(force, moment), [0.0, -2.0, 2.0, 0.0, 0.0])
    assert demo.act(force, moment=moment) == 2
    # Only 1 unit of moment: action 1 scores 1 (not > 1), so straight down.
    assert demo.act(force, moment=np.array([5e-4, 0.0])) == 0


def test_demonstrators_reject_bad_force():
    with pytest.raises(ValueError, match="force"):
        StageStepDemonstrator().act(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="force"):
        DiscreteDemonstrator().act(np.zeros(2))
    with pytest.raises(ValueError, match="radial_force_threshold"):
        DiscreteDemonstrator(DiscreteDemoParams(radial_force_threshold=0.0))
    with pytest.raises(ValueError, match=r"demonstrator.moment_threshold.*-1"):
        DiscreteDemonstrator(DiscreteDemoParams(moment_threshold=-1.0))
    with pytest.raises(ValueError, match="moment"):
        DiscreteDemonstrator().act(np.zeros(3), moment=np.array([np.inf, 0.0]))


# --------------------------------------------------------------- recording


def test_demonstrator_inserts_fast_pin_header_within_budget(pin_demos):
    s = pin_demos.summary()
    assert s["successes"] == 2, f"not every demonstration inserted: {s}"
    assert np.all(pin_demos.episode_lengths <= STEP_BUDGET), pin_demos.episode_lengths
    assert np.all(pin_demos.episode_lengths >= 9), "faster than 40 µm/step allows"
    assert s["max_radial_force_N"] < RADIAL_FORCE_BOUND, s


def test_transitions_are_in_the_env_format(pin_env, pin_demos):
    d = pin_demos
    n = d.num_transitions
    assert d.observations.dtype == np.float32 and d.actions.dtype == np.float32
    assert d.observations.shape == (n, *pin_env.observation_space.shape)
    assert all(pin_env.action_space.contains(a) for a in d.actions), "action outside the box"
    assert all(pin_env.observation_space.contains(o) for o in d.next_observations)
    ends = np.cumsum(d.episode_lengths) - 1
    assert np.all(d.terminated[ends]) and not np.any(d.truncated)
    # seed 002's sparse reward of the env: +100 on the inserting step, −1 otherwise.
    expected = np.where(np.isin(np.arange(n), ends), 100.0, -1.0)
    assert np.array_equal(d.rewards, expected), d.rewards
    assert d.meta["observation_names"] == list(pin_env.unwrapped.observation_names)
    assert d.meta["observation_names"][3:6] == ["f_x", "f_y", "f_z"]
    assert d.meta["scenario_overrides"] == FAST_PIN
    assert json.loads(d.meta["demonstrator_params"])["step_down"] == 40e-6


def test_forces_and_depth_decoded_from_the_observation_match_the_simulator(pin_env):
    cfg = pin_env.config.observation
    obs, _ = pin_env.reset(seed=4)
    contact = 0
    for _ in range(12):
        obs, _, terminated, truncated, _ = pin_env.step(np.array([0.0, 0.0, -1.0], np.float32))
        f_sim = pin_env.sim.F_observed()[3:]
        f_obs = forces_from_observation(obs, cfg)
        assert np.allclose(f_obs, f_sim, rtol=1e-6, atol=1e-9), f"{f_obs} != {f_sim}"
        depth = depth_from_observation(obs, cfg)
        assert math.isclose(depth, pin_env.sim.depth(), rel_tol=1e-6, abs_tol=1e-10)
        contact += bool(np.any(f_sim != 0.0))
        if terminated or truncated:
            break
    assert contact >= 1, "no contact force seen: the check compared only zeros"


def test_stage_steps_add_up_to_the_target_motion(pin_env):
    target = pin_env.sim.commands["stage_position_desired"]
    pin_env.reset(seed=5)
    q0 = np.array(target.Eval(pin_env.sim.context))
    d = record_demonstrations(pin_env, StageStepDemonstrator(), episodes=1, seed=5)
    q1 = np.array(target.Eval(pin_env.sim.context))
    moved = q1[:3] - q0[:3]
    assert np.allclose(d.stage_steps.sum(axis=0), moved, atol=1e-12), (moved, d.stage_steps)
    scale = np.asarray(pin_env.config.residual_limit)
    assert np.allclose(d.stage_steps, d.actions * scale, atol=1e-15), "step != action · limit"


def test_same_seed_same_arrays_bitwise(pin_env, pin_demos):
    again = record_demonstrations(pin_env, StageStepDemonstrator(), episodes=2, seed=3)
    for name, value in pin_demos.to_arrays().items():
        assert np.array_equal(value, again.to_arrays()[name]), f"field {name} differs"
    other = record_demonstrations(pin_env, StageStepDemonstrator(), episodes=1, seed=9)
    assert not np.array_equal(other.observations[0], pin_demos.observations[0]), (
        "seed 9 starts where seed 3 does"
    )


def test_discrete_env_records_action_indices():
    env = make_demo_env(DISCRETE_ENV_ID, scenario="micro_peg", scenario_overrides=FAST_PEG)
    d = record_demonstrations(env, DiscreteDemonstrator(), episodes=1, seed=1)
    env.close()
    assert d.actions.dtype == np.int64 and d.actions.shape == (d.num_transitions,)
    assert d.meta["action_kind"] == "discrete" and d.meta["action_names"] == ["action_index"]
    assert d.episode_success.all(), d.summary()
    assert d.num_transitions <= 10, f"{d.num_transitions} steps for 0.35 mm at 70 µm steps"
    # The first step is straight down by d_z (no previous reward, K = 1).
    assert d.actions[0] == 0
    assert np.allclose(d.stage_steps[0], [0.0, 0.0, -70e-6], atol=1e-15), d.stage_steps[0]


def test_record_rejects_mismatched_demonstrator_and_bad_counts(pin_env):
    with pytest.raises(TypeError, match="StageStepDemonstrator"):
        record_demonstrations(pin_env, DiscreteDemonstrator(), episodes=1, seed=0)
    with pytest.raises(ValueError, match="episodes"):
        record_demonstrations(pin_env, StageStepDemonstrator(), episodes=0, seed=0)
    with pytest.raises(ValueError, match="seed"):
        record_demonstrations(pin_env, StageStepDemonstrator(), episodes=1, seed=-1)
    with pytest.raises(ValueError, match="env_id"):
        make_demo_env("precise_insert/Skill-v0", scenario="peg_skill")


# --------------------------------------------------------------- file format


def test_round_trip(pin_demos, pin_file):
    loaded = load_demonstrations(pin_file)
    for name, value in pin_demos.to_arrays().items():
        got = loaded.to_arrays()[name]
        assert got.dtype == value.dtype and np.array_equal(got, value), f"field {name}"
    assert loaded.meta == pin_demos.meta
    assert [p.name for p in pin_file.parent.iterdir()] == ["pin.npz"], "temp file left behind"


def _corrupt(pin_file, tmp_path, edit):
    with np.load(pin_file) as data:
        arrays = {k: data[k] for k in data.files}
    edit(arrays)
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    ("field", "edit"),
    [
        ("rewards", lambda a: a.pop("rewards")),
        ("observation_names", lambda a: a.pop("observation_names")),
        ("forces", lambda a: a.__setitem__("forces", a["forces"][:, :2])),
        ("actions", lambda a: a.__setitem__("actions", a["actions"][:-1])),
        (
            "observations",
            lambda a: a.__setitem__("observations", a["observations"].astype(np.float64)),
        ),
        ("next_observations", lambda a: a["next_observations"].__setitem__((0, 0), 9.0)),
        ("rewards", lambda a: a["rewards"].__setitem__(1, np.nan)),
        ("episode_lengths", lambda a: a.__setitem__("episode_lengths", a["episode_lengths"] + 1)),
        ("terminated", lambda a: a["terminated"].__setitem__(0, True)),
        ("format_version", lambda a: a.__setitem__("format_version", np.array(99))),
    ],
)
def test_corrupted_file_names_file_and_field(pin_file, tmp_path, field, edit):
    path = _corrupt(pin_file, tmp_path, edit)
    with pytest.raises(ValueError) as err:
        load_demonstrations(path)
    message = str(err.value)
    assert str(path) in message and repr(field) in message, message


def test_unreadable_file(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_bytes(b"not a zip archive")
    with pytest.raises(ValueError, match="not a readable .npz"):
        load_demonstrations(path)
    with pytest.raises(FileNotFoundError):
        load_demonstrations(tmp_path / "missing.npz")


def test_save_rejects_bad_path(pin_demos, tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        save_demonstrations(pin_demos, tmp_path / "no" / "x.npz")
    with pytest.raises(ValueError, match=".npz"):
        save_demonstrations(pin_demos, tmp_path / "x.txt")


def test_gmr_fitted_on_demonstrations_steps_down_at_zero_force(pin_demos):
    from precise_insert.policies.gmr import GmrPolicy

    states, actions = pin_demos.gmr_data()
    assert states.shape == actions.shape == (pin_demos.num_transitions, 3)
    policy = GmrPolicy.fit(states, actions, k_range=range(1, 4), seed=0)
    a = policy(np.zeros(3))
    # Demonstrated steps at zero force are 15 µm (approach zone) or 40 µm down.
    assert -40e-6 - 1e-9 <= a[2] <= -15e-6 + 1e-9, f"GMR step at zero force {a}"
    assert np.hypot(a[0], a[1]) < 1e-6, f"GMR moves sideways at zero force: {a}"


@pytest.mark.slow
def test_discrete_demonstrator_inserts_full_micro_peg_seeds_0_to_5():
    # Full seed-000 task: 5 µm radial clearance, <= 50 µm / <= 1° start error,
    # 2 mm insertion, 60-step limit. Measured: 6/6 inserted in 26–44 steps
    # (mean 33.7); the rule that ignored the moments inserted 1 of 2.
    env = make_demo_env(DISCRETE_ENV_ID, scenario="micro_peg")
    d = record_demonstrations(env, DiscreteDemonstrator(), episodes=6, seed=0)
    env.close()
    s = d.summary()
    assert s["successes"] == 6, f"not every seeded episode inserted: {s}"
    assert s["mean_steps"] <= 45, (
        f"mean steps {s['mean_steps']} (seed 000: 28–33 learned, 54 classic)"
    )
    assert np.all(d.episode_lengths >= 10), "faster than 2.2 mm at <= K_max·70 µm per step allows"
