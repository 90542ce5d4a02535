"""NAF (seed 001): normalized advantage functions with the adaptive exploration of eqs 24–29.

Q(s, a) = V(s) − ½ (a − μ(s))ᵀ P(s) (a − μ(s)) with P = L Lᵀ
(:class:`~precise_insert.learning.networks.NafNetwork`). The target is
y = R + γ^m (1 − done) V'(s_{i+m}) (the terminal mask on the *n-step* end,
so a terminated step never bootstraps), the loss mean_i w_i (Q(s_i, a_i) − y_i)²
with the PER weights, priorities |Q − y| (eq 31), targets by Polyak τ = 0.001.

Actions are in the stored (residual) units [−1, 1]^A; the env scales them by
its residual limit and adds the GMR base (seed 001's a_t = a^μ_t + a^in_t).

Adaptive exploration (eqs 24–29), :class:`AdaptiveExploration`:
a^μ = Γ(μ(s) + N(δ, σ² I)), with after every step, from the incremental
reward Δr = r − r^in (eq 25, r^in the reward the action without exploration
would have earned, supplied by ``baseline_reward``):

- eq 27: δ_t = δ_{t−1} − κ tanh(Δr) (the paper's (e^x − e^−x)/(e^x + e^−x));
- eq 28 as printed, σ_t = ξ·(1 − e^−Δr)/(1 + e^−Δr)·σ_{t−1}, would make σ negative
  for Δr < 0 and shrink it at every step whatever the reward, contradicting the
  paper's own sentence ("the exploration range is decreased … when the agent
  receives high reward … increased … when the agent receives small reward").
  We read it as the multiplicative update that sentence describes:
  σ_t = σ_{t−1}·(1 − ξ tanh(Δr/2)), which shrinks σ for Δr > 0, grows it for
  Δr < 0, and is the printed factor in (1 − ξ·…) form. σ is kept in
  [σ_min, σ_max] and |δ| ≤ δ_max (design bounds, documented, not input repair);
- episode continuity (the j ≠ 1, t = 1 cases): δ and σ carry over between
  episodes; they start at 0 and σ0;
- eq 29: Γ saturates each entry of a^μ at ±a_m (the paper writes a_m for the
  upper case; the symmetric reading keeps the sign).

Without ``baseline_reward`` Δr = 0 and the noise is a fixed N(0, σ0²). Seed 001's
r^in (eq 26 + the fuzzy reward) is
:class:`~precise_insert.learning.naf_exploration.FuzzyBaselineReward`; a
``baseline_reward`` with a ``reset(info)`` method is reset at every episode
start with the reset info.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch

from precise_insert.learning.core import OffPolicyLearner, TargetSpec, UpdateResult
from precise_insert.learning.networks import NafNetwork
from precise_insert.learning.replay import Batch

__all__ = ["NAF", "AdaptiveExploration", "NAFConfig"]


@dataclass(frozen=True)
class NAFConfig:
    """NAF hyperparameters (defaults: seed 001).

    Attributes:
        gamma: discount γ.
        lr: Adam learning rate.
        tau: Polyak τ of the target network.
        hidden: torso sizes (64-64 ReLU).
        n_step: n of the target.
        log_diag_clamp: c of exp(clamp(·, −c, c)) on L's diagonal.
        sigma0: initial exploration σ (action units).
        kappa: κ of eq 27.
        xi: ξ of eq 28.
        action_max: a_m of the saturation eq 29, in (0, 1].
        sigma_min, sigma_max: bounds of σ; delta_max: bound of |δ|.
    """

    gamma: float = 0.98
    lr: float = 1e-3
    tau: float = 0.001
    hidden: tuple[int, ...] = (64, 64)
    n_step: int = 1
    log_diag_clamp: float = 5.0
    sigma0: float = 0.3
    kappa: float = 0.8
    xi: float = 0.95
    action_max: float = 1.0
    sigma_min: float = 0.01
    sigma_max: float = 1.0
    delta_max: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.action_max <= 1.0:
            raise ValueError(f"action_max must lie in (0, 1], got {self.action_max!r}")
        if not 0.0 <= self.xi < 1.0:
            raise ValueError(f"xi must lie in [0, 1), got {self.xi!r}")
        if not 0 < self.sigma_min <= self.sigma0 <= self.sigma_max:
            raise ValueError(
                f"need 0 < sigma_min <= sigma0 <= sigma_max, got "
                f"{self.sigma_min!r}, {self.sigma0!r}, {self.sigma_max!r}"
            )


class AdaptiveExploration:
    """Seed 001's exploration state δ, σ (see the module docstring)."""

    def __init__(self, cfg: NAFConfig) -> None:
        self.cfg = cfg
        self.delta = 0.0
        self.sigma = cfg.sigma0

    def perturb(self, mu: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Γ(μ + N(δ, σ² I)) (eqs 24, 29)."""
        a = mu + rng.normal(self.delta, self.sigma, mu.shape)
        m = self.cfg.action_max
        return np.where(np.abs(a) <= m, a, np.sign(a) * m).astype(np.float32)

    def update(self, delta_r: float) -> None:
        """Eqs 27–28 with the incremental reward Δr."""
        if not math.isfinite(delta_r):
            raise ValueError(f"incremental reward must be finite, got {delta_r!r}")
        c = self.cfg
        self.delta = float(np.clip(self.delta - c.kappa * math.tanh(delta_r),
                                   -c.delta_max, c.delta_max))
        self.sigma = float(np.clip(self.sigma * (1.0 - c.xi * math.tanh(delta_r / 2.0)),
                                   c.sigma_min, c.sigma_max))


class NAF(OffPolicyLearner):
    """NAF over actions in [−1, 1]^A.

    Args:
        obs_dim: observation size D.
        action_dim: A.
        config: hyperparameters.
        network: a NafNetwork-like module to use instead of the default.
        baseline_reward: ``f(action, reward, info) -> r^in`` for eq 25 (None = fixed noise).
    """

    name = "naf"

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        config: NAFConfig | None = None,
        *,
        network: torch.nn.Module | None = None,
        baseline_reward: Callable[[np.ndarray, float, dict], float] | None = None,
    ) -> None:
        self.cfg = c = config or NAFConfig()
        self.obs_dim, self.action_dim = int(obs_dim), int(action_dim)
        self.net = network or NafNetwork(obs_dim, action_dim, c.hidden, c.log_diag_clamp)
        self.net_target = copy.deepcopy(self.net).requires_grad_(False)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=c.lr)
        self.gamma, self.n_step = c.gamma, c.n_step
        self.target = TargetSpec("polyak", tau=c.tau)
        self.exploration = AdaptiveExploration(c)
        self.baseline_reward = baseline_reward

    def mu(self, obs: np.ndarray) -> np.ndarray:
        """μ(s) (A,) at one observation (D,)."""
        with torch.no_grad():
            mu, _, _ = self.net.heads(torch.as_tensor(obs, dtype=torch.float32).reshape(1, -1))
        return mu[0].numpy()

    def act(self, obs, *, explore, step, rng) -> np.ndarray:
        mu = self.mu(obs)
        return self.exploration.perturb(mu, rng) if explore else mu.astype(np.float32)

    def start_episode(self, info=None) -> None:
        reset = getattr(self.baseline_reward, "reset", None)
        if reset is not None:
            reset(info if info is not None else {})

    def observe(self, action, reward, info) -> None:
        if self.baseline_reward is not None:
            self.exploration.update(reward - float(self.baseline_reward(action, reward, info)))

    def log_values(self) -> dict[str, float]:
        """δ and σ of the exploration noise (eqs 27–28) at the episode's end."""
        return {"delta": self.exploration.delta, "sigma": self.exploration.sigma}

    def update(self, batch: Batch) -> UpdateResult:
        with torch.no_grad():
            _, v_next, _ = self.net_target.heads(batch.nstep_next_obs)
            y = batch.nstep_reward + batch.nstep_discount * (1.0 - batch.nstep_terminated) * v_next
        q = self.net(batch.obs, batch.action)
        loss = (batch.weights * (q - y) ** 2).mean()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        return UpdateResult({"q": loss.item()}, td_errors=(q.detach() - y).numpy())

    def target_pairs(self):
        return [(self.net, self.net_target)]

    def modules(self):
        return {"net": self.net, "net_target": self.net_target, "opt": self.opt}

    def config(self):
        return {"obs_dim": self.obs_dim, "action_dim": self.action_dim, **asdict(self.cfg)}

    def extra_state(self):
        return {"delta": self.exploration.delta, "sigma": self.exploration.sigma}

    def load_extra_state(self, state):
        self.exploration.delta = float(state["delta"])
        self.exploration.sigma = float(state["sigma"])
