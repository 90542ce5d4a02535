"""Toy environments against their analytic answers (closed forms, brute force, value iteration)."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from precise_insert import testing as T


def rollout(env, policy, seed=None, options=None):
    obs, info = env.reset(seed=seed, options=options)
    total, history, steps = 0.0, [obs], 0
    while True:
        obs, r, term, trunc, info = env.step(policy(history))
        total += r
        steps += 1
        history.append(obs)
        if term or trunc:
            return total, steps, term, info


@pytest.mark.parametrize(
    "make",
    [T.ChainEnv, T.CueGoalEnv, T.DiscreteChainEnv, T.LinearQuadraticEnv],
)
def test_envs_pass_gymnasium_checker_and_are_seeded(make):
    env = make()
    check_env(env, skip_render_check=True)
    a = [env.reset(seed=7)[0] for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1], err_msg="same seed, different first observation")


# ---------------------------------------------------------------- chain (seed 004 Fig. 2)


def test_chain_straight_walk_returns_minus_n_minus_one():
    env = T.ChainEnv(100)
    ret, steps, term, info = rollout(env, lambda h: np.array([-1.0], np.float32))
    assert term and steps == 100 and ret == -99.0 and info["state"] == 0


def test_chain_zero_action_stays_and_without_zero_actions_nothing_stays():
    za, plain = T.ChainEnv(10, zero_actions=True), T.ChainEnv(10, zero_actions=False)
    for a, expected in ((-0.9, -1), (-0.5, -1), (-0.2, 0), (0.0, 0), (0.3, 0), (0.5, 1), (0.9, 1)):
        assert za.move(np.array([a])) == expected, f"zero-action chain, a={a}"
        assert plain.move(np.array([a])) == (-1 if a < 0 else 1), f"plain chain, a={a}"
    za.reset(options={"state": 5})
    _, r, term, _, info = za.step(za._info()["zero_action"])
    assert info["state"] == 5 and r == -1.0 and not term


def test_chain_q_star_matches_value_iteration_over_the_env():
    n, gamma = 12, 0.9
    env = T.ChainEnv(n, max_episode_steps=10**6)
    moves = {"toward": -1.0, "stay": 0.0, "away": 1.0}
    table = {}  # (move, state) -> (reward, terminated, next state), read off the env once
    for name, a in moves.items():
        for k in range(1, n + 1):
            env.reset(options={"state": k})
            _, r, term, _, info = env.step(np.array([a], np.float32))
            table[name, k] = (r, term, info["state"])
    V = np.zeros(n + 1)
    for _ in range(400):
        Q = {
            name: np.array(
                [r + (0.0 if t else gamma * V[s2]) for r, t, s2 in
                 (table[name, k] for k in range(1, n + 1))]
            )
            for name in moves
        }
        V[1:] = np.max(np.stack(list(Q.values())), axis=0)
    ref = T.chain_q_star(n, gamma)
    for name in moves:
        np.testing.assert_allclose(Q[name], ref[name], atol=1e-10, err_msg=name)


def test_fig2_dataset_has_chain_and_self_loops():
    d = T.fig2_transitions(100, zero_actions=True)
    assert len(d["state"]) == 200
    chain = d["next_state"] == d["state"] - 1
    assert chain.sum() == 100 and (d["next_state"] == d["state"]).sum() == 100
    assert d["terminated"].sum() == 1 and d["reward"][d["terminated"]][0] == 0.0
    assert np.all(d["reward"][~d["terminated"]] == -1.0)
    assert np.all(d["action"][~chain] == 0.0) and np.all(d["action"][chain] == -1.0)
    assert len(T.fig2_transitions(100, zero_actions=False)["state"]) == 100


# ---------------------------------------------------------------- partially observed goal


def test_cue_goal_memory_policy_always_succeeds_with_the_analytic_return():
    env = T.CueGoalEnv()

    def remember(history):
        return np.array([history[0][1]], np.float32)  # the cue of the first observation

    for seed in range(20):
        ret, _, term, info = rollout(env, remember, seed=seed)
        assert term and info["success"], f"seed {seed}: remembering the cue must succeed"
        assert ret == pytest.approx(env.optimal_return()) == pytest.approx(9.8)


def test_cue_goal_memoryless_policies_succeed_for_at_most_one_goal():
    env = T.CueGoalEnv()
    rng = np.random.default_rng(0)
    for _ in range(50):  # random deterministic memoryless policies: tanh(w·obs + c)
        w, c = rng.normal(size=2) * 3, rng.normal() * 2

        def policy(history, w=w, c=c):
            return np.array([np.tanh(w @ history[-1] + c)], np.float32)

        wins = [rollout(env, policy, options={"goal": g})[3]["success"] for g in (-1, 1)]
        assert sum(wins) <= 1, f"memoryless policy w={w}, c={c} solved both goals"
    # Going straight to one end attains the bound: success 1/2, expected return -0.2.
    straight = [rollout(env, lambda h: np.array([1.0], np.float32), options={"goal": g})
                for g in (-1, 1)]
    assert [s[3]["success"] for s in straight] == [False, True]
    mean_return = np.mean([s[0] for s in straight])
    assert mean_return == pytest.approx(env.best_memoryless_return()) == pytest.approx(-0.2)


def test_cue_goal_draws_both_goals_from_the_seed():
    env = T.CueGoalEnv()
    goals = [env.reset(seed=s)[1]["goal"] for s in range(200)]
    assert 70 < goals.count(1) < 130, f"goal +1 drawn {goals.count(1)} of 200 times"


# ---------------------------------------------------------------- discrete chain (DQfD)


def test_discrete_chain_q_star_matches_value_iteration_and_optimal_policy():
    env, gamma = T.DiscreteChainEnv(8, goal=5), 0.9
    V = np.zeros(env.n_states)
    for _ in range(500):
        Q = np.zeros((env.n_states, 2))
        for s in range(env.n_states):
            if s == env.goal:
                continue
            for a in (0, 1):
                env.reset(options={"state": s})
                _, r, term, _, info = env.step(a)
                Q[s, a] = r + (0.0 if term else gamma * V[info["state"]])
        V = Q.max(axis=1)
    np.testing.assert_allclose(Q, env.q_star(gamma), atol=1e-10)
    for s in range(env.n_states):
        if s != env.goal:
            assert int(np.argmax(Q[s])) == env.optimal_action(s), f"state {s}"
    assert {env.optimal_action(s) for s in range(8) if s != 5} == {0, 1}, "policy not constant"


def test_discrete_chain_optimal_return_is_minus_distance_plus_one():
    env = T.DiscreteChainEnv(8, goal=5)
    for s in (0, 3, 7):
        ret, steps, term, _ = rollout(
            env, lambda h: env.optimal_action(int(np.argmax(h[-1]))), options={"state": s}
        )
        assert term and steps == abs(s - 5) and ret == -(abs(s - 5) - 1)


# ---------------------------------------------------------------- linear-quadratic (NAF)


def test_lqr_matches_riccati_iteration_and_simulated_return():
    env, gamma = T.LinearQuadraticEnv(max_episode_steps=900), 0.95
    K, P = env.lqr(gamma)
    p = 0.0  # scalar Riccati recursion by brute force
    for _ in range(5000):
        p = env.q + gamma * env.a**2 * p - (gamma * env.a * env.b * p) ** 2 / (
            env.r + gamma * env.b**2 * p
        )
    assert P == pytest.approx(p, rel=1e-9)

    def discounted(gain, x0=0.8):
        obs, _ = env.reset(options={"x": x0})
        total, disc = 0.0, 1.0
        for _ in range(env.max_episode_steps):
            u = np.clip(-gain * env._x, -4.0, 4.0)
            obs, r, _, trunc, _ = env.step(np.array([u]))
            total += disc * r
            disc *= gamma
            if trunc:
                break
        return total

    assert discounted(K) == pytest.approx(-P * 0.8**2, rel=1e-6)
    for dk in (-0.1, 0.1):
        assert discounted(K + dk) < discounted(K), f"gain K{dk:+} beat the LQR gain"
    xs = np.linspace(-1, 1, 5)
    us = np.linspace(-4, 4, 8001)
    q = env.q_star(xs[:, None], us[None, :], gamma)
    np.testing.assert_allclose(us[np.argmax(q, axis=1)], -K * xs, atol=1e-3)
    np.testing.assert_allclose(env.q_star(xs, -K * xs, gamma), -P * xs**2, rtol=1e-9)
    assert abs(K) * env.x0_max <= 4.0, "the default action bound must not bind at the start"


@pytest.mark.parametrize(
    ("env", "action", "match"),
    [
        (T.ChainEnv(), np.array([1.5]), "must lie in"),
        (T.CueGoalEnv(), np.array([np.nan]), "finite"),
        (T.DiscreteChainEnv(), 2, "0 or 1"),
        (T.LinearQuadraticEnv(), np.array([1.0, 2.0]), "shape"),
    ],
)
def test_bad_actions_are_rejected_not_clipped(env, action, match):
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)
