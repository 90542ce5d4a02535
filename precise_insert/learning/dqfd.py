"""DQfD (seed 000): prioritized dueling (LSTM) double DQN pretrained on demonstrations.

Loss on a prioritized batch with importance weights w (Hester et al. 2018, as
seed 000 uses it):

    J = J_DQ + λ_n·J_n + λ1·J_E + λ2·‖θ‖²

- J_DQ = mean_i w_i (Q(s_i, a_i) − y_i)², y = r + γ(1 − term) Q'(s', argmax_a Q(s', a))
  (double DQN: the online net picks, the target net evaluates);
- J_n the same with the n-step return and γ^m bootstrap at s_{i+m};
- J_E = mean over demonstration samples of
  w_i [max_a (Q(s_i, a) + l(a_E, a)) − Q(s_i, a_E)], l = margin (0.8) for a ≠ a_E, 0 else;
- λ2‖θ‖² over the online weights (explicit L2, not Adam's decoupled decay).

Priorities are |δ| of the one-step TD error (the buffer adds ε and the
demonstration bonus ε_d). The target net is a hard copy every τ = 500 updates.
Pretraining is :attr:`LoopConfig.pretrain_updates` updates on the demonstration
partition alone (k = 8000 in seed 000); interaction then keeps the partition.

With ``torso="lstm"`` the Q-network is seed 000's LSTM (h = 20) over the last
``seq_len`` observations, fed the replay's history windows; ``torso="mlp"``
is a feed-forward dueling net (used by the chain-MDP tests).
"""

from __future__ import annotations

import copy
from dataclasses import asdict, dataclass

import numpy as np
import torch

from precise_insert.learning.core import (
    LinearSchedule,
    OffPolicyLearner,
    TargetSpec,
    UpdateResult,
)
from precise_insert.learning.networks import LstmQNetwork, MlpQNetwork
from precise_insert.learning.replay import Batch

__all__ = ["DQfD", "DQfDConfig", "epsilon_steps_for"]

EPSILON_FRACTION = 0.8
"""Default share of a run's env steps over which ε decays (the rest at ε_end)."""


def epsilon_steps_for(total_steps: int, fraction: float = EPSILON_FRACTION) -> int:
    """``DQfDConfig.epsilon_steps`` that spans ``fraction`` of a run of ``total_steps``.

    Seed 000 decays ε from 1.0 to 0.1 over its training run; with this value
    ε reaches ``epsilon_end`` at step ⌊fraction·T⌋ and the last
    (1 − fraction)·T steps act at ``epsilon_end`` (the learner sees env step
    0 … T − 1, so ε(T − 1) = ``epsilon_end`` for any fraction ≤ 1).

    Args:
        total_steps: T, the run's env steps (>= 1).
        fraction: share of T over which ε decays, in (0, 1].

    Returns:
        epsilon_steps in [0, T − 1] (0 for T = 1: ε is ``epsilon_end`` throughout).
    """
    if isinstance(total_steps, bool) or not isinstance(total_steps, int) or total_steps < 1:
        raise ValueError(f"total_steps must be an integer >= 1, got {total_steps!r}")
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must lie in (0, 1], got {fraction!r}")
    return max(0, min(total_steps - 1, int(fraction * total_steps)))


@dataclass(frozen=True)
class DQfDConfig:
    """DQfD hyperparameters (defaults: seed 000, DQfD paper where seed 000 is silent).

    Attributes:
        gamma: discount γ (seed 000: 0.5).
        n_step: n of J_n (DQfD: 10).
        lambda_n: weight of J_n.
        lambda_e: λ1 of the large-margin loss J_E.
        lambda_l2: λ2 of the L2 term.
        margin: l(a_E, a) for a ≠ a_E.
        lr: Adam learning rate.
        adam_eps: Adam ε (seed 000: 1e-6).
        target_period: τ, updates between hard target copies.
        epsilon_start, epsilon_end: ε-greedy from ``epsilon_start`` to ``epsilon_end``
            (seed 000: 1.0 → 0.1, "progressively" over its E_m = 200 episodes).
        epsilon_steps: env steps over which ε falls linearly, then stays at
            ``epsilon_end``. The default 2000 suits a run of a few thousand
            steps; it must not exceed the run's budget, or ε never reaches its
            end (a 400-step run would stop at ε = 0.82 and train on near-random
            actions). Size it from the run with :func:`epsilon_steps_for`.
        torso: "lstm" or "mlp".
        lstm_hidden: h of the LSTM (seed 000: 20).
        seq_len: history length L fed to the LSTM.
        mlp_hidden: hidden sizes of the "mlp" torso.
        double_q: bootstrap with double DQN's Q_target(s', argmax_a Q(s', a)) (DQfD's
            choice, the default); False: DQN's max_a Q_target(s', a), one forward
            pass fewer per target (the like-for-like comparison with SB3's DQN).
    """

    gamma: float = 0.5
    n_step: int = 10
    lambda_n: float = 1.0
    lambda_e: float = 1.0
    lambda_l2: float = 1e-4
    margin: float = 0.8
    lr: float = 1e-3
    adam_eps: float = 1e-6
    target_period: int = 500
    epsilon_start: float = 1.0
    epsilon_end: float = 0.1
    epsilon_steps: int = 2000
    torso: str = "lstm"
    lstm_hidden: int = 20
    seq_len: int = 8
    mlp_hidden: tuple[int, ...] = (64, 64)
    double_q: bool = True

    def __post_init__(self) -> None:
        if self.torso not in ("lstm", "mlp"):
            raise ValueError(f"torso must be 'lstm' or 'mlp', got {self.torso!r}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {self.gamma!r}")
        if self.margin < 0:
            raise ValueError(f"margin must be >= 0, got {self.margin!r}")
        for name in ("epsilon_start", "epsilon_end"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {getattr(self, name)!r}")
        if not isinstance(self.double_q, bool):
            raise TypeError(f"double_q must be a bool, got {self.double_q!r}")


class DQfD(OffPolicyLearner):
    """DQfD on a Discrete action space of ``n_actions`` actions.

    Args:
        obs_dim: observation size D.
        n_actions: number of discrete actions.
        config: hyperparameters.
        q_net: a Q-network to use instead of the configured one.
    """

    name = "dqfd"

    def __init__(
        self,
        obs_dim: int,
        n_actions: int,
        config: DQfDConfig | None = None,
        *,
        q_net: torch.nn.Module | None = None,
    ) -> None:
        self.cfg = c = config or DQfDConfig()
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        if q_net is None:
            q_net = (
                LstmQNetwork(obs_dim, n_actions, c.lstm_hidden)
                if c.torso == "lstm"
                else MlpQNetwork(obs_dim, n_actions, c.mlp_hidden)
            )
        self.q = q_net
        self.recurrent = bool(getattr(q_net, "recurrent", False))
        self.q_target = copy.deepcopy(q_net).requires_grad_(False)
        # fused: Adam's update in one pass per tensor (as TD3's, see there)
        self.opt = torch.optim.Adam(self.q.parameters(), lr=c.lr, eps=c.adam_eps, fused=True)
        self.gamma, self.n_step = c.gamma, c.n_step
        self.seq_len = c.seq_len if self.recurrent else None
        self.target = TargetSpec("hard", period=c.target_period)
        self.epsilon = LinearSchedule(c.epsilon_start, c.epsilon_end, c.epsilon_steps)

    # ------------------------------------------------------------------ acting
    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(s, ·) at one observation (D,) or history (T, D) → (n_actions,)."""
        x = torch.as_tensor(np.asarray(obs, np.float32))
        with torch.no_grad():
            if self.recurrent:
                seq = x.reshape(1, -1, self.obs_dim)
                return self.q(seq, torch.tensor([seq.shape[1]]))[0].numpy()
            return self.q(x.reshape(1, -1))[0].numpy()

    def act(self, obs, *, explore, step, rng) -> np.int64:
        if explore and rng.random() < self.epsilon(step):
            return np.int64(rng.integers(self.n_actions))
        return np.int64(np.argmax(self.q_values(obs)))

    # ------------------------------------------------------------------ losses
    def _q(self, net, obs, seq, length):
        return net(seq, length) if self.recurrent else net(obs)

    def update(self, batch: Batch) -> UpdateResult:
        c = self.cfg
        s = batch.sequences
        if self.recurrent and s is None:
            raise ValueError("a recurrent DQfD needs sequence batches (seq_len)")
        cur = (s.obs, s.length) if self.recurrent else (None, None)
        q_all = self._q(self.q, batch.obs, *cur)
        a = batch.action.long()
        q_sa = q_all.gather(1, a[:, None]).squeeze(1)
        with torch.no_grad():
            nxt = (s.next_obs, s.next_length) if self.recurrent else (None, None)
            y1 = batch.reward + c.gamma * (1.0 - batch.terminated) * self._next_value(
                batch.next_obs, *nxt
            )
            if self.n_step > 1:
                nn_ = (s.nstep_obs, s.nstep_length) if self.recurrent else (None, None)
                yn = batch.nstep_reward + batch.nstep_discount * (
                    1.0 - batch.nstep_terminated
                ) * self._next_value(batch.nstep_next_obs, *nn_)
        w = batch.weights
        j_dq = (w * (q_sa - y1) ** 2).mean()
        # only the active terms enter the graph (a zero term still costs autograd nodes)
        terms = {"j_dq": (1.0, j_dq)}
        if self.n_step > 1:
            terms["j_n"] = (c.lambda_n, (w * (q_sa - yn) ** 2).mean())
        if c.lambda_e:
            terms["j_e"] = (c.lambda_e, self._margin_loss(q_all, q_sa, a, batch))
        if c.lambda_l2:
            terms["l2"] = (c.lambda_l2, sum((p**2).sum() for p in self.q.parameters()))
        loss = j_dq
        for name, (weight, term) in terms.items():
            if name != "j_dq":
                loss = loss + weight * term
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        self.opt.step()
        values = [loss.item()] + [t.item() for _, t in terms.values()]  # CPU: no sync to save
        active = dict(zip(("loss", *terms), values, strict=True))
        losses = {k: active.get(k, 0.0) for k in ("loss", "j_dq", "j_n", "j_e", "l2")}
        return UpdateResult(losses, td_errors=(q_sa.detach() - y1).numpy())

    def _margin_loss(self, q_all, q_sa, a, batch) -> torch.Tensor:
        """J_E over the demonstration rows of the batch (0 when there are none)."""
        margins = torch.full_like(q_all, self.cfg.margin)
        margins.scatter_(1, a[:, None], 0.0)
        j_e_each = (q_all + margins).max(dim=1).values - q_sa
        demo = batch.is_demo
        return (batch.weights * demo * j_e_each).sum() / demo.sum().clamp(min=1.0)

    def _next_value(self, obs, seq, length) -> torch.Tensor:
        """Bootstrap value of the next observations, (B,): double DQN's or DQN's max."""
        if not self.cfg.double_q:
            return self._q(self.q_target, obs, seq, length).max(dim=1).values
        a_star = self._q(self.q, obs, seq, length).argmax(dim=1, keepdim=True)
        return self._q(self.q_target, obs, seq, length).gather(1, a_star).squeeze(1)

    def target_pairs(self):
        return [(self.q, self.q_target)]

    def modules(self):
        return {"q": self.q, "q_target": self.q_target, "opt": self.opt}

    def config(self):
        return {"obs_dim": self.obs_dim, "n_actions": self.n_actions, **asdict(self.cfg)}
