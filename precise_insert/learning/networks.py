"""Torch networks of the learners: MLPs, dueling heads, an LSTM torso, NAF, actor and critic.

Every module takes batches first. Feed-forward modules map (B, D) → (B, ·);
the recurrent Q-network maps a left-aligned window (B, L, D) with lengths
(B,) to the output at the last valid step (zero initial state, see
:mod:`precise_insert.learning.replay`).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

__all__ = [
    "Actor",
    "Critic",
    "DuelingHead",
    "LstmQNetwork",
    "MlpQNetwork",
    "NafNetwork",
    "mlp",
]


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int, activation=nn.ReLU) -> nn.Sequential:
    """Linear layers with ``activation`` between them (none after the last)."""
    if in_dim < 1 or out_dim < 1 or any(h < 1 for h in hidden):
        raise ValueError(f"layer sizes must be >= 1, got {in_dim}, {list(hidden)}, {out_dim}")
    layers: list[nn.Module] = []
    sizes = [in_dim, *hidden]
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), activation()]
    layers.append(nn.Linear(sizes[-1], out_dim))
    return nn.Sequential(*layers)


class DuelingHead(nn.Module):
    """Q(s, a) = V(s) + A(s, a) − mean_a A(s, a) over features (B, F) → (B, n_actions)."""

    def __init__(self, in_dim: int, n_actions: int, hidden: Sequence[int] = ()) -> None:
        super().__init__()
        self.value = mlp(in_dim, hidden, 1)
        self.advantage = mlp(in_dim, hidden, n_actions)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        adv = self.advantage(features)
        return self.value(features) + adv - adv.mean(dim=-1, keepdim=True)


class MlpQNetwork(nn.Module):
    """Feed-forward Q-network (B, D) → (B, n_actions), dueling or plain."""

    recurrent = False

    def __init__(
        self, obs_dim: int, n_actions: int, hidden: Sequence[int] = (64, 64), dueling: bool = True
    ) -> None:
        super().__init__()
        if dueling:
            self.torso = mlp(obs_dim, hidden[:-1], hidden[-1]) if hidden else nn.Identity()
            feat = hidden[-1] if hidden else obs_dim
            self.head: nn.Module = nn.Sequential(nn.ReLU(), DuelingHead(feat, n_actions))
        else:
            self.torso = nn.Identity()
            self.head = mlp(obs_dim, hidden, n_actions)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.head(self.torso(obs))


class LstmQNetwork(nn.Module):
    """Seed 000's Q-network: an LSTM (h units) over the observation history, dueling head.

    ``forward(obs_seq (B, L, D), lengths (B,))`` → Q at step ``lengths − 1``, (B, n_actions).
    """

    recurrent = True

    def __init__(self, obs_dim: int, n_actions: int, hidden: int = 20, layers: int = 1) -> None:
        super().__init__()
        self.lstm = nn.LSTM(obs_dim, hidden, num_layers=layers, batch_first=True)
        self.head = DuelingHead(hidden, n_actions)

    def forward(self, obs_seq: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        out, _ = self.lstm(obs_seq)  # zero initial state; causal, so right padding is harmless
        last = (lengths.long() - 1).clamp(min=0)
        feat = out[torch.arange(out.shape[0]), last]
        return self.head(feat)


class NafNetwork(nn.Module):
    """NAF (seed 001): Q(s, a) = V(s) − ½ (a − μ(s))ᵀ P(s) (a − μ(s)), P = L Lᵀ.

    A shared ReLU torso feeds three heads: μ (tanh, in [−1, 1]^A), V, and the
    A(A+1)/2 entries of the lower-triangular L whose diagonal is
    exp(clamp(x, −c, c)) (the clamp keeps P finite and positive definite).
    """

    def __init__(
        self,
        obs_dim: int,
        action_dim: int,
        hidden: Sequence[int] = (64, 64),
        log_diag_clamp: float = 5.0,
    ) -> None:
        super().__init__()
        self.action_dim = action_dim
        self.log_diag_clamp = float(log_diag_clamp)
        self.torso = nn.Sequential(mlp(obs_dim, hidden[:-1], hidden[-1]), nn.ReLU())
        feat = hidden[-1]
        self.mu = nn.Linear(feat, action_dim)
        self.value = nn.Linear(feat, 1)
        self.l_entries = nn.Linear(feat, action_dim * (action_dim + 1) // 2)
        rows, cols = torch.tril_indices(action_dim, action_dim)
        self.register_buffer("_rows", rows, persistent=False)
        self.register_buffer("_cols", cols, persistent=False)

    def heads(self, obs: torch.Tensor):
        """(μ (B, A), V (B,), P (B, A, A)) at ``obs`` (B, D)."""
        h = self.torso(obs)
        mu = torch.tanh(self.mu(h))
        value = self.value(h).squeeze(-1)
        entries = self.l_entries(h)
        diag = self._rows == self._cols
        c = self.log_diag_clamp
        entries = torch.where(diag, torch.exp(entries.clamp(-c, c)), entries)
        L = obs.new_zeros(obs.shape[0], self.action_dim, self.action_dim)
        L[:, self._rows, self._cols] = entries
        return mu, value, L @ L.transpose(1, 2)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q(s, a), (B,)."""
        mu, value, P = self.heads(obs)
        d = (action - mu).unsqueeze(-1)
        return value - 0.5 * (d.transpose(1, 2) @ P @ d).reshape(-1)


class Actor(nn.Module):
    """Deterministic actor π(s) = tanh(MLP(s)) in [−1, 1]^A (scaled by the learner)."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256)) -> None:
        super().__init__()
        self.net = mlp(obs_dim, hidden, action_dim)

    def preactivation(self, obs: torch.Tensor) -> torch.Tensor:
        """The tanh's argument (B, A), for the actor's saturation penalty."""
        return self.net(obs)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.preactivation(obs))


class Critic(nn.Module):
    """Q(s, a) = MLP([s, a]), (B,)."""

    def __init__(self, obs_dim: int, action_dim: int, hidden: Sequence[int] = (256, 256)) -> None:
        super().__init__()
        self.net = mlp(obs_dim + action_dim, hidden, 1)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs, action], dim=-1)).squeeze(-1)
