"""Flat numpy replay storage with uniform, prioritized, n-step and sequence sampling.

Layout: one set of flat arrays of S = D + C slots. Slots [0, D) are the
*demonstration partition* (filled once by :meth:`ReplayBuffer.add_demonstrations`,
never overwritten); slots [D, D + C) are the agent ring, written at the write
pointer and wrapping around. Each slot holds one transition (obs, action,
reward, next_obs, terminated, truncated, episode_id, step_in_episode,
is_demo) plus the named ``extras`` given at construction.

Sampling (:meth:`ReplayBuffer.sample`):

- uniform over the stored transitions, or proportional prioritized on a
  :class:`~precise_insert.learning.sum_tree.SumTree` over all S slots:
  P(i) = p_i^α / Σ_k p_k^α with p_i = |δ_i| + ε (+ ε_d for demonstrations),
  importance weights w_i = (N·P(i))^−β / max_batch w, new items at the running
  maximum priority;
- n-step returns computed at sample time, R = Σ_{k<m} γ^k r_{i+k}, where the
  chain of m ≤ n transitions stops at the first terminated or truncated step
  or at the newest stored step of the episode; the batch carries the
  bootstrap observation s_{i+m}, the terminal flag of the last step and γ^m;
- sequence windows of length L ending at the sampled index (for recurrent
  nets with a zero initial state): the valid steps of the same episode, in
  time order, left-aligned in the window (positions ≥ length are zero with
  mask 0). A window never crosses an episode start, nor the ring's write
  pointer: successor/predecessor slots count only when they hold the same
  episode id and the adjacent step index, so overwritten data is never
  stitched to newer data.

Episode ids must be unique over the buffer's life (the loop counts episodes);
demonstrations get their own ids (negative ones are fine, −1 is reserved for
empty slots).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partialmethod
from typing import Any, NamedTuple

import numpy as np
import torch

from precise_insert.learning.sum_tree import SumTree

__all__ = ["Batch", "PrioritySpec", "ReplayBuffer", "SequenceBatch"]

_EMPTY = -(2**62)  # episode id of an empty slot


@dataclass(frozen=True)
class PrioritySpec:
    """Proportional prioritization parameters.

    Attributes:
        alpha: exponent α on the priorities (0 = uniform).
        eps: ε added to |δ| so nothing has zero probability.
        demo_bonus: ε_d added to demonstration priorities (DQfD).
    """

    alpha: float = 0.6
    eps: float = 1e-6
    demo_bonus: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.alpha) and self.alpha >= 0):
            raise ValueError(f"alpha must be finite and >= 0, got {self.alpha!r}")
        if not (np.isfinite(self.eps) and self.eps > 0):
            raise ValueError(f"eps must be finite and > 0, got {self.eps!r}")
        if not (np.isfinite(self.demo_bonus) and self.demo_bonus >= 0):
            raise ValueError(f"demo_bonus must be finite and >= 0, got {self.demo_bonus!r}")


class SequenceBatch(NamedTuple):
    """Observation histories of up to L steps, left-aligned (see the module docstring).

    Attributes:
        obs: (B, L, *obs_shape) the history s_{i−l+1} … s_i of the sampled step
            (what the policy saw when it acted, with a window of L).
        action: (B, L, *action_shape) the actions of those steps.
        reward: (B, L) float32 their rewards.
        mask: (B, L) float32, 1 on valid steps (a prefix of each row).
        length: (B,) int64 valid steps, >= 1; the sampled step is at length − 1.
        next_obs, next_mask, next_length: the history of s_{i+1} (the last L − 1
            observations of the episode up to s_i, then s_{i+1}).
        nstep_obs, nstep_mask, nstep_length: the history of the n-step
            bootstrap state s_{i+m} (None when n = 1: then it is ``next_obs``).
    """

    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    mask: torch.Tensor
    length: torch.Tensor
    next_obs: torch.Tensor
    next_mask: torch.Tensor
    next_length: torch.Tensor
    nstep_obs: torch.Tensor | None
    nstep_mask: torch.Tensor | None
    nstep_length: torch.Tensor | None


class Batch(NamedTuple):
    """A sampled mini-batch of B transitions (torch tensors, CPU).

    Attributes:
        obs: (B, *obs_shape) float32 s_i.
        action: (B, *action_shape) float32, or (B,) int64 for discrete actions.
        reward: (B,) float32 one-step r_i.
        next_obs: (B, *obs_shape) s_{i+1}.
        terminated: (B,) float32 1 where step i terminated (no bootstrap).
        truncated: (B,) float32 1 where step i was truncated (bootstrap).
        is_demo: (B,) float32 1 for demonstration transitions.
        nstep_reward: (B,) float32 Σ_{k<m} γ^k r_{i+k}.
        nstep_next_obs: (B, *obs_shape) s_{i+m}.
        nstep_terminated: (B,) float32 terminal flag of step i + m − 1.
        nstep_discount: (B,) float32 γ^m.
        weights: (B,) float32 importance weights (ones when uniform).
        indices: (B,) int64 numpy slot indices (for priority updates).
        extras: name → (B, ...) tensor of the extras given at construction.
        sequences: the windows when ``seq_len`` was given, else None.
    """

    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor
    truncated: torch.Tensor
    is_demo: torch.Tensor
    nstep_reward: torch.Tensor
    nstep_next_obs: torch.Tensor
    nstep_terminated: torch.Tensor
    nstep_discount: torch.Tensor
    weights: torch.Tensor
    indices: np.ndarray
    extras: dict[str, torch.Tensor]
    sequences: SequenceBatch | None


def _shape(name: str, value) -> tuple[int, ...]:
    shape = tuple(int(v) for v in value)
    if any(v < 1 for v in shape):
        raise ValueError(f"{name} must have positive entries, got {value!r}")
    return shape


def _count(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


class ReplayBuffer:
    """Transition storage with a demonstration partition and optional PER.

    Args:
        capacity: agent ring size C, >= 1.
        obs_shape: observation shape.
        action_shape: action shape (``()`` for a discrete index).
        rng: generator of every sampling draw (kept in checkpoints).
        action_dtype: float32 (continuous) or int64 (discrete).
        demo_capacity: size D of the demonstration partition, >= 0.
        extras: name → dtype (or (dtype, shape)) of extra per-transition arrays.
        priority: PrioritySpec for proportional prioritized sampling, None = uniform.
    """

    def __init__(
        self,
        capacity: int,
        obs_shape,
        action_shape,
        *,
        rng: np.random.Generator,
        action_dtype=np.float32,
        demo_capacity: int = 0,
        extras: dict[str, Any] | None = None,
        priority: PrioritySpec | None = None,
    ) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        self.capacity = _count("capacity", capacity, 1)
        self.demo_capacity = _count("demo_capacity", demo_capacity, 0)
        self.obs_shape = _shape("obs_shape", obs_shape)
        self.action_shape = _shape("action_shape", action_shape)
        self.action_dtype = np.dtype(action_dtype)
        if self.action_dtype not in (np.dtype(np.float32), np.dtype(np.int64)):
            raise ValueError(f"action_dtype must be float32 or int64, got {action_dtype!r}")
        self.rng = rng
        self.priority = priority
        size = self.demo_capacity + self.capacity
        self._size_total = size
        self.data: dict[str, np.ndarray] = {
            "obs": np.zeros((size, *self.obs_shape), np.float32),
            "action": np.zeros((size, *self.action_shape), self.action_dtype),
            "reward": np.zeros(size, np.float64),
            "next_obs": np.zeros((size, *self.obs_shape), np.float32),
            "terminated": np.zeros(size, bool),
            "truncated": np.zeros(size, bool),
            "episode_id": np.full(size, _EMPTY, np.int64),
            "step_in_episode": np.zeros(size, np.int64),
            "is_demo": np.zeros(size, bool),
        }
        self.extra_names: tuple[str, ...] = ()
        for name, spec in (extras or {}).items():
            if name in self.data:
                raise ValueError(f"extras name {name!r} clashes with a core field")
            dtype, shape = (spec, ()) if not isinstance(spec, tuple) else spec
            self.data[name] = np.zeros((size, *tuple(shape)), np.dtype(dtype))
            self.extra_names += (name,)
        self.num_demos = 0
        self.ptr = 0  # next agent slot, relative to demo_capacity
        self.agent_size = 0
        self.tree = SumTree(size) if priority is not None else None
        self.max_priority = 1.0

    # ------------------------------------------------------------------ writing
    def __len__(self) -> int:
        return self.num_demos + self.agent_size

    def add(
        self,
        obs,
        action,
        reward: float,
        next_obs,
        terminated: bool,
        truncated: bool,
        *,
        episode_id: int,
        step_in_episode: int,
        extras: dict[str, Any] | None = None,
    ) -> int:
        """Store one agent transition at the write pointer; returns its slot."""
        slot = self.demo_capacity + self.ptr
        self._write(
            np.array([slot]),
            obs=np.asarray(obs)[None],
            action=np.asarray(action)[None],
            reward=np.asarray([reward]),
            next_obs=np.asarray(next_obs)[None],
            terminated=np.asarray([terminated]),
            truncated=np.asarray([truncated]),
            episode_id=np.asarray([episode_id]),
            step_in_episode=np.asarray([step_in_episode]),
            is_demo=np.zeros(1, bool),
            extras={k: np.asarray(v)[None] for k, v in (extras or {}).items()},
        )
        self.ptr = (self.ptr + 1) % self.capacity
        self.agent_size = min(self.agent_size + 1, self.capacity)
        return slot

    def add_batch(
        self,
        obs,
        action,
        reward,
        next_obs,
        terminated,
        truncated,
        *,
        episode_id,
        step_in_episode,
        extras: dict[str, Any] | None = None,
        demo: bool = False,
    ) -> np.ndarray:
        """Store N transitions (arrays with a leading N); returns the slots written.

        Agent transitions (``demo`` false) go in order to the write pointer,
        as N calls of :meth:`add` would (when N > capacity only the last
        ``capacity`` are kept). Demonstrations (``demo`` true, or
        :meth:`add_demonstrations`) are appended to the demo partition.

        Raises:
            ValueError: the demo partition would overflow.
        """
        n = int(np.asarray(reward).shape[0])
        if demo:
            if self.num_demos + n > self.demo_capacity:
                raise ValueError(
                    f"demo_capacity {self.demo_capacity} is too small for "
                    f"{self.num_demos + n} demonstration transitions"
                )
            keep, slots = slice(0, n), np.arange(self.num_demos, self.num_demos + n)
        else:
            keep = slice(max(0, n - self.capacity), n)
            self.ptr = (self.ptr + keep.start) % self.capacity
            slots = self.demo_capacity + (self.ptr + np.arange(keep.stop - keep.start)
                                          ) % self.capacity
        cut = lambda v: np.asarray(v)[keep]  # noqa: E731
        self._write(
            slots, obs=cut(obs), action=cut(action), reward=cut(reward), next_obs=cut(next_obs),
            terminated=cut(terminated), truncated=cut(truncated), episode_id=cut(episode_id),
            step_in_episode=cut(step_in_episode), is_demo=np.full(slots.shape[0], demo),
            extras={k: cut(v) for k, v in (extras or {}).items()},
        )
        if demo:
            self.num_demos += n
        else:
            self.ptr = (self.ptr + slots.shape[0]) % self.capacity
            self.agent_size = min(self.agent_size + slots.shape[0], self.capacity)
        return slots

    add_demonstrations = partialmethod(add_batch, demo=True)
    """Append N demonstration transitions to the partition (:meth:`add_batch` with ``demo``)."""

    def _write(self, slots: np.ndarray, *, extras: dict, **fields) -> None:
        n = slots.shape[0]
        for name, value in fields.items():
            arr = np.asarray(value)
            target = self.data[name]
            if arr.shape != (n, *target.shape[1:]):
                raise ValueError(
                    f"{name} must have shape {(n, *target.shape[1:])}, got {arr.shape}"
                )
            if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be finite, got {value!r}")
            target[slots] = arr
        missing = set(self.extra_names) - set(extras)
        unknown = set(extras) - set(self.extra_names)
        if missing or unknown:
            raise ValueError(
                f"extras must be exactly {sorted(self.extra_names)}, "
                f"missing {sorted(missing)}, unknown {sorted(unknown)}"
            )
        for name, value in extras.items():
            arr = np.asarray(value)
            target = self.data[name]
            if arr.shape != (n, *target.shape[1:]):
                raise ValueError(f"extras[{name!r}] must have shape {(n, *target.shape[1:])}")
            target[slots] = arr
        if self.tree is not None:
            self.tree.set(slots, np.full(n, self.max_priority ** self.priority.alpha))

    # ------------------------------------------------------------------ indices
    def valid_indices(self) -> np.ndarray:
        """Slots holding a transition, (N,) int64 (demos first)."""
        return np.concatenate(
            [np.arange(self.num_demos), self.demo_capacity + np.arange(self.agent_size)]
        ).astype(np.int64)

    def _neighbour(self, idx: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
        """Slot of the next (step=+1) or previous (−1) transition of the same episode.

        Returns:
            (slots, ok): ok is False where no such stored transition exists.
        """
        demo = idx < self.demo_capacity
        ring = self.demo_capacity + (idx - self.demo_capacity + step) % self.capacity
        cand = np.where(demo, idx + step, ring)
        in_demo = (cand >= 0) & (cand < self.num_demos)
        in_range = np.where(demo, in_demo, True)
        cand = np.where(in_range, cand, idx)
        ep, st = self.data["episode_id"], self.data["step_in_episode"]
        ok = in_range & (ep[cand] == ep[idx]) & (st[cand] == st[idx] + step) & (ep[idx] != _EMPTY)
        return cand, ok

    def _nstep(self, idx: np.ndarray, n: int, gamma: float):
        d = self.data
        ret = d["reward"][idx].astype(np.float64)
        last = idx.copy()
        count = np.ones(idx.shape[0], np.int64)
        active = ~(d["terminated"][idx] | d["truncated"][idx])
        for k in range(1, n):
            nxt, ok = self._neighbour(last, +1)
            active &= ok
            last = np.where(active, nxt, last)
            ret = ret + np.where(active, gamma**k * d["reward"][nxt], 0.0)
            count = count + active
            active &= ~(d["terminated"][last] | d["truncated"][last])
        return ret, last, count

    def _chain(self, end: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
        """Slots k = 0 … length − 1 steps before ``end`` (B, length) and the valid count (B,).

        Column k is the slot that would hold step ``step_in_episode[end] − k`` of
        the same episode (ring slots wrap, demonstration slots do not); it counts
        while every column up to k holds exactly that step of that episode, the
        test :meth:`_neighbour` applies one step at a time, here for all k at once.
        Columns from the valid count on are not meaningful.
        """
        k = np.arange(length)
        e = end[:, None]
        demo = e < self.demo_capacity
        ring = self.demo_capacity + (e - self.demo_capacity - k) % self.capacity
        cand = np.where(demo, e - k, ring)
        cand = np.where(demo & (cand < 0), e, cand)  # before the partition: fails below
        ep, st = self.data["episode_id"], self.data["step_in_episode"]
        ep_end, st_end = ep.take(end), st.take(end)
        ok = (ep.take(cand) == ep_end[:, None]) & (st.take(cand) == st_end[:, None] - k)
        ok &= (ep_end != _EMPTY)[:, None]
        ok[:, 0] = True  # the sampled step itself
        return cand, np.logical_and.accumulate(ok, axis=1).sum(axis=1)

    @staticmethod
    def _left_aligned(chain: np.ndarray, n_valid: np.ndarray, length: int) -> np.ndarray:
        """Window slots (B, length), oldest first: position j holds n_valid − 1 − j steps back."""
        src = np.clip(n_valid[:, None] - 1 - np.arange(length)[None, :], 0, length - 1)
        return np.take_along_axis(chain[:, :length], src, axis=1)

    # ------------------------------------------------------------------ sampling
    def sample(
        self,
        batch_size: int,
        *,
        n_step: int = 1,
        gamma: float = 0.99,
        beta: float = 1.0,
        seq_len: int | None = None,
    ) -> Batch:
        """Draw a mini-batch (see the module docstring for the law).

        Args:
            batch_size: B >= 1.
            n_step: n >= 1 of the n-step fields.
            gamma: discount γ in [0, 1] of the n-step return.
            beta: importance exponent β in [0, 1] (ignored when uniform).
            seq_len: window length L >= 1 for sequences, None = no windows.

        Raises:
            ValueError: empty buffer or a bad argument.
        """
        _count("batch_size", batch_size, 1)
        _count("n_step", n_step, 1)
        if not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma must lie in [0, 1], got {gamma!r}")
        if not 0.0 <= beta <= 1.0:
            raise ValueError(f"beta must lie in [0, 1], got {beta!r}")
        n_items = len(self)
        if n_items == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        if self.tree is None:
            k = self.rng.integers(0, n_items, size=batch_size)
            idx = np.where(k < self.num_demos, k, k - self.num_demos + self.demo_capacity)
            weights = np.ones(batch_size, np.float64)
        else:
            idx, p, total = self.tree.sample_with_total(batch_size, self.rng)
            weights = (n_items * (p / total)) ** (-beta)
            weights = weights / weights.max()
        return self._gather(idx.astype(np.int64, copy=False), weights, n_step, gamma, seq_len)

    def _gather(self, idx, weights, n_step, gamma, seq_len) -> Batch:
        d = self.data
        t = torch.from_numpy

        def rows(name, at=idx, dtype=None):  # d[name][at] (take is faster than fancy indexing)
            out = d[name].take(at, axis=0)
            return t(out if dtype is None else out.astype(dtype))

        reward = rows("reward", dtype=np.float32)
        next_obs = rows("next_obs")
        terminated = rows("terminated", dtype=np.float32)
        if n_step == 1:  # the n-step fields are the one-step ones (same tensors)
            last = idx
            discount = t(np.full(idx.shape[0], gamma, np.float32))  # cheaper than full_like
            n_fields = (reward, next_obs, terminated, discount)
        else:
            ret, last, count = self._nstep(idx, n_step, gamma)
            n_fields = (
                t(ret.astype(np.float32)),
                rows("next_obs", last),
                rows("terminated", last, np.float32),
                t((gamma ** count.astype(np.float64)).astype(np.float32)),
            )
        seqs = None
        if seq_len is not None:
            seqs = self._sequences(idx, last, _count("seq_len", seq_len, 1), n_step)
        return Batch(
            obs=rows("obs"),
            action=rows("action"),
            reward=reward,
            next_obs=next_obs,
            terminated=terminated,
            truncated=rows("truncated", dtype=np.float32),
            is_demo=rows("is_demo", dtype=np.float32),
            nstep_reward=n_fields[0],
            nstep_next_obs=n_fields[1],
            nstep_terminated=n_fields[2],
            nstep_discount=n_fields[3],
            weights=t(weights.astype(np.float32)),
            indices=idx,
            extras={name: rows(name) for name in self.extra_names},
            sequences=seqs,
        )

    def _sequences(self, idx, last, seq_len: int, n_step: int) -> SequenceBatch:
        d = self.data
        t = torch.from_numpy
        chain, length = self._chain(idx, seq_len)
        slots = self._left_aligned(chain, length, seq_len)
        mask = _mask(length, seq_len)
        obs = d["obs"][slots] * _bcast(mask, d["obs"])
        action = d["action"][slots] * _bcast(mask, d["action"]).astype(d["action"].dtype)
        reward = (d["reward"][slots] * mask).astype(np.float32)
        # the window of length L − 1 at the same end is a prefix of the same chain
        nxt = self._next_history(idx, seq_len, (chain, np.minimum(length, seq_len - 1)))
        nstep = self._next_history(last, seq_len) if n_step > 1 else (None, None, None)
        return SequenceBatch(t(obs), t(action), t(reward), t(mask), t(length), *nxt, *nstep)

    def _next_history(self, end: np.ndarray, seq_len: int, chain=None):
        """History (obs (B, L, ...), mask, length) of next_obs[end]: L − 1 obs to end, then it.

        ``chain``: :meth:`_chain` of ``end`` over at least L − 1 steps with its valid
        count capped at L − 1, when the caller has it.
        """
        d = self.data
        out = np.zeros((end.shape[0], seq_len, *self.obs_shape), np.float32)
        rows = np.arange(end.shape[0])
        if seq_len == 1:
            n_prev = np.zeros(end.shape[0], np.int64)
        else:
            if chain is None:
                chain = self._chain(end, seq_len - 1)
            slots = self._left_aligned(chain[0], chain[1], seq_len - 1)
            n_prev = chain[1]
            prev_mask = _mask(n_prev, seq_len - 1)
            out[:, : seq_len - 1] = d["obs"][slots] * _bcast(prev_mask, d["obs"])
        out[rows, n_prev] = d["next_obs"][end]
        length = n_prev + 1
        t = torch.from_numpy
        return t(out), t(_mask(length, seq_len)), t(length)

    # ------------------------------------------------------------------ priorities
    def update_priorities(self, indices: np.ndarray, td_errors: np.ndarray) -> None:
        """Set p_i = |δ_i| + ε (+ ε_d for demonstrations) for the sampled slots.

        Raises:
            ValueError: uniform buffer, an index out of range, or a non-finite TD error.
        """
        if self.tree is None:
            raise ValueError("update_priorities needs a prioritized buffer (priority=None here)")
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        delta = np.asarray(td_errors, dtype=np.float64).reshape(-1)
        if delta.shape != idx.shape:
            raise ValueError(f"td_errors must have {idx.shape[0]} entries, got {delta.shape[0]}")
        # as uint64 a negative index is huge: one comparison checks both bounds
        if np.count_nonzero(idx.view(np.uint64) >= self.tree.capacity):
            raise ValueError(f"indices must lie in [0, {self.tree.capacity}), got {idx!r}")
        spec = self.priority
        p = np.abs(delta) + spec.eps
        if spec.demo_bonus and self.num_demos:  # else the bonus term is exactly + 0.0
            p = p + spec.demo_bonus * self.data["is_demo"][idx]
        p_max = float(p.max(initial=0.0))  # NaN or inf when a TD error is not finite
        if not p_max < np.inf:
            raise ValueError(f"td_errors must be finite, got {delta!r}")
        if spec.alpha > 1.0:  # p^alpha may overflow (for alpha <= 1 it is <= max(1, p))
            with np.errstate(over="ignore"):
                p_alpha = p**spec.alpha
            if not p_alpha.max(initial=0.0) < np.inf:
                raise ValueError(f"priorities |td| + eps overflow under alpha={spec.alpha}: {p!r}")
        else:
            p_alpha = p**spec.alpha
        self.max_priority = max(self.max_priority, p_max)
        self.tree.set_unchecked(idx, p_alpha)

    def probabilities(self) -> np.ndarray:
        """Sampling probability of every slot, (S,) float64 (zero on empty slots)."""
        if self.tree is None:
            out = np.zeros(self._size_total)
            out[self.valid_indices()] = 1.0 / max(len(self), 1)
            return out
        p = self.tree.get(np.arange(self._size_total))
        return p / p.sum()

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict[str, np.ndarray]:
        """Stored arrays (trimmed to the used slots), counters and priorities."""
        used = self.demo_capacity + self.agent_size
        out = {f"data/{k}": v[:used].copy() for k, v in self.data.items()}
        out["counters"] = np.array(
            [self.num_demos, self.ptr, self.agent_size, self.capacity, self.demo_capacity],
            np.int64,
        )
        out["max_priority"] = np.array(self.max_priority)
        if self.tree is not None:
            out["priorities"] = self.tree.state_dict()["priorities"][:used]
        return out

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_dict` output (same capacities and shapes)."""
        num_demos, ptr, agent_size, cap, dcap = (int(v) for v in state["counters"])
        if (cap, dcap) != (self.capacity, self.demo_capacity):
            raise ValueError(
                f"replay capacities differ: checkpoint (capacity={cap}, demo_capacity={dcap}), "
                f"buffer (capacity={self.capacity}, demo_capacity={self.demo_capacity})"
            )
        used = dcap + agent_size
        for k, v in self.data.items():
            src = np.asarray(state[f"data/{k}"])
            if src.shape[1:] != v.shape[1:]:
                raise ValueError(
                    f"replay field {k!r} has shape {src.shape[1:]}, want {v.shape[1:]}"
                )
            v[:used] = src
            v[used:] = _EMPTY if k == "episode_id" else 0
        self.num_demos, self.ptr, self.agent_size = num_demos, ptr, agent_size
        self.max_priority = float(state["max_priority"])
        if self.tree is not None:
            full = np.zeros(self._size_total)
            full[:used] = state["priorities"]
            self.tree.load_state_dict({"priorities": full})


def _mask(length: np.ndarray, seq_len: int) -> np.ndarray:
    return (np.arange(seq_len)[None, :] < length[:, None]).astype(np.float32)


def _bcast(mask: np.ndarray, like: np.ndarray) -> np.ndarray:
    return mask.reshape(mask.shape + (1,) * (like.ndim - 1))
