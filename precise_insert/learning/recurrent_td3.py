"""Residual recurrent TD3 (seed 002, Algorithm 1) as a configuration of the core's TD3.

The TD3 losses are the core's (:class:`~precise_insert.learning.td3.TD3`);
only the networks change: seed 002's LSTM actor and twin critics
(:mod:`precise_insert.learning.recurrent`, sizes 200, 100, 40 LSTM, 200, 100)
read a window of the last w = 20 observations, cut from the core's flat
replay at sample time (zero initial state, masked at the episode start,
:class:`~precise_insert.learning.replay.SequenceBatch`). To reuse TD3's update
unchanged, a window travels as one object in the batch's ``obs`` slot: for
acting one tensor (B, L, D + 1) whose last channel is the 0/1 mask
(:func:`pack_window`), validated on each call; in an update a
:class:`Windows` (left-aligned windows and their lengths), validated once per
sampled window set and read by every network of the update without further
checks. The adapters below accept both.

What is residual about it lives in the env, not here: on
``Insertion-v0`` with ``base_policy="blend"`` the env forms the executed
reference a′_t = (1 − λ_t) a_t + λ_t a_ct (eq 7) from the clipped nominal
a_ct (eq 8) and the learner's a_t = P_t + residual (see
:mod:`precise_insert.envs.base_policies`); the learner learns the residual
and sees the nominal's base action appended to its observation. Algorithm
1's b random-policy steps are the loop's ``random_steps``.

Seed 002's ablations are configurations (see :mod:`precise_insert.learning.runs`):
``recurrent=False`` gives residual TD3 with feed-forward nets over the same
env, ``controller.blend.decay=false`` turns the decay off (plain residual
a′ = a_ct + residual), and the impedance controller alone is the base
policy with a zero-learned part (``precise-insert evaluate`` of the
``nominal`` policy, :class:`NominalPolicy`).

Hyperparameters the paper does not give (it used TF-Agents' TD3) are
TF-Agents'/TD3's defaults: γ = 0.99, τ = 0.005, Adam 1e-3, policy delay 2,
target noise 0.2 clipped at 0.5, exploration noise 0.1 (half-range units).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import NamedTuple

import numpy as np
import torch
from torch import nn

from precise_insert.learning.core import OffPolicyLearner, UpdateResult
from precise_insert.learning.recurrent import (
    RecurrentActor,
    RecurrentCritic,
    RecurrentSizes,
    aligned_window,
    make_window,
)
from precise_insert.learning.replay import Batch
from precise_insert.learning.td3 import TD3, TD3Config

__all__ = ["NominalPolicy", "RecurrentTD3", "RecurrentTD3Config", "Windows", "pack_window"]


@dataclass(frozen=True)
class RecurrentTD3Config(TD3Config):
    """TD3 hyperparameters plus seed 002's recurrent nets.

    Attributes:
        recurrent: LSTM actor and critics over windows (False: the
            feed-forward ablation "residual TD3" with MLPs of ``hidden``).
        window: w, observations per window (seed 002: 20).
        input_fc, lstm, output_fc: layer widths (seed 002: (200, 100), 40, (200, 100)).
        hidden: MLP widths of the feed-forward ablation (default: the same
            fully connected widths, 200-100-200-100).
    """

    hidden: tuple[int, ...] = (200, 100, 200, 100)
    recurrent: bool = True
    window: int = 20
    input_fc: tuple[int, ...] = (200, 100)
    lstm: int = 40
    output_fc: tuple[int, ...] = (200, 100)

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.window, bool) or not isinstance(self.window, int) or self.window < 1:
            raise ValueError(f"window must be an integer >= 1, got {self.window!r}")
        if not isinstance(self.recurrent, bool):
            raise TypeError(f"recurrent must be true or false, got {self.recurrent!r}")
        self.sizes()  # validates the widths

    def sizes(self) -> RecurrentSizes:
        """The recurrent layer widths."""
        return RecurrentSizes(tuple(self.input_fc), int(self.lstm), tuple(self.output_fc))


def pack_window(obs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(B, L, D) window and (B, L) mask → (B, L, D + 1) with the mask as last channel."""
    return torch.cat([obs, mask.to(obs.dtype).unsqueeze(-1)], dim=-1)


class Windows(NamedTuple):
    """Validated windows (:func:`~precise_insert.learning.recurrent.aligned_window`).

    Attributes:
        obs: (B, L, D) float32, row b's real steps first (oldest first), zeros after.
        lengths: (B,) int64 real steps per row, in [1, L].
    """

    obs: torch.Tensor
    lengths: torch.Tensor

    @classmethod
    def of(cls, obs: torch.Tensor, mask: torch.Tensor) -> Windows:
        """Validate (B, L, D) windows and their (B, L) mask once (any layout)."""
        return cls(*aligned_window(obs, mask, obs.shape[-1]))

    @classmethod
    def of_replay(cls, obs: torch.Tensor, mask: torch.Tensor, length: torch.Tensor) -> Windows:
        """Windows as the replay's :class:`SequenceBatch` gives them (left-aligned).

        Checks in a few whole-batch operations what :meth:`of` checks step by
        step: ``mask`` is exactly the prefix of ``length`` (1 <= length <= L) and
        ``obs`` is finite, padding included (finite padding cannot reach the
        output, and its gradient contribution is exactly zero). Anything else
        goes the general way, :meth:`of`.
        """
        if obs.dim() == 3 and mask.shape == obs.shape[:2] and length.shape == obs.shape[:1]:
            steps = torch.arange(obs.shape[1])
            prefix = (steps < length.unsqueeze(1)).to(mask.dtype)
            if (bool((length >= 1).all()) and torch.equal(mask, prefix)
                    and bool(torch.isfinite(obs).all())):
                return cls(obs, length.long())
        return cls.of(obs, mask)


def _unpack(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    return x[..., :-1], x[..., -1] > 0.5


class _PackedActor(nn.Module):
    """Packed window (B, L, D + 1) or :class:`Windows` → (B, A) in [−1, 1]."""

    def __init__(self, net: RecurrentActor) -> None:
        super().__init__()
        self.net = net

    def preactivation(self, x: torch.Tensor | Windows) -> torch.Tensor:
        if isinstance(x, Windows):
            return self.net.preactivation_aligned(*x)
        return self.net.preactivation(*_unpack(x))

    def forward(self, x: torch.Tensor | Windows) -> torch.Tensor:
        if isinstance(x, Windows):
            return self.net.forward_aligned(*x)
        return self.net(*_unpack(x))


class _PackedCritic(nn.Module):
    """(packed window (B, L, D + 1) or :class:`Windows`, action (B, A)) → Q (B,)."""

    def __init__(self, net: RecurrentCritic) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor | Windows, action: torch.Tensor) -> torch.Tensor:
        if isinstance(x, Windows):
            return self.net.forward_aligned(*x, action).squeeze(-1)
        obs, mask = _unpack(x)
        return self.net(obs, mask, action).squeeze(-1)


class RecurrentTD3(TD3):
    """TD3 with seed 002's LSTM actor and critics over w-step windows.

    Args:
        obs_dim: observation size D (after the core's base-action append).
        action_low, action_high: (A,) bounds of the stored (residual) action.
        config: hyperparameters (:class:`RecurrentTD3Config`).
        td_target_bounds: optional TD-target clipping hook (as TD3's; in an update
            the batch it receives carries :class:`Windows` in ``obs`` and
            ``nstep_next_obs``).

    ``act`` takes the episode's last T <= w observations (T, D), oldest
    first (the core's history); with ``recurrent=False`` the current (D,).
    """

    name = "td3-recurrent"

    def __init__(self, obs_dim, action_low, action_high, config=None, *, td_target_bounds=None):
        cfg = config or RecurrentTD3Config()
        if not isinstance(cfg, RecurrentTD3Config):
            raise TypeError(f"config must be a RecurrentTD3Config, got {type(cfg).__name__}")
        a_dim = int(np.asarray(action_low).reshape(-1).shape[0])
        actor = critics = None
        if cfg.recurrent:
            sizes = cfg.sizes()
            actor = _PackedActor(RecurrentActor(obs_dim, a_dim, sizes))
            n = 2 if cfg.twin else 1
            critics = [_PackedCritic(RecurrentCritic(obs_dim, a_dim, sizes)) for _ in range(n)]
        super().__init__(obs_dim, action_low, action_high, cfg, actor=actor, critics=critics,
                         td_target_bounds=td_target_bounds)
        self.seq_len = cfg.window if cfg.recurrent else None

    def act(self, obs, *, explore, step, rng) -> np.ndarray:
        if self.seq_len is None:
            return super().act(obs, explore=explore, step=step, rng=rng)
        window, mask = make_window(np.asarray(obs, np.float32).reshape(-1, self.obs_dim),
                                   self.seq_len)
        packed = pack_window(torch.from_numpy(window)[None], torch.from_numpy(mask)[None])
        return super().act(packed[0], explore=explore, step=step, rng=rng)

    def update(self, batch: Batch) -> UpdateResult:
        if self.seq_len is None:
            return super().update(batch)
        seq = batch.sequences
        if seq is None:
            raise ValueError("recurrent TD3 needs sequence windows: sample with seq_len")
        nxt = (seq.next_obs, seq.next_mask, seq.next_length) if seq.nstep_obs is None else (
            seq.nstep_obs, seq.nstep_mask, seq.nstep_length)
        return super().update(batch._replace(obs=Windows.of_replay(seq.obs, seq.mask, seq.length),
                                             nstep_next_obs=Windows.of_replay(*nxt)))

    def config(self):
        return {"obs_dim": self.obs_dim, **asdict(self.cfg)}


class NominalPolicy(OffPolicyLearner):
    """Seed 002's "impedance control without RL": the learned part equals the nominal.

    On the blend env the learner's residual r gives a_t = P_t + r·limit and
    the env reports the nominal as ``base_action`` = (a_ct − P_t)/limit; with
    the base action appended to the observation (its last A entries),
    r = base_action gives a_t = a_ct and a′_t = a_ct whatever λ_t. No
    learning: ``update`` is never needed (run it with ``learning_starts`` past
    the run's end) and raises if called.
    """

    name = "nominal"

    def __init__(self, action_dim: int) -> None:
        if isinstance(action_dim, bool) or not isinstance(action_dim, int) or action_dim < 1:
            raise ValueError(f"action_dim must be an integer >= 1, got {action_dim!r}")
        self.action_dim = action_dim

    def act(self, obs, *, explore, step, rng) -> np.ndarray:
        return np.asarray(obs, np.float32).reshape(-1)[-self.action_dim:].copy()

    def update(self, batch: Batch) -> UpdateResult:
        raise RuntimeError("the nominal policy does not learn; set learning_starts past the run")

    def config(self):
        return {"action_dim": self.action_dim}
