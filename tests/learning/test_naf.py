"""NAF: the quadratic form, adaptive exploration, and a 1-D linear-quadratic problem (training)."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from precise_insert.learning.core import LoopConfig, OffPolicyTrainer, seed_everything
from precise_insert.learning.naf import NAF, AdaptiveExploration, NAFConfig
from precise_insert.learning.networks import NafNetwork
from precise_insert.learning.replay import PrioritySpec, ReplayBuffer


def test_naf_q_is_the_quadratic_form_with_positive_definite_p():
    torch.manual_seed(0)
    net = NafNetwork(4, 3, (16, 16))
    obs, act = torch.randn(9, 4), torch.rand(9, 3) * 2 - 1
    with torch.no_grad():
        mu, v, P = net.heads(obs)
        q = net(obs, act)
    for i in range(9):
        d = (act[i] - mu[i]).numpy().astype(np.float64)
        want = v[i].item() - 0.5 * d @ P[i].numpy().astype(np.float64) @ d
        assert q[i].item() == pytest.approx(want, rel=1e-4, abs=1e-5)
        assert np.all(np.linalg.eigvalsh(P[i].numpy()) > 0), "P is not positive definite"
    huge = net(obs * 1e6, act)  # the clamped exp diagonal keeps P finite
    assert torch.all(torch.isfinite(huge)), "NAF Q is not finite for large inputs"


def test_adaptive_exploration_follows_the_incremental_reward():
    cfg = NAFConfig(sigma0=0.2, kappa=0.8, xi=0.95, action_max=0.5, delta_max=0.3)
    ex = AdaptiveExploration(cfg)
    ex.update(1.0)  # exploration paid off: σ shrinks, δ moves by −κ tanh(Δr)
    assert ex.sigma == pytest.approx(0.2 * (1 - 0.95 * np.tanh(0.5)))
    assert ex.delta == pytest.approx(-0.3)  # −0.8·tanh(1) = −0.61 bounded at δ_max
    ex.update(-2.0)  # it did not: σ grows
    assert ex.sigma > 0.2 * (1 - 0.95 * np.tanh(0.5))
    a = ex.perturb(np.zeros(1000), np.random.default_rng(0))
    assert np.all(np.abs(a) <= 0.5) and np.any(np.abs(a) == 0.5), "eq 29 saturation"
    with pytest.raises(ValueError, match="incremental reward"):
        ex.update(float("nan"))


# ---------------------------------------------------------------- 1-D LQ problem
A_, B_, QC, RC, GAMMA, U_MAX, HORIZON = 1.0, 0.5, 1.0, 1.0, 0.9, 1.0, 10


def lqr_p():
    """Discounted Riccati fixed point P of x' = a x + b u, cost q x² + r u²."""
    p = QC
    for _ in range(2000):
        p = QC + GAMMA * A_**2 * p - (GAMMA * A_ * B_ * p) ** 2 / (RC + GAMMA * B_**2 * p)
    return p


class LQ(gym.Env):
    """x' = a x + b u (u = U_MAX·action), reward −(q x² + r u²); x0 ~ U(−1, 1); time limit."""

    observation_space = gym.spaces.Box(-10, 10, (1,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = float(self.np_random.uniform(-1, 1)), 0
        return np.array([self.x], np.float32), {}

    def step(self, action):
        u = U_MAX * float(np.asarray(action).reshape(-1)[0])
        r = -(QC * self.x**2 + RC * u**2)
        self.x = A_ * self.x + B_ * u
        self.t += 1
        return np.array([self.x], np.float32), r, False, self.t >= HORIZON, {}


def discounted_cost(policy, x0, steps=200):
    x, cost = x0, 0.0
    for k in range(steps):
        u = U_MAX * policy(x)
        cost += GAMMA**k * (QC * x**2 + RC * u**2)
        x = A_ * x + B_ * u
    return cost


@pytest.mark.training
def test_naf_learns_the_analytic_lq_q_function_and_near_lqr_cost():
    torch.set_num_threads(1)
    seeds = seed_everything(0)
    learner = NAF(1, 1, NAFConfig(gamma=GAMMA, tau=0.005, sigma0=0.3))
    buf = ReplayBuffer(20000, (1,), (1,), rng=seeds.buffer_rng, priority=PrioritySpec(alpha=0.6))
    loop = LoopConfig(learning_starts=500, random_steps=500, batch_size=64)
    # measured: 10k steps give 0.4 % RMS Q error and +0.14 % cost over LQR (horizon 30 with
    # σ0 = 0.5 left the states wander to |x| ~ 4 and gave 14 % / +27 % at 8k steps)
    OffPolicyTrainer(LQ(), learner, buf, loop, seeds=seeds).learn(10000)
    P = lqr_p()
    K = GAMMA * A_ * B_ * P / (RC + GAMMA * B_**2 * P)
    xs, us = np.meshgrid(np.linspace(-1, 1, 21), np.linspace(-0.6, 0.6, 21))
    q_true = -(QC * xs**2 + RC * (U_MAX * us) ** 2 + GAMMA * P * (A_ * xs + B_ * U_MAX * us) ** 2)
    with torch.no_grad():
        q_naf = learner.net(torch.tensor(xs.reshape(-1, 1), dtype=torch.float32),
                            torch.tensor(us.reshape(-1, 1), dtype=torch.float32)).numpy()
    err = np.sqrt(np.mean((q_naf - q_true.reshape(-1)) ** 2)) / np.ptp(q_true)
    assert err < 0.05, f"NAF Q differs from the analytic quadratic by {err:.1%} of its range"
    x0 = np.linspace(-1, 1, 11)
    lqr = sum(discounted_cost(lambda x: -K * x / U_MAX, x) for x in x0)
    naf = sum(discounted_cost(lambda x: float(learner.mu(np.array([x], np.float32))[0]), x)
              for x in x0)
    assert naf <= 1.05 * lqr, f"NAF cost {naf:.4f} vs LQR {lqr:.4f} ({naf / lqr - 1:+.1%})"
