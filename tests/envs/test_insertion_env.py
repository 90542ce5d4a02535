"""InsertionEnv: checker, determinism, terminations, truncations, base policies."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from precise_insert.configs.envs import InsertionEnvConfig
from precise_insert.envs.insertion import InsertionEnv


def _run(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [np.concatenate([obs, [0.0, 0.0, 0.0]])]
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        out.append(np.concatenate([obs, [r, te, tr]]))
        if te or tr:
            break
    return np.stack(out)


@pytest.fixture(scope="module")
def blend_env():
    return InsertionEnv(InsertionEnvConfig(max_episode_steps=6))


def test_check_env_blend(blend_env):
    check_env(blend_env, skip_render_check=True)


def test_reset_seed_is_bitwise_reproducible(blend_env):
    actions = [np.array([0.3, -0.2, 0.1]), np.array([-1.0, 1.0, 0.0]), np.zeros(3)]
    a = _run(blend_env, 7, actions)
    b = _run(blend_env, 7, actions)
    c = _run(blend_env, 8, actions)
    assert np.array_equal(a, b), f"same seed gave different episodes:\n{a}\n{b}"
    assert not np.array_equal(a[0], c[0]), "different seeds gave the same assumed goal"


def test_time_limit_truncation(blend_env):
    blend_env.reset(seed=1)
    flags = [blend_env.step(np.zeros(3))[2:] for _ in range(6)]
    *first, last = flags
    assert all(not te and not tr for te, tr, _ in first), f"ended before the limit: {first}"
    te, tr, info = last
    assert tr and not te, f"6th step should truncate, got terminated={te} truncated={tr}"
    assert info["truncation_reason"] == "time_limit", info
    with pytest.raises(RuntimeError, match="reset"):
        blend_env.step(np.zeros(3))


def test_base_action_is_nominal_controller(blend_env):
    _, info = blend_env.reset(seed=2)
    p_t = blend_env.sim.X_WE().translation()
    goal = info["goal_assumed"]
    clip = np.array(blend_env.scenario.controller.blend.clip)
    expected = np.clip(goal - p_t, -clip, clip)
    assert np.allclose(info["base_action_si"], expected, atol=1e-12), (
        f"base action {info['base_action_si']} != clip(P_gc - P_t) {expected}"
    )
    assert np.allclose(info["base_action"], expected / clip, atol=1e-6)


def test_goal_noise_statistics():
    env = InsertionEnv(InsertionEnvConfig(max_episode_steps=2))
    errors = []
    for seed in range(40):
        _, info = env.reset(seed=seed)
        errors.append(info["goal_assumed"] - env._base.p_goal)
    std = np.std(errors, axis=0)
    assert np.all((std > 0.009) & (std < 0.022)), f"goal noise std {std} not near 15 mm"


def test_inserts_without_goal_noise_and_rewards_success():
    env = InsertionEnv(InsertionEnvConfig(goal_noise_std=[0.0, 0.0, 0.0], max_episode_steps=40))
    env.reset(seed=1)
    for _ in range(40):
        _, r, te, tr, info = env.step(np.zeros(3))
        if te or tr:
            break
    assert te and info["termination_reason"] == "inserted", info
    assert r == 100.0 and info["is_success"], f"success reward {r}"
    assert info["depth"] >= env.scenario.insertion_depth


def test_force_limit_termination():
    cfg = InsertionEnvConfig(
        goal_noise_std=[0.0, 0.0, 0.0],
        max_episode_steps=40,
        scenario_overrides=["hole.clearance=0.0001"],
    )
    cfg.termination.force_limit = 0.5
    env = InsertionEnv(cfg)
    env.reset(seed=0)
    # Push sideways into the wall of the frame with the full residual.
    for _ in range(40):
        _, _, te, tr, info = env.step(np.array([1.0, 0.0, -1.0]))
        if te or tr:
            break
    assert te and info["termination_reason"] == "force_limit", info
    assert info["contact_force"] > 0.5, f"force {info['contact_force']} N below the limit"


def test_radial_force_stop_fails_the_episode_at_the_first_sideways_push():
    def run(limit):
        cfg = InsertionEnvConfig(goal_noise_std=[0.0, 0.0, 0.0], max_episode_steps=40,
                                 scenario_overrides=["hole.clearance=0.0001"])
        cfg.termination.radial_force_limit = limit
        env = InsertionEnv(cfg)
        env.reset(seed=0)
        peak = 0.0
        for _ in range(40):  # sideways into the frame's wall, as the force-limit test
            _, r, te, tr, info = env.step(np.array([1.0, 0.0, -1.0]))
            peak = max(peak, info["f_radial"])
            if te or tr:
                return info, r, peak
        return info, r, peak

    free_info, _, free_peak = run(0.0)
    assert free_info.get("termination_reason") != "radial_force", free_info
    limit = 0.5 * free_peak  # a stop the same episode must cross
    info, r, _ = run(limit)
    assert info["termination_reason"] == "radial_force" and not info["is_success"], info
    assert info["f_radial"] > limit, f"stopped at f_r {info['f_radial']} N, limit {limit} N"
    assert r == InsertionEnvConfig().resolved_failure_reward()


def test_step_limit_failure_terminates_with_seed_001s_violation_reward():
    def last_step(step_limit_failure, reward=""):
        cfg = InsertionEnvConfig(max_episode_steps=3, reward=reward)
        cfg.termination.step_limit_failure = step_limit_failure
        env = InsertionEnv(cfg)
        env.reset(seed=0)
        for _ in range(3):  # the zero residual far above the hole: nothing else ends it
            _, r, te, tr, info = env.step(np.zeros(env.action_space.shape, np.float32))
        env.close()
        return r, te, tr, info

    r, te, tr, info = last_step(False)
    assert (te, tr, info["truncation_reason"]) == (False, True, "time_limit"), info
    r, te, tr, info = last_step(True)
    assert (te, tr, info["termination_reason"]) == (True, False, "step_limit"), info
    assert r == InsertionEnvConfig().resolved_failure_reward(), "the sparse failure reward"
    r, *_ = last_step(True, "hierarchical")
    assert r == -1.0, f"seed 001 eq 21: k > k_max is a violation (r = -1), got {r}"
    from precise_insert.configs.envs import TerminationConfig

    with pytest.raises(TypeError, match="termination.step_limit_failure"):
        TerminationConfig(step_limit_failure=1).validate()


def test_radial_force_limit_is_checked():
    from precise_insert.configs.envs import TerminationConfig

    with pytest.raises(ValueError, match="termination.radial_force_limit"):
        TerminationConfig(radial_force_limit=-0.03).validate()


class _FailingSimulator:
    def __init__(self, inner):
        self._inner = inner

    def AdvanceTo(self, t):  # noqa: N802 - Drake's name
        raise RuntimeError("injected solver failure\nmore")

    def __getattr__(self, name):
        return getattr(self._inner, name)


def test_simulator_failure_is_a_truncation():
    env = InsertionEnv(InsertionEnvConfig(max_episode_steps=5))
    obs0, _ = env.reset(seed=0)
    real = env.sim.simulator
    env.sim.simulator = _FailingSimulator(real)
    obs, r, te, tr, info = env.step(np.zeros(3))
    assert tr and not te, "a simulator failure must truncate"
    assert info["truncation_reason"] == "simulator_failure"
    assert info["error"] == "injected solver failure"
    assert np.all(np.isfinite(obs)) and np.array_equal(obs, obs0)
    env.sim.simulator = real
    obs, _ = env.reset(seed=0)
    assert np.array_equal(obs, obs0), "reset after a failure did not restore the start"


def test_history_window_stacks_frames():
    cfg = InsertionEnvConfig(max_episode_steps=4)
    cfg.observation.history = 3
    env = InsertionEnv(cfg)
    obs, _ = env.reset(seed=0)
    n = obs.size // 3
    assert obs.shape == env.observation_space.shape == (30,)
    assert np.array_equal(obs[:n], obs[-n:]), "the window must start filled with the first frame"
    obs1, *_ = env.step(np.zeros(3))
    assert np.array_equal(obs1[: 2 * n], obs[n:]), "frames did not shift by one"


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("base_policy", "pid", "env.base_policy"),
        ("policy_hz", -1.0, "env.policy_hz"),
        ("residual_limit", [0.01], "env.residual_limit"),
        ("goal_noise_std", [0.0, -1.0, 0.0], r"env.goal_noise_std\[1\]"),
    ],
)
def test_bad_config_names_the_field(field, value, match):
    cfg = InsertionEnvConfig()
    setattr(cfg, field, value)
    with pytest.raises((ValueError, TypeError), match=match):
        InsertionEnv(cfg)


def test_bad_action_is_rejected(blend_env):
    blend_env.reset(seed=0)
    with pytest.raises(ValueError, match="3 entries"):
        blend_env.step(np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        blend_env.step(np.array([np.nan, 0.0, 0.0]))


def test_gmr_requires_a_policy():
    with pytest.raises(ValueError, match="gmr_policy_path"):
        InsertionEnv(InsertionEnvConfig(base_policy="gmr"))


def _leave_sideways(cfg: InsertionEnvConfig):
    """Drive the part sideways out of the workspace with the full residual: (reward, info)."""
    cfg.goal_noise_std = [0.0, 0.0, 0.0]
    cfg.residual_limit = [0.03, 0.03, 0.03]  # the residual outweighs the nominal's pull
    cfg.termination.workspace_radius = 0.02
    env = InsertionEnv(cfg)
    env.reset(seed=0)
    rewards = []
    for _ in range(cfg.max_episode_steps):
        _, r, te, tr, info = env.step(np.array([1.0, 0.0, 1.0]))
        rewards.append(r)
        if te or tr:
            break
    if cfg.safety_stops == "truncate":
        assert tr and not te and info["truncation_reason"] == "left_workspace", info
        assert "termination_reason" not in info, info
    else:
        assert te and not tr and info["termination_reason"] == "left_workspace", info
    return rewards, info


def test_failure_termination_pays_the_step_reward_by_default():
    rewards, _ = _leave_sideways(InsertionEnvConfig(max_episode_steps=30))
    assert all(r == -1.0 for r in rewards), rewards
    assert len(rewards) < 30, f"left the workspace only at step {len(rewards)}"


def test_failure_reward_prices_the_failing_step_only():
    rewards, _ = _leave_sideways(InsertionEnvConfig(max_episode_steps=30, failure_reward=-30.0))
    # a whole goal-less episode's cost on the crashing step, −1 on every step before it
    assert rewards[-1] == -30.0 and all(r == -1.0 for r in rewards[:-1]), rewards
    cfg = InsertionEnvConfig(failure_reward=float("nan"))
    with pytest.raises(ValueError, match="env.failure_reward"):
        InsertionEnv(cfg)


@pytest.mark.parametrize("reward", ["", "hierarchical"])
def test_failure_pays_the_steps_it_cuts_off_at_the_given_rate(reward):
    plain, _ = _leave_sideways(InsertionEnvConfig(max_episode_steps=30, reward=reward))
    priced, _ = _leave_sideways(InsertionEnvConfig(max_episode_steps=30, reward=reward,
                                                   failure_remaining_step_reward=-1.0))
    k = len(priced)
    assert len(plain) == k < 30, f"the same drive must fail at the same step: {len(plain)}, {k}"
    assert priced[:-1] == plain[:-1], "steps before the failure must pay as without the option"
    assert priced[-1] == plain[-1] - (30 - k), (
        f"failing at step {k} of 30 must also pay -1 for each of the {30 - k} steps cut off: "
        f"{priced[-1]} vs {plain[-1]}")
    with pytest.raises(ValueError, match="env.failure_remaining_step_reward must be finite"):
        InsertionEnv(InsertionEnvConfig(failure_remaining_step_reward=float("inf")))
    with pytest.raises(ValueError, match="needs safety_stops='terminate'.*'truncate'"):
        InsertionEnv(InsertionEnvConfig(failure_remaining_step_reward=-1.0,
                                        safety_stops="truncate"))


def test_truncated_safety_stop_ends_the_same_episode_as_a_truncation_named_by_the_failure():
    stop, _ = _leave_sideways(InsertionEnvConfig(max_episode_steps=30))
    cut, _ = _leave_sideways(InsertionEnvConfig(max_episode_steps=30, safety_stops="truncate"))
    assert cut == stop, f"same drive, same step of exit expected: {len(cut)} vs {len(stop)}"
    with pytest.raises(ValueError, match=r"env.safety_stops must be one of .*'halt'"):
        InsertionEnv(InsertionEnvConfig(safety_stops="halt"))
