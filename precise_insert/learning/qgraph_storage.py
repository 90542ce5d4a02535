"""A numpy array that grows by doubling, for append-only tables (the Qgraph's)."""

from __future__ import annotations

from typing import Any

import numpy as np


class GrowingArray:
    """Append-only 1-D numpy array with amortised O(1) appends.

    ``data`` is a view of the filled part; it is invalidated by the next
    append that reallocates, so do not keep it across appends.
    """

    def __init__(self, dtype: Any, capacity: int = 1024) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity!r}")
        self._buf = np.zeros(capacity, dtype=dtype)
        self._n = 0

    def __len__(self) -> int:
        return self._n

    @property
    def data(self) -> np.ndarray:
        """View of the filled entries, shape (len,)."""
        return self._buf[: self._n]

    def append(self, value: Any) -> None:
        if self._n == self._buf.shape[0]:
            grown = np.zeros(2 * self._buf.shape[0], dtype=self._buf.dtype)
            grown[: self._n] = self._buf
            self._buf = grown
        self._buf[self._n] = value
        self._n += 1

    def extend(self, values: Any) -> None:
        """Append a sequence of values at once."""
        values = np.asarray(values, dtype=self._buf.dtype).reshape(-1)
        need = self._n + values.shape[0]
        if need > self._buf.shape[0]:
            grown = np.zeros(max(need, 2 * self._buf.shape[0]), dtype=self._buf.dtype)
            grown[: self._n] = self._buf[: self._n]
            self._buf = grown
        self._buf[self._n : need] = values
        self._n = need

    def __getitem__(self, index: int) -> Any:
        if not 0 <= index < self._n:
            raise IndexError(f"index {index!r} out of range for length {self._n}")
        return self._buf[index]

    def __setitem__(self, index: int, value: Any) -> None:
        if not 0 <= index < self._n:
            raise IndexError(f"index {index!r} out of range for length {self._n}")
        self._buf[index] = value
