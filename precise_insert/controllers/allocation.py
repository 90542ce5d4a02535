"""Constrained torque allocation with OSQP.

When the torque a controller wants, u_des, lies outside the box of the torque
and torque-rate limits, find the torque whose task wrench F = J̄ᵀ(u − u_bias)
best matches the desired one in a weighted least-squares sense:

    min_u  ½ (u − u_des)ᵀ (J̄ W J̄ᵀ + ε I) (u − u_des)   s.t.  lo ≤ u ≤ hi

with J̄ the dynamically consistent inverse (n×6), W a diagonal 6×6 wrench
weight and ε a small joint-space regulariser (it fixes the null-space part).
Without binding limits the minimiser is u_des exactly.
"""

import numpy as np
import osqp
import scipy.sparse as sp


class TorqueAllocator:
    """OSQP weighted least-squares torque allocation, warm-started each call.

    The solver workspace is a cache: every solve warm-starts from the primal
    guess passed in (the previous torque, which the controllers keep in their
    Context) with zero duals, so a result depends on its arguments only.

    Args:
        n: number of joints.
        wrench_weight: (6,) diagonal of W, Drake order (rot, trans).
        regularization: ε, weight of the joint-space term.
        eps: OSQP absolute and relative tolerance.
    """

    def __init__(
        self,
        n: int,
        wrench_weight: np.ndarray | None = None,
        regularization: float = 1e-4,
        eps: float = 1e-9,
    ) -> None:
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n!r}")
        self.n = n
        w = np.ones(6) if wrench_weight is None else np.asarray(wrench_weight, dtype=float)
        if w.shape != (6,) or np.any(w <= 0):
            raise ValueError(f"wrench_weight must be 6 values > 0, got {wrench_weight!r}")
        self._w = w
        self._reg = float(regularization)
        rows, cols = np.triu_indices(n)
        order = np.lexsort((rows, cols))  # CSC order: by column, then row
        self._rows, self._cols = rows[order], cols[order]
        pattern = sp.csc_matrix((np.ones(len(self._rows)), (self._rows, self._cols)), shape=(n, n))
        pattern.sort_indices()
        self._solver = osqp.OSQP()
        self._solver.setup(
            P=pattern,
            q=np.zeros(n),
            A=sp.identity(n, format="csc"),
            l=-np.ones(n),
            u=np.ones(n),
            eps_abs=eps,
            eps_rel=eps,
            polishing=True,
            verbose=False,
            max_iter=4000,
        )

    def solve(
        self,
        u_des: np.ndarray,
        J_bar: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        u_warm: np.ndarray | None = None,
    ) -> tuple[np.ndarray, bool]:
        """Allocate torques.

        Args:
            u_des: (n,) desired torque, N·m.
            J_bar: (n, 6) dynamically consistent inverse of the Jacobian.
            lower: (n,) lower torque bound, N·m.
            upper: (n,) upper torque bound, N·m.
            u_warm: (n,) warm start (e.g. the previous torque), N·m.

        Returns:
            (u, saturated): u (n,) N·m within the bounds; saturated is True
            when any bound is active (|u − u_des| > 1e-9 relative).

        Raises:
            RuntimeError: OSQP did not solve the problem.
        """
        P = J_bar @ (self._w[:, None] * J_bar.T) + self._reg * np.eye(self.n)
        q = -P @ u_des
        self._solver.update(Px=P[self._rows, self._cols], q=q, l=lower, u=upper)
        x0 = np.clip(u_des if u_warm is None else u_warm, lower, upper)
        self._solver.warm_start(x=x0, y=np.zeros(self.n))
        result = self._solver.solve(raise_error=False)
        if result.info.status_val not in (1, 2):  # solved, solved inaccurate
            raise RuntimeError(f"OSQP torque allocation failed: {result.info.status}")
        u = np.clip(np.asarray(result.x, dtype=float), lower, upper)
        saturated = bool(np.any(np.abs(u - u_des) > 1e-9 * (1.0 + np.abs(u_des))))
        return u, saturated
