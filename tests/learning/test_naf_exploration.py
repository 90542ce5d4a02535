"""Seed 001's r^in (eq 26 + the fuzzy reward eq 23) and NAF's adaptive exploration driven by it."""

import math

import numpy as np
import pytest

from precise_insert.learning.naf import NAF, NAFConfig
from precise_insert.learning.naf_exploration import (
    FuzzyBaselineConfig,
    FuzzyBaselineReward,
    interpolated_force,
)
from precise_insert.rewards import FuzzyRewardParams, fuzzy_reward, hierarchical_reward

FUZZY = FuzzyRewardParams()


def _info(f_radial, d_z, feed_commanded, feed_base, **extra):
    return {"f_radial": f_radial, "d_z": d_z, "feed_commanded": feed_commanded,
            "feed_base": feed_base, **extra}


def test_eq26_on_hand_computed_numbers():
    # f_{t-1} = 10 mN, f_t = 20 mN, a_in = 30 µm, a_t = 40 µm: 10 + 0.75·10 = 17.5 mN
    f_r, ratio = interpolated_force(0.010, 0.020, 30e-6, 40e-6, feed_eps=1e-8)
    assert ratio == pytest.approx(0.75) and f_r == pytest.approx(0.0175, abs=1e-15), (f_r, ratio)
    # residual reverses part of the change: a_in = 30 µm, a_t = 10 µm, force fell 20 -> 10 mN:
    # 20 + 3·(−10) = −10 mN, a force magnitude cannot be negative: clipped to 0
    f_r, ratio = interpolated_force(0.020, 0.010, 30e-6, 10e-6, feed_eps=1e-8)
    assert ratio == pytest.approx(3.0) and f_r == 0.0
    # a_t ≈ 0 (|a_t| <= feed_eps): no slope to scale, ratio 1, f_r = f_t, nothing divides by ~0
    for tiny in (0.0, 5e-9, -1e-8):
        f_r, ratio = interpolated_force(0.010, 0.020, 30e-6, tiny, feed_eps=1e-8)
        assert (f_r, ratio) == (0.020, 1.0), f"a_t = {tiny}: got f_r {f_r}, ratio {ratio}"
    with pytest.raises(ValueError, match="feed_executed"):
        interpolated_force(0.01, 0.02, 30e-6, float("nan"), feed_eps=1e-8)


def _phi_by_hand(f_r, d_z):
    """Φ of the default fuzzy system written out: triangles at (0, 15, 30) mN x (0, 200, 400) µm."""
    def tri(x, peaks):
        x = min(max(x, peaks[0]), peaks[-1])
        return [max(0.0, 1 - abs(x - p) / (peaks[1] - peaks[0])) for p in peaks]
    mu_f, mu_d = tri(f_r, (0.0, 0.015, 0.030)), tri(d_z, (0.0, 200e-6, 400e-6))
    rules = ((-0.50, -0.25, 0.00), (-0.50, -0.50, -0.75), (-0.75, -1.00, -1.00))
    num = den = 0.0
    for i in range(3):
        for j in range(3):
            z = min(mu_f[i], mu_d[j])
            num, den = num + z * rules[i][j], den + z
    return num / den


def test_r_in_is_the_fuzzy_reward_at_the_interpolated_force_and_scaled_feed():
    b = FuzzyBaselineReward(FUZZY)
    b.reset({"f_radial": 0.010})
    r_in = b(np.zeros(3), -0.3, _info(0.020, 20e-6, 40e-6, 30e-6))
    # f_r = 17.5 mN (eq 26), d_z^in = 0.75 · 20 µm = 15 µm
    assert b.last["f_r"] == pytest.approx(0.0175) and b.last["d_z_in"] == pytest.approx(15e-6)
    assert r_in == pytest.approx(float(fuzzy_reward(0.0175, 15e-6, FUZZY)), abs=1e-12)
    assert r_in == pytest.approx(_phi_by_hand(0.0175, 15e-6), abs=1e-12)
    assert r_in == pytest.approx(-0.65416667 / 1.15, abs=1e-6)  # ζ-weighted mean, by hand
    # the next step starts from this step's force (20 mN), not from the reset's
    r2 = b(np.zeros(3), -0.3, _info(0.030, 10e-6, 20e-6, 10e-6))
    assert b.last["f_r"] == pytest.approx(0.025) and r2 == pytest.approx(
        _phi_by_hand(0.025, 5e-6), abs=1e-12)
    # "commanded": d_z^in is the base feed itself (eq 26 as printed)
    c = FuzzyBaselineReward(FUZZY, FuzzyBaselineConfig(d_z="commanded"))
    c.reset({"f_radial": 0.010})
    assert c(None, 0.0, _info(0.020, 20e-6, 40e-6, 30e-6)) == pytest.approx(
        _phi_by_hand(0.0175, 30e-6), abs=1e-12)


def test_zero_residual_gives_r_in_equal_to_the_env_reward_and_zero_feed_is_guarded():
    b = FuzzyBaselineReward(FUZZY)
    b.reset({"f_radial": 0.004})
    for f, d_z in [(0.006, 12e-6), (0.011, 3e-6), (0.008, -2e-6)]:
        r = float(hierarchical_reward(f, d_z, 2, False))  # what the env pays for this step
        r_in = b(np.zeros(3), r, _info(f, d_z, 25e-6, 25e-6))  # a_t = a_in: no exploration
        assert r_in == pytest.approx(r, abs=1e-15), f"Δr = {r - r_in} with a zero residual"
    r_in = b(np.zeros(3), 0.0, _info(0.009, 1e-6, 0.0, 25e-6))  # a_t = 0
    assert math.isfinite(r_in) and b.last["ratio"] == 1.0
    assert r_in == pytest.approx(float(fuzzy_reward(0.009, 1e-6, FUZZY)))


def test_builder_misuse_and_simulator_failure():
    b = FuzzyBaselineReward(FUZZY)
    with pytest.raises(RuntimeError, match="reset"):
        b(None, 0.0, _info(0.01, 1e-6, 1e-6, 1e-6))
    with pytest.raises(ValueError, match="f_radial"):
        b.reset({})
    b.reset({"f_radial": 0.0})
    with pytest.raises(ValueError, match="feed_base"):
        b(None, 0.0, {"f_radial": 0.01, "d_z": 0.0, "feed_commanded": 1e-6})
    # a failed step has no readings: r^in = r, so Δr = 0
    assert b(None, -1.0, {"truncation_reason": "simulator_failure"}) == -1.0
    with pytest.raises(ValueError, match="feed_eps"):
        FuzzyBaselineConfig(feed_eps=0.0).validate()
    with pytest.raises(ValueError, match="d_z"):
        FuzzyBaselineConfig(d_z="measured").validate()
    with pytest.raises(TypeError, match="fuzzy"):
        FuzzyBaselineReward(None)


def test_sustained_positive_incremental_reward_shrinks_sigma_and_moves_delta_by_eqs_27_28():
    cfg = NAFConfig(sigma0=0.3, kappa=0.8, xi=0.95, delta_max=10.0, sigma_min=1e-3)
    naf = NAF(4, 3, cfg, baseline_reward=FuzzyBaselineReward(FUZZY))
    naf.start_episode({"f_radial": 0.012})
    # steps where the executed action earned more than the base would have (r > r^in)
    steps = [(0.010, 30e-6, 40e-6, 20e-6, -0.20), (0.009, 35e-6, 40e-6, 30e-6, -0.25),
             (0.008, 30e-6, 36e-6, 30e-6, -0.30), (0.008, 38e-6, 40e-6, 20e-6, -0.10)]
    delta, sigma, f_prev = 0.0, 0.3, 0.012
    deltas, sigmas = [], []
    for f, d_z, a_t, a_in, r in steps:
        naf.observe(np.zeros(3, np.float32), r, _info(f, d_z, a_t, a_in))
        ratio = a_in / a_t
        r_in = _phi_by_hand(max(0.0, f_prev + ratio * (f - f_prev)), ratio * d_z)
        dr = r - r_in
        assert dr > 0, f"test data: Δr = {dr} should be > 0"
        delta = delta - 0.8 * math.tanh(dr)                      # eq 27
        sigma = sigma * (1 - 0.95 * math.tanh(dr / 2))           # eq 28 (our reading)
        f_prev = f
        assert naf.exploration.delta == pytest.approx(delta, abs=1e-12)
        assert naf.exploration.sigma == pytest.approx(sigma, abs=1e-12)
        deltas.append(naf.exploration.delta)
        sigmas.append(naf.exploration.sigma)
    assert all(np.diff([0.0, *deltas]) < 0), f"δ must fall with Δr > 0: {deltas}"
    assert all(np.diff([0.3, *sigmas]) < 0), f"σ must shrink with Δr > 0: {sigmas}"
    # episode continuity (j != 1, t = 1): δ, σ carry over into the next episode
    naf.start_episode({"f_radial": 0.0})
    assert (naf.exploration.delta, naf.exploration.sigma) == (deltas[-1], sigmas[-1])


def test_without_a_baseline_the_noise_stays_fixed():
    naf = NAF(4, 3, NAFConfig(sigma0=0.3))
    naf.start_episode({"f_radial": 0.01})
    naf.observe(np.zeros(3, np.float32), 1.0, _info(0.02, 1e-6, 1e-6, 1e-6))
    assert (naf.exploration.delta, naf.exploration.sigma) == (0.0, 0.3)


# ---------------------------------------------------------------- wired runs on Insertion-v0
FAST_PIN = ["peg.num_pins=1", "robot.standoff=5e-5", "insertion_depth=3e-4"]


def _gmr_file(tmp_path):
    """A one-Gaussian GMR: 20 µm down per step, steps away from the radial force (1e-5 m/N)."""
    from precise_insert.policies.gmr import GmrPolicy

    gain = 1e-5
    B = np.diag([-gain, -gain, gain])
    cov = np.block([[B @ B.T + 1e-14 * np.eye(3), B], [B.T, np.eye(3)]])
    policy = GmrPolicy.from_mixture(weights=[1.0], means=[[0, 0, -20e-6, 0, 0, 0]],
                                    covariances=[cov], dim_a=3)
    return str(policy.save(tmp_path / "gmr.npz"))


def test_train_naf_wires_r_in_only_with_the_hierarchical_reward(tmp_path):
    from precise_insert.learning.runs import RunSpec, build_run

    path = _gmr_file(tmp_path)
    run = build_run(RunSpec(algorithm="naf", gmr_policy=path, max_episode_steps=3),
                    with_buffer=False)
    assert run.env.unwrapped.config.reward == "hierarchical", "naf's default is seed 001's"
    assert isinstance(run.learner.baseline_reward, FuzzyBaselineReward)
    assert run.learner.baseline_reward.fuzzy == run.env.unwrapped.reward_function.params.fuzzy
    run.env.close()
    sparse = build_run(RunSpec(algorithm="naf", gmr_policy=path, max_episode_steps=3,
                               reward="sparse"), with_buffer=False)
    assert sparse.learner.baseline_reward is None, "with another reward Δr must stay 0"
    sparse.env.close()


@pytest.mark.training
def test_wired_naf_run_on_pin_header_changes_its_exploration_state(tmp_path):
    import torch

    from precise_insert.learning.runs import RunSpec, build_run

    torch.set_num_threads(1)
    spec = RunSpec(algorithm="naf", scenario="pin_header", overrides=FAST_PIN, seed=0,
                   gmr_policy=_gmr_file(tmp_path), max_episode_steps=12,
                   loop={"learning_starts": 16, "batch_size": 16})
    run = build_run(spec)
    seen = []
    baseline = run.learner.baseline_reward
    observe = run.learner.observe

    def spy(action, reward, info):
        observe(action, reward, info)
        seen.append((reward, dict(baseline.last), run.learner.exploration.delta,
                     run.learner.exploration.sigma))

    run.learner.observe = spy
    run.trainer(None).learn(24)
    assert len(seen) == 24
    r_in = np.array([s[1]["r_in"] for s in seen])
    dr = np.array([s[0] for s in seen]) - r_in
    assert np.all(np.isfinite(dr)) and np.all((r_in >= -1) & (r_in <= 0)), r_in
    assert np.count_nonzero(np.abs(dr) > 1e-9) >= 5, f"Δr is (almost) always 0: {dr}"
    ex, cfg = run.learner.exploration, run.learner.cfg
    assert ex.delta != 0.0 and ex.sigma != cfg.sigma0, (ex.delta, ex.sigma)
    assert len({s[3] for s in seen}) > 5, "σ did not change from step to step"
    print("Δr:", np.round(dr, 3), "δ:", round(ex.delta, 4), "σ:", round(ex.sigma, 4))
    run.env.close()


def test_progress_rows_log_delta_and_sigma_at_each_episode_end(tmp_path):
    """A constant Δr = +0.5 per step: after n steps δ = −n·κ·tanh(0.5) (within its bound) and
    σ = σ0·(1 − ξ·tanh(0.25))^n; each progress row must carry the values at its episode's end."""
    import gymnasium as gym
    import torch

    from precise_insert.learning.core import LoopConfig, OffPolicyTrainer, seed_everything
    from precise_insert.learning.progress import read_progress
    from precise_insert.learning.replay import ReplayBuffer

    torch.set_num_threads(1)
    seeds = seed_everything(0)
    env = gym.wrappers.RescaleAction(gym.make("Pendulum-v1", max_episode_steps=3),
                                      np.float32(-1.0), np.float32(1.0))
    cfg = NAFConfig(hidden=(8, 8), sigma0=0.3, kappa=0.1, xi=0.5, delta_max=10.0)
    naf = NAF(3, 1, cfg, baseline_reward=lambda action, reward, info: reward - 0.5)
    buf = ReplayBuffer(100, (3,), (1,), rng=seeds.buffer_rng)
    loop = LoopConfig(learning_starts=1000, batch_size=4)
    OffPolicyTrainer(env, naf, buf, loop, seeds=seeds, out_dir=tmp_path).learn(6)
    rows = read_progress(tmp_path / "progress.csv")
    assert [r["learner_value_names"] for r in rows] == ["delta;sigma"] * 2, rows
    for row in rows:
        n = int(row["steps"])
        delta, sigma = (float(v) for v in row["learner_values"].split(";"))
        assert delta == pytest.approx(-n * 0.1 * math.tanh(0.5), rel=1e-12), (n, delta)
        assert sigma == pytest.approx(0.3 * (1 - 0.5 * math.tanh(0.25)) ** n, rel=1e-12), (n, sigma)
