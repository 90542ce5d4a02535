"""Recurrent (LSTM) actor and critic over observation windows, for seed 002's recurrent TD3.

Seed 002 states the networks as "an RNN of size (200, 100, 40, 200, 100), 40
the number of LSTM units, the rest fully connected hidden layers", built with
TF-Agents. These are TF-Agents' defaults: the actor is
``obs → FC 200 → FC 100 → LSTM 40 → FC 200 → FC 100 → action``; the critic
embeds the observation (FC 200) and the action (FC 200), joins them (FC 100),
runs the LSTM (40) and an output head (FC 200 → FC 100 → Q).

Input contract (both networks):

* ``obs``: float tensor (B, L, obs_dim), a window of up to L observations,
  oldest first.
* ``mask``: (B, L), bool or float 0/1, True/1 on real steps. The real steps of
  a row form one contiguous run and the last of them is the current
  observation. Both layouts in use are accepted: right-aligned (padding
  before the episode start, False…False True…True, as
  :func:`make_window` builds for acting) and left-aligned (a valid prefix,
  True…True False…False, as the core's sequence replay samples).
* ``action`` (critic only): float tensor (B, act_dim), the action taken at the
  current step.

The LSTM starts from a zero state at the first real step; padded steps
cannot change the output and get zero gradient. Realisation (issue 26): the
window is left-aligned (real steps first, padding zeroed), the LSTM runs over
the whole padded batch at once and each row's output is read at its last real
step; the LSTM is causal, so the steps after it cannot reach that output.
This computes what packed sequences compute (the earlier realisation, kept as
:meth:`_LstmSummary.packed` for the cross-check) at about a third of the cost
on CPU, where packing splits the batch into one small step per length.
Callers that already hold left-aligned, zero-padded windows and their lengths
(the recurrent TD3 validates each sampled window set once per update) call
the ``*_aligned`` methods and skip the per-call validation.

Reading chosen for the critic: TF-Agents feeds the
action of every window step into the joint layer; the agreed contract gives
only the current action, so the critic embeds the observation history with
the LSTM and joins the current action after it (FC 200 on the action, then
the joint FC 100 and the head). Past actions, where wanted, can be part of
the observation window (obs_dim then includes the previous action).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from torch.nn.utils.rnn import pack_padded_sequence


@dataclass(frozen=True)
class RecurrentSizes:
    """Layer widths: FC layers before the LSTM, LSTM units, FC layers after it.

    Defaults are seed 002's (200, 100, 40, 200, 100). For the critic
    ``input_fc[0]`` is the width of the observation and action embeddings and
    ``input_fc[1:]`` the joint layers.
    """

    input_fc: tuple[int, ...] = (200, 100)
    lstm: int = 40
    output_fc: tuple[int, ...] = (200, 100)

    def __post_init__(self) -> None:
        widths = (*self.input_fc, self.lstm, *self.output_fc)
        if not self.input_fc or any(
            isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in widths
        ):
            raise ValueError(
                f"layer widths must be positive ints with at least one input layer, got {self!r}"
            )


def _mlp(widths: list[int], *, last_activation: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(widths[:-1], widths[1:], strict=True)):
        layers.append(nn.Linear(a, b))
        if last_activation or i < len(widths) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def check_window(
    obs: torch.Tensor, mask: torch.Tensor, obs_dim: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Validate a window and its mask; return each row's first real step and count (B,)."""
    if not isinstance(obs, torch.Tensor) or obs.dim() != 3 or obs.shape[2] != obs_dim:
        shape = tuple(obs.shape) if isinstance(obs, torch.Tensor) else type(obs)
        raise ValueError(f"obs must be a tensor of shape (B, L, {obs_dim}), got {shape}")
    if not isinstance(mask, torch.Tensor):
        raise TypeError(f"mask must be a tensor, got {type(mask)!r}")
    if tuple(mask.shape) != tuple(obs.shape[:2]):
        raise ValueError(f"mask must have shape {tuple(obs.shape[:2])}, got {tuple(mask.shape)}")
    if mask.dtype != torch.bool:
        if mask.dtype.is_complex or not bool(((mask == 0) | (mask == 1)).all()):
            raise TypeError(f"mask must be bool or hold only 0 and 1, got {mask!r}")
        mask = mask != 0
    lengths = mask.sum(dim=1)
    if not bool((lengths > 0).all()):
        bad = torch.nonzero(lengths == 0).flatten()[:5].tolist()
        raise ValueError(f"every mask row needs a real step; rows {bad} have none")
    steps = torch.arange(mask.shape[1], device=mask.device).expand_as(mask)
    first = torch.where(mask, steps, mask.shape[1]).min(dim=1).values
    last = torch.where(mask, steps, -1).max(dim=1).values
    if not bool((last - first + 1 == lengths).all()):
        raise ValueError("the real steps of each mask row must be contiguous (one run)")
    if not bool(torch.isfinite(obs[mask]).all()):
        raise ValueError("obs holds NaN or inf at real (unmasked) steps")
    return first, lengths


def aligned_window(
    obs: torch.Tensor, mask: torch.Tensor, obs_dim: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Validate a window (:func:`check_window`); return it left-aligned and zero-padded.

    Returns:
        ``(obs (B, L, obs_dim), lengths (B,) int64)``: row b's real steps at
        positions 0 … lengths[b] − 1, oldest first, zeros after them.
    """
    first, lengths = check_window(obs, mask, obs_dim)
    return _left_align(obs, first, lengths), lengths


def _left_align(x: torch.Tensor, first: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
    """Move each row's real run to the front and zero the rest (B, L, D)."""
    L = x.shape[1]
    if bool((lengths == L).all()):
        return x
    steps = torch.arange(L, device=x.device).unsqueeze(0)
    src = (steps + first.unsqueeze(1)).clamp(max=L - 1)
    aligned = torch.gather(x, 1, src.unsqueeze(2).expand(-1, -1, x.shape[2]))
    return torch.where((steps < lengths.unsqueeze(1)).unsqueeze(2), aligned, 0.0)


def _time_major(obs: torch.Tensor) -> torch.Tensor:
    """(B, L, D) → contiguous (L, B, D).

    The position-wise input layers then write their (wide) outputs time-major,
    the layout the LSTM runs in, so it needs no transposing copy of them.
    """
    return obs.transpose(0, 1).contiguous()


class _LstmSummary(nn.Module):
    """LSTM from a zero state over the real steps; returns the last hidden state (B, H)."""

    def __init__(self, in_dim: int, hidden: int) -> None:
        super().__init__()
        self.lstm = nn.LSTM(in_dim, hidden)  # time-major: (L, B, in)

    def forward(self, x: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """Hidden state after step ``lengths − 1`` of left-aligned, time-major ``x`` (L, B, in).

        The LSTM runs over the whole padded batch; it is causal, so the steps
        after a row's last real one cannot reach that row's output, and their
        gradient is zero.

        Returns:
            (B, H).
        """
        out, _ = self.lstm(x)
        return out[lengths - 1, torch.arange(x.shape[1], device=x.device)]

    def packed(self, x: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """:meth:`forward` over packed sequences (the realisation before issue 26)."""
        packed = pack_padded_sequence(x, lengths.cpu(), enforce_sorted=False)
        _, (h_n, _) = self.lstm(packed)
        return h_n[-1]


class RecurrentActor(nn.Module):
    """Deterministic LSTM policy over an observation window.

    Args:
        obs_dim: observation size.
        act_dim: action size.
        sizes: layer widths (default seed 002's).
        action_scale: the output is ``action_scale · tanh(·)``, so each
            component lies in [−action_scale, action_scale] (the action unit).

    ``forward(obs (B, L, obs_dim), mask (B, L)) -> action (B, act_dim)``.
    """

    def __init__(
        self, obs_dim: int, act_dim: int, sizes: RecurrentSizes | None = None,
        action_scale: float = 1.0,
    ) -> None:
        super().__init__()
        sizes = RecurrentSizes() if sizes is None else sizes
        if obs_dim < 1 or act_dim < 1:
            raise ValueError(f"obs_dim and act_dim must be >= 1, got {obs_dim!r}, {act_dim!r}")
        if not action_scale > 0.0:
            raise ValueError(f"action_scale must be > 0, got {action_scale!r}")
        self.obs_dim, self.act_dim, self.action_scale = obs_dim, act_dim, float(action_scale)
        self.input_fc = _mlp([obs_dim, *sizes.input_fc])
        self.memory = _LstmSummary(sizes.input_fc[-1], sizes.lstm)
        self.head = _mlp([sizes.lstm, *sizes.output_fc, act_dim], last_activation=False)

    def preactivation(self, obs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """The tanh's argument (B, act_dim), for the actor's saturation penalty."""
        return self.preactivation_aligned(*aligned_window(obs, mask, self.obs_dim))

    def preactivation_aligned(self, obs: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """:meth:`preactivation` of an :func:`aligned_window` (not validated again)."""
        return self.head(self.memory(self.input_fc(_time_major(obs)), lengths))

    def forward_aligned(self, obs: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """:meth:`forward` of an :func:`aligned_window` (not validated again)."""
        return self.action_scale * torch.tanh(self.preactivation_aligned(obs, lengths))

    def forward(self, obs: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return self.forward_aligned(*aligned_window(obs, mask, self.obs_dim))


class RecurrentCritic(nn.Module):
    """LSTM Q-function: observation history plus the current action.

    Args:
        obs_dim: observation size.
        act_dim: action size.
        sizes: layer widths (default seed 002's): observation and action
            embeddings of width ``input_fc[0]``, joint layers ``input_fc[1:]``
            after the LSTM summary, then the output head.

    ``forward(obs (B, L, obs_dim), mask (B, L), action (B, act_dim)) -> Q (B, 1)``.
    """

    def __init__(self, obs_dim: int, act_dim: int, sizes: RecurrentSizes | None = None) -> None:
        super().__init__()
        sizes = RecurrentSizes() if sizes is None else sizes
        if obs_dim < 1 or act_dim < 1:
            raise ValueError(f"obs_dim and act_dim must be >= 1, got {obs_dim!r}, {act_dim!r}")
        self.obs_dim, self.act_dim = obs_dim, act_dim
        embed = sizes.input_fc[0]
        self.obs_fc = _mlp([obs_dim, embed])
        self.memory = _LstmSummary(embed, sizes.lstm)
        self.action_fc = _mlp([act_dim, embed])
        self.joint_fc = _mlp([sizes.lstm + embed, *sizes.input_fc[1:]])
        joint_out = sizes.input_fc[-1] if len(sizes.input_fc) > 1 else sizes.lstm + embed
        self.head = _mlp([joint_out, *sizes.output_fc, 1], last_activation=False)

    def forward(self, obs: torch.Tensor, mask: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        aligned = aligned_window(obs, mask, self.obs_dim)
        if not isinstance(action, torch.Tensor) or tuple(action.shape) != (
            obs.shape[0],
            self.act_dim,
        ):
            shape = tuple(action.shape) if isinstance(action, torch.Tensor) else type(action)
            raise ValueError(
                f"action must have shape ({obs.shape[0]}, {self.act_dim}), got {shape}"
            )
        return self.forward_aligned(*aligned, action)

    def summary(self, obs: torch.Tensor, lengths: torch.Tensor) -> torch.Tensor:
        """LSTM summary (B, lstm) of an :func:`aligned_window` (the part of Q that ignores a)."""
        return self.memory(self.obs_fc(_time_major(obs)), lengths)

    def q_from_summary(self, summary: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Q (B, 1) from :meth:`summary` (B, lstm) and the current action (B, act_dim)."""
        return self.head(self.joint_fc(torch.cat([summary, self.action_fc(action)], dim=1)))

    def forward_aligned(
        self, obs: torch.Tensor, lengths: torch.Tensor, action: torch.Tensor
    ) -> torch.Tensor:
        """:meth:`forward` of an :func:`aligned_window` (neither is validated again)."""
        return self.q_from_summary(self.summary(obs, lengths), action)


def make_window(observations: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    """Window and mask for acting: the last ``window`` observations, left-padded.

    Args:
        observations: (T, obs_dim), the episode's observations so far, oldest
            first (T >= 1).
        window: window length L.

    Returns:
        ``(obs (L, obs_dim) float32, mask (L,) bool)``; padded rows are zero.
    """
    obs = np.asarray(observations, dtype=np.float32)
    if obs.ndim != 2 or obs.shape[0] < 1:
        raise ValueError(f"observations must have shape (T >= 1, obs_dim), got {obs.shape}")
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise ValueError(f"window must be an int >= 1, got {window!r}")
    recent = obs[-window:]
    out = np.zeros((window, obs.shape[1]), dtype=np.float32)
    out[window - len(recent):] = recent
    mask = np.zeros(window, dtype=bool)
    mask[window - len(recent):] = True
    return out, mask
