"""A vectorised numpy sum tree for proportional prioritized replay.

The tree is a flat float64 array of size 2·C (C = capacity rounded up to a
power of two): node 1 is the root, node k has children 2k and 2k + 1, and the
leaves C … 2C − 1 hold the priorities of items 0 … C − 1. Updates and
prefix-sum searches run over a whole batch at once, one numpy operation per
tree level (log₂ C levels), so a batch costs O(B log C) in vector form rather
than B Python-level walks.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SumTree"]


class SumTree:
    """Sum tree over ``capacity`` non-negative priorities (all zero at start).

    Args:
        capacity: number of items, >= 1.
    """

    def __init__(self, capacity: int) -> None:
        bad_type = isinstance(capacity, bool) or not isinstance(capacity, (int, np.integer))
        if bad_type or capacity < 1:
            raise ValueError(f"capacity must be an integer >= 1, got {capacity!r}")
        self.capacity = int(capacity)
        self._leaves = 1 << max(0, (self.capacity - 1).bit_length())
        self._depth = self._leaves.bit_length() - 1
        self._tree = np.zeros(2 * self._leaves, dtype=np.float64)

    @property
    def total(self) -> float:
        """Sum of all priorities."""
        return float(self._tree[1])

    def get(self, indices: np.ndarray) -> np.ndarray:
        """Priorities of ``indices`` (any int array shape), same shape, float64."""
        return self._tree[self._leaves + self._checked(indices)]

    def set(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Set the priorities of ``indices`` (1-D); with duplicates the last one wins.

        Raises:
            ValueError: an index out of range, or a negative or non-finite priority.
        """
        idx = self._checked(np.asarray(indices).reshape(-1))
        p = np.asarray(priorities, dtype=np.float64).reshape(-1)
        if p.shape != idx.shape:
            raise ValueError(f"priorities must have {idx.shape[0]} entries, got {p.shape[0]}")
        if not np.all(np.isfinite(p)) or np.any(p < 0):
            raise ValueError(f"priorities must be finite and >= 0, got {p!r}")
        if idx.size == 0:
            return
        # keep the last of duplicate indices, explicitly (fancy assignment order is not promised)
        _, last = np.unique(idx[::-1], return_index=True)
        keep = idx.size - 1 - last
        nodes = idx[keep] + self._leaves
        self._tree[nodes] = p[keep]
        for _ in range(self._depth):
            nodes = np.unique(nodes >> 1)
            self._tree[nodes] = self._tree[2 * nodes] + self._tree[2 * nodes + 1]

    def find(self, prefix: np.ndarray) -> np.ndarray:
        """Items whose cumulative-priority interval holds ``prefix`` (1-D), int64.

        Item i is returned for prefix values in [Σ_{j<i} p_j, Σ_{j≤i} p_j); a
        value at or beyond the total (rounding) returns the last item with a
        non-zero priority. Never returns an item of zero priority.

        Raises:
            ValueError: the total priority is zero.
        """
        if not self._tree[1] > 0:
            raise ValueError("cannot sample from a sum tree whose total priority is 0")
        u = np.array(prefix, dtype=np.float64).reshape(-1)
        node = np.ones(u.shape[0], dtype=np.int64)
        for _ in range(self._depth):
            left = self._tree[2 * node]
            right = self._tree[2 * node + 1]
            go_right = ((u >= left) & (right > 0)) | (left <= 0)
            u = np.where(go_right, u - left, u)
            node = 2 * node + go_right
        return node - self._leaves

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
        total = self._tree[1]
        if stratified:
            u = (np.arange(batch_size) + rng.random(batch_size)) * (total / batch_size)
        else:
            u = rng.random(batch_size) * total
        idx = self.find(u)
        return idx, self._tree[self._leaves + idx]

    def state_dict(self) -> dict[str, np.ndarray]:
        """The leaves (C,) float64 (the inner nodes are rebuilt on load)."""
        return {"priorities": self._tree[self._leaves : self._leaves + self.capacity].copy()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Restore :meth:`state_dict` output (checks the capacity)."""
        p = np.asarray(state["priorities"], dtype=np.float64)
        if p.shape != (self.capacity,):
            raise ValueError(f"priorities must have shape ({self.capacity},), got {p.shape}")
        self._tree[:] = 0.0
        self._tree[self._leaves : self._leaves + self.capacity] = p
        for level in range(self._depth - 1, -1, -1):
            lo, hi = 1 << level, 2 << level
            nodes = np.arange(lo, hi)
            self._tree[nodes] = self._tree[2 * nodes] + self._tree[2 * nodes + 1]

    def _checked(self, indices) -> np.ndarray:
        idx = np.asarray(indices)
        if idx.dtype.kind not in "iu":
            raise TypeError(f"indices must be integers, got dtype {idx.dtype}")
        idx = idx.astype(np.int64, copy=False)
        if idx.size and (idx.min() < 0 or idx.max() >= self.capacity):
            raise ValueError(f"indices must lie in [0, {self.capacity}), got {idx!r}")
        return idx
