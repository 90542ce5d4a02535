"""A vectorised numpy sum tree (K-ary) for proportional prioritized replay.

Level 0 holds the priorities of items 0 … C − 1 (padded with zeros to a
multiple of K); entry b of level l + 1 is the sum of block b (entries
b·K … b·K + K − 1) of level l; the top level is one block of K entries whose
sum is the total. With K = 32 a capacity of 10⁶ needs 4 levels, and a whole
batch moves down one level per handful of numpy operations on (B, K)
arrays (gather the block, cumulative sum, count), so sampling and updating
B items cost O(B·K·log_K C) in vector form, not B Python-level walks. A
binary tree would need 20 levels (and 5× the numpy calls) at 10⁶.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SumTree"]


class SumTree:
    """Sum tree over ``capacity`` non-negative priorities (all zero at start).

    Args:
        capacity: number of items, >= 1.
        branching: K, children per node, >= 2.
    """

    def __init__(self, capacity: int, branching: int = 32) -> None:
        bad_type = isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer))
        if bad_type or capacity < 1:
            raise ValueError(f"capacity must be an integer >= 1, got {capacity!r}")
        if isinstance(branching, bool) or not isinstance(branching, int) or branching < 2:
            raise ValueError(f"branching must be an integer >= 2, got {branching!r}")
        self.capacity = int(capacity)
        self.K = k = branching
        self._upper = np.triu(np.ones((k, k)))  # v @ upper = cumulative sums along a row
        sizes = [-(-self.capacity // k) * k]
        while sizes[-1] > k:
            sizes.append(-(-(sizes[-1] // k) // k) * k)
        self._levels = [np.zeros(n, dtype=np.float64) for n in sizes]
        self._blocks = [lvl.reshape(-1, k) for lvl in self._levels]  # (n / K, K) views
        self._consts: dict[int, tuple[np.ndarray, ...]] = {}  # see _batch_consts

    @property
    def total(self) -> float:
        """Sum of all priorities."""
        return float(np.add.reduce(self._levels[-1]))  # = .sum(), without its wrapper

    def get(self, indices: np.ndarray) -> np.ndarray:
        """Priorities of ``indices`` (any int array shape), same shape, float64."""
        return self._levels[0][self._checked(indices)]

    def set(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set the priorities of ``indices`` (1-D); with duplicates the last one wins.

        Raises:
            ValueError: an index out of range, or a negative or non-finite priority.
        """
        idx = self._checked(np.asarray(indices).reshape(-1))
        p = np.asarray(priorities, dtype=np.float64).reshape(-1)
        if p.shape != idx.shape:
            raise ValueError(f"priorities must have {idx.shape[0]} entries, got {p.shape[0]}")
        if idx.size == 0:
            return
        # min is NaN when any entry is NaN, so one comparison each catches NaN, < 0 and inf
        if not (p.min() >= 0.0 and p.max() < np.inf):
            raise ValueError(f"priorities must be finite and >= 0, got {p!r}")
        self.set_unchecked(idx, p)

    def set_unchecked(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """:meth:`set` for callers that have checked their input (the PER update path).

        Args:
            indices: (N,) int64, each in [0, capacity).
            priorities: (N,) float64, finite and >= 0.
        """
        idx, p = indices, priorities
        if idx.size > 1 and np.count_nonzero(idx[1:] <= idx[:-1]):
            # duplicates possible: keep the last of each, explicitly (fancy assignment
            # order is not promised); strictly increasing indices have none
            _, last = np.unique(idx[::-1], return_index=True)
            keep = idx.size - 1 - last
            idx, p = idx[keep], p[keep]
        self._levels[0][idx] = p
        b = idx
        k = self.K
        for lower, upper in zip(self._blocks[:-1], self._levels[1:], strict=True):
            if lower.shape[0] <= idx.size:  # a level of few blocks: all sums at once
                upper[: lower.shape[0]] = np.add.reduce(lower, axis=1)  # (the same row sums)
                continue
            b = b // k  # duplicates write the same sum: harmless
            upper[b] = np.add.reduce(lower.take(b, axis=0), axis=1)  # = .sum(axis=1)

    def find(self, prefix: np.ndarray) -> np.ndarray:
        """Items whose cumulative-priority interval holds ``prefix`` (1-D), int64.

        Item i is returned for prefix values in [Σ_{j<i} p_j, Σ_{j≤i} p_j); a
        value at or beyond the total (rounding) returns the last item with a
        non-zero priority. Never returns an item of zero priority.

        Raises:
            ValueError: the total priority is zero.
        """
        if not self.total > 0:
            raise ValueError("cannot sample from a sum tree whose total priority is 0")
        return self._find(np.array(prefix, dtype=np.float64).reshape(-1))

    def _find(self, u: np.ndarray) -> np.ndarray:
        """:meth:`find` without the checks; ``u`` (B,) float64 is not modified."""
        n = u.shape[0]
        _, _, base = self._batch_consts(n)
        last = len(self._blocks) - 1
        b = None  # block of each row in the current level (the top level has one)
        for depth, blocks in enumerate(reversed(self._blocks)):
            if depth == 0:
                # every row reads the one top block: its cumulative sums once. Two
                # copies, not one: BLAS rounds a one-row product (gemv) differently
                # from the rows of a (B, K) product, which this reproduces for B >= 2.
                vals = blocks if n == 1 else np.repeat(blocks, 2, axis=0)
                cs = (vals @ self._upper)[:1]
                vals = vals[:1]
            else:
                # (B, K): the block of each row (take is faster than fancy indexing)
                vals = blocks.take(b, axis=0)
                cs = vals @ self._upper  # cumulative sums (one BLAS call beats np.cumsum)
            above = cs > u[:, None]
            j = above.argmax(axis=1)  # first entry whose cumulative sum exceeds u
            if np.count_nonzero(above[:, -1]) < n:  # (count_nonzero: cheaper than .all())
                over = cs[:, -1] <= u  # u beyond the block's sum (rounding): last non-zero
                if over.any():
                    rows = vals if depth > 0 else np.broadcast_to(vals, (n, self.K))
                    j[over] = self.K - 1 - np.argmax(rows[over, ::-1] > 0, axis=1)
            if depth < last:  # the leaf level needs no remainder
                before = cs - vals  # the sum before entry j
                u = u - (before[0].take(j) if depth == 0 else before.take(base + j))
            b = j if depth == 0 else b * self.K + j
        return b

    def sample(self, batch_size: int, rng: np.random.Generator, *, stratified: bool = True):
        """Draw ``batch_size`` items with probability p_i / Σ p.

        Args:
            batch_size: >= 1.
            rng: the generator of the draw.
            stratified: one uniform draw in each of ``batch_size`` equal
                segments of [0, total) (lower variance; same marginal law), else
                independent draws.

        Returns:
            (indices (B,) int64, priorities (B,) float64).
        """
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {batch_size!r}")
        idx, p, _ = self.sample_with_total(batch_size, rng, stratified)
        return idx, p

    def sample_with_total(
        self, batch_size: int, rng: np.random.Generator, stratified: bool = True
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """:meth:`sample` without the batch-size check (the caller's job), also returning Σ p.

        Returns:
            (indices (B,) int64, priorities (B,) float64, total priority Σ p),
            the total as read before the draw (for importance weights).
        """
        total = self.total
        if not total > 0:
            raise ValueError("cannot sample from a sum tree whose total priority is 0")
        if stratified:
            u = (self._batch_consts(batch_size)[1] + rng.random(batch_size)) * (total / batch_size)
        else:
            u = rng.random(batch_size) * total
        idx = self._find(u)
        return idx, self._levels[0].take(idx), total

    def state_dict(self) -> dict[str, np.ndarray]:
        """The leaves (C,) float64 (the upper levels are rebuilt on load)."""
        return {"priorities": self._levels[0][: self.capacity].copy()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_dict` output (checks the capacity)."""
        p = np.asarray(state["priorities"], dtype=np.float64)
        if p.shape != (self.capacity,):
            raise ValueError(f"priorities must have shape ({self.capacity},), got {p.shape}")
        if not np.all(np.isfinite(p)) or np.any(p < 0):
            raise ValueError("priorities must be finite and >= 0")
        self._levels[0][:] = 0.0
        self._levels[0][: self.capacity] = p
        for lower, upper in zip(self._levels[:-1], self._levels[1:], strict=True):
            sums = lower.reshape(-1, self.K).sum(axis=1)
            upper[:] = 0.0
            upper[: sums.shape[0]] = sums

    def _batch_consts(self, n: int) -> tuple[np.ndarray, ...]:
        """Read-only (zeros (n,) int64, arange (n,) float64, arange(n)·K int64), cached."""
        consts = self._consts.get(n)
        if consts is None:
            ar = np.arange(n, dtype=np.int64)
            consts = (np.zeros(n, np.int64), ar.astype(np.float64), ar * self.K)
            for c in consts:
                c.setflags(write=False)
            if len(self._consts) < 16:  # a few batch sizes in practice
                self._consts[n] = consts
        return consts

    def _checked(self, indices) -> np.ndarray:
        idx = np.asarray(indices)
        if idx.dtype.kind not in "iu":
            raise TypeError(f"indices must be integers, got dtype {idx.dtype}")
        idx = idx.astype(np.int64, copy=False)
        if idx.size and (idx.min() < 0 or idx.max() >= self.capacity):
            raise ValueError(f"indices must lie in [0, {self.capacity}), got {idx!r}")
        return idx
