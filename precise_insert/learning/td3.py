"""TD3, the core's reference actor-critic; DDPG is a configuration of it.

Update (Fujimoto et al. 2018): target a' = clip(π'(s') + clip(ε, −c, c)),
ε ~ N(0, σ̃²), y = R + γ^m (1 − done) min_k Q'_k(s', a') on the sampled n-step
fields; critic loss Σ_k mean_i w_i (Q_k(s_i, a_i) − y_i)² with the PER weights
w; every ``policy_delay`` critic updates the actor maximises Q_1(s, π(s)) and
the targets move (Polyak τ). DDPG is :class:`DDPG` / :class:`DDPGConfig`, the
one spelling of it: TD3 with one critic, no target smoothing, no delay.

``td_target_bounds(batch) -> (lower, upper)`` (tensors shaped like y, or None)
clips y before the loss: the hook of seed 004's Qgraph bounds.

Actions: the actor's tanh output u ∈ [−1, 1]^A maps to the env's Box as
low + (u + 1)(high − low)/2; replay stores env-unit actions, so the critic
sees the action as stored. Exploration adds N(0, (σ·half-range)²) noise and
clips to the Box (the Box is the action's domain, not a silent repair).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch
from torch import nn

from precise_insert.learning.core import OffPolicyLearner, TargetSpec, UpdateResult
from precise_insert.learning.networks import Actor, Critic
from precise_insert.learning.replay import Batch

__all__ = ["DDPG", "TD3", "DDPGConfig", "TD3Config"]

Bounds = Callable[[Batch], tuple[torch.Tensor | None, torch.Tensor | None]]


@dataclass(frozen=True)
class TD3Config:
    """TD3 hyperparameters (defaults: the TD3 paper / SB3 defaults).

    Attributes:
        gamma: discount γ.
        tau: Polyak τ of the targets.
        actor_lr, critic_lr: Adam learning rates.
        hidden: hidden sizes of actor and critics.
        twin: two critics and the min over them (False: one critic).
        policy_delay: critic updates per actor/target update.
        target_noise: σ̃ of the target smoothing, in units of the half action range.
        target_noise_clip: c of the smoothing noise, same units.
        exploration_noise: σ of the Gaussian exploration noise, same units.
        n_step: n of the n-step target.
        preactivation_penalty: weight ρ of ρ·mean(z²) added to the actor
            loss, z the actor's tanh argument (0: plain TD3). Where Q's best
            action lies at the Box edge, −Q alone drives z without bound and
            the tanh saturates: its gradient (1 − tanh² z) vanishes and the
            actor can no longer follow a critic that changes its mind (e.g.
            one that learns a cue later). The penalty keeps z finite. Needs
            an actor with a ``preactivation`` method.
    """

    gamma: float = 0.99
    tau: float = 0.005
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    hidden: tuple[int, ...] = (256, 256)
    twin: bool = True
    policy_delay: int = 2
    target_noise: float = 0.2
    target_noise_clip: float = 0.5
    exploration_noise: float = 0.1
    n_step: int = 1
    preactivation_penalty: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {self.gamma!r}")
        if self.policy_delay < 1:
            raise ValueError(f"policy_delay must be >= 1, got {self.policy_delay!r}")
        for name in ("target_noise", "target_noise_clip", "exploration_noise",
                     "preactivation_penalty"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")



@dataclass(frozen=True)
class DDPGConfig(TD3Config):
    """DDPG hyperparameters: TD3's fields with the three DDPG switches fixed.

    One critic (``twin`` false), no target smoothing (``target_noise`` 0) and
    no delayed actor (``policy_delay`` 1); setting any of them otherwise is
    refused (use TD3). The defaults are seed 004's, the only seed paper that
    states DDPG's settings: two hidden layers of 100, critic lr 1e-3 with the
    actor at one tenth, τ = 1 (no target networks: the target is the online
    net of the previous update), γ = 0.99, Gaussian exploration 0.1 (in units
    of the half action range; the paper does not state it). An experiment that
    wants other settings states them (seed 001's DDPG baseline does).
    """

    twin: bool = False
    policy_delay: int = 1
    target_noise: float = 0.0
    hidden: tuple[int, ...] = (100, 100)
    actor_lr: float = 1e-4
    critic_lr: float = 1e-3
    tau: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.twin or self.policy_delay != 1 or self.target_noise != 0.0:
            raise ValueError(
                "ddpg fixes twin=false, policy_delay=1, target_noise=0 (one critic, no "
                f"smoothing, no delay; use td3), got twin={self.twin!r}, "
                f"policy_delay={self.policy_delay!r}, target_noise={self.target_noise!r}"
            )


class TD3(OffPolicyLearner):
    """TD3 / DDPG on a Box action space.

    Args:
        obs_dim: observation size D (after the core's base-action append).
        action_low, action_high: (A,) bounds of the stored action, env units.
        config: hyperparameters.
        actor, critics: modules to use instead of the default MLPs
            (actor: (B, D) → (B, A) in [−1, 1]; critic: (obs, action) → (B,)).
        td_target_bounds: optional TD-target clipping hook (module docstring).
    """

    name = "td3"

    def __init__(
        self,
        obs_dim: int,
        action_low: np.ndarray,
        action_high: np.ndarray,
        config: TD3Config | None = None,
        *,
        actor: nn.Module | None = None,
        critics: list[nn.Module] | None = None,
        td_target_bounds: Bounds | None = None,
    ) -> None:
        self.cfg = config or TD3Config()
        low = np.asarray(action_low, np.float32).reshape(-1)
        high = np.asarray(action_high, np.float32).reshape(-1)
        ok = low.shape == high.shape and np.all(np.isfinite(low) & np.isfinite(high) & (high > low))
        if not ok:
            raise ValueError(f"action bounds must be finite with high > low, got {low!r}, {high!r}")
        self.low, self.high = low, high
        self._scale = torch.from_numpy((high - low) / 2)
        self._mid = torch.from_numpy((high + low) / 2)
        a_dim = low.shape[0]
        self.gamma, self.n_step = self.cfg.gamma, self.cfg.n_step
        self.target = TargetSpec("polyak", tau=self.cfg.tau)
        self.actor = actor or Actor(obs_dim, a_dim, self.cfg.hidden)
        if self.cfg.preactivation_penalty > 0 and not hasattr(self.actor, "preactivation"):
            raise TypeError(f"preactivation_penalty={self.cfg.preactivation_penalty!r} needs an "
                            f"actor with a preactivation method; {type(self.actor).__name__} "
                            "has none")
        n_critics = 2 if self.cfg.twin else 1
        self.critics = nn.ModuleList(
            critics or [Critic(obs_dim, a_dim, self.cfg.hidden) for _ in range(n_critics)]
        )
        if len(self.critics) != n_critics:
            raise ValueError(f"twin={self.cfg.twin} needs {n_critics} critics, got {len(critics)}")
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critics_target = copy.deepcopy(self.critics).requires_grad_(False)
        # fused: Adam's update in one pass per tensor (2-4x cheaper than the for-loop on
        # CPU; the same formula, rounded differently: ~3e-8 apart after 50 steps)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=self.cfg.actor_lr,
                                          fused=True)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=self.cfg.critic_lr,
                                           fused=True)
        self.td_target_bounds = td_target_bounds
        self._critic_updates = 0
        self.obs_dim = obs_dim

    def scale(self, u: torch.Tensor) -> torch.Tensor:
        """Actor output in [−1, 1] → env units."""
        return self._mid + self._scale * u

    def act(self, obs, *, explore, step, rng) -> np.ndarray:
        with torch.no_grad():
            a = self.scale(self.actor(torch.as_tensor(obs, dtype=torch.float32)[None]))[0].numpy()
        if explore and self.cfg.exploration_noise > 0:
            noise = rng.normal(0.0, self.cfg.exploration_noise, a.shape) * self._scale.numpy()
            a = np.clip(a + noise, self.low, self.high)
        return a.astype(np.float32)

    def td_target(self, batch: Batch) -> torch.Tensor:
        """y (B,) with smoothing, twin min, n-step discount and the bounds hook."""
        with torch.no_grad():
            nxt = batch.nstep_next_obs
            u = self.actor_target(nxt)
            if self.cfg.target_noise > 0:
                eps = torch.randn_like(u) * self.cfg.target_noise
                u = u + eps.clamp(-self.cfg.target_noise_clip, self.cfg.target_noise_clip)
            a = self.scale(u.clamp(-1.0, 1.0))
            q = torch.stack([c(nxt, a) for c in self.critics_target]).min(dim=0).values
            y = batch.nstep_reward + batch.nstep_discount * (1.0 - batch.nstep_terminated) * q
            if self.td_target_bounds is not None:
                lower, upper = self.td_target_bounds(batch)
                if lower is not None:
                    y = torch.maximum(y, lower)
                if upper is not None:
                    y = torch.minimum(y, upper)
        return y

    def update(self, batch: Batch) -> UpdateResult:
        y = self.td_target(batch)
        qs = [c(batch.obs, batch.action) for c in self.critics]
        w = batch.weights
        critic_loss = sum((w * (q - y) ** 2).mean() for q in qs)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self._critic_updates += 1
        losses = {"critic": critic_loss.item()}
        delayed = self._critic_updates % self.cfg.policy_delay == 0
        if delayed:
            # The actor's step needs dQ/da only: with the critics' weights frozen autograd
            # skips their weight gradients (which the critic step would discard) and an
            # observation-only branch (the recurrent critic's LSTM) runs without a graph.
            # The actor's gradient is the same, bit for bit.
            frozen = [p for p in self.critics.parameters() if p.requires_grad]
            for p in frozen:
                p.requires_grad_(False)
            try:
                actor_loss = self._actor_loss(batch.obs)
                self.actor_opt.zero_grad(set_to_none=True)
                if actor_loss.requires_grad:  # else a frozen actor (s004_fig2's): no step
                    actor_loss.backward()
            finally:
                for p in frozen:
                    p.requires_grad_(True)
            self.actor_opt.step()
            losses["actor"] = actor_loss.item()
        td = (qs[0].detach() - y).numpy()
        return UpdateResult(losses, td_errors=td, update_targets=delayed)

    def _actor_loss(self, obs: torch.Tensor) -> torch.Tensor:
        """−mean Q_1(s, π(s)) plus the optional pre-activation penalty."""
        rho = self.cfg.preactivation_penalty
        if rho == 0:
            return -self.critics[0](obs, self.scale(self.actor(obs))).mean()
        z = self.actor.preactivation(obs)
        q = self.critics[0](obs, self.scale(torch.tanh(z)))
        return -q.mean() + rho * (z**2).mean()

    def target_pairs(self):
        return [(self.actor, self.actor_target), (self.critics, self.critics_target)]

    def modules(self):
        return {
            "actor": self.actor,
            "critics": self.critics,
            "actor_target": self.actor_target,
            "critics_target": self.critics_target,
            "actor_opt": self.actor_opt,
            "critic_opt": self.critic_opt,
        }

    def config(self):
        return {"obs_dim": self.obs_dim, **asdict(self.cfg)}

    def extra_state(self):
        return {"critic_updates": self._critic_updates}

    def load_extra_state(self, state):
        self._critic_updates = int(state["critic_updates"])


class DDPG(TD3):
    """DDPG: :class:`TD3` under a :class:`DDPGConfig` (one critic, no smoothing, no delay).

    Args: as :class:`TD3`; ``config`` must be a :class:`DDPGConfig`.
    """

    name = "ddpg"

    def __init__(self, obs_dim, action_low, action_high, config=None, **kwargs) -> None:
        cfg = config or DDPGConfig()
        if not isinstance(cfg, DDPGConfig):
            raise TypeError(f"config must be a DDPGConfig, got {type(cfg).__name__}")
        super().__init__(obs_dim, action_low, action_high, cfg, **kwargs)
