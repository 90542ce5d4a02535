"""Constrained torque allocation with OSQP.

When the torque a controller wants, u_des, lies outside the box of the torque
and torque-rate limits, find the torque whose task wrench F = J̄ᵀ(u − u_bias)
best matches the desired one in a weighted least-squares sense:

    min_u  ½ (u − u_des)ᵀ (J̄ W J̄ᵀ + ε I) (u − u_des)   s.t.  lo ≤ u ≤ hi

with J̄ the dynamically consistent inverse (n×6), W a diagonal 6×6 wrench
weight and ε a small joint-space regulariser (it fixes the null-space part).
Without binding limits the minimiser is u_des exactly.

Determinism: OSQP's workspace carries state from one solve to the next: its
iterates, the step size ρ (adapted during a solve) and, with its own Ruiz
scaling on, scaled data that made a repeated identical solve differ in the
15th digit (measured with osqp 1.1.3). So OSQP's scaling is off and the
problem is Jacobi-scaled here instead (x = s ∘ u with s = √diag(P), which
gives the scaled Hessian a unit diagonal), ρ is restored to its initial
value on every call, and the iterates start from the primal and dual warm
start passed in, which the controllers keep in their Context. The result is
then a function of the arguments alone, so two simulations from the same
Context give bitwise identical torques.

Failure: if OSQP stops without a solution (e.g. "maximum iterations
reached"), the result is the unconstrained torque clipped to the box, with
``failed=True``; nothing is raised, and the caller reports the flag.
"""

from typing import NamedTuple

import numpy as np
import osqp
import scipy.sparse as sp

#: OSQP status values accepted as a solution: 1 solved, 2 solved inaccurate.
_SOLVED = (1, 2)


class Allocation(NamedTuple):
    """Result of :meth:`TorqueAllocator.solve`.

    Attributes:
        u: (n,) torque within the bounds, N·m.
        saturated: True when a bound is active, i.e. u_des lies outside the
            box (the unconstrained minimiser is then infeasible).
        y: (n,) dual variables of the box constraint (warm start of the next
            solve); zeros after a failure.
        failed: True when OSQP did not solve the problem and ``u`` is the
            clipped unconstrained torque.
        status: OSQP's status text.
    """

    u: np.ndarray
    saturated: bool
    y: np.ndarray
    failed: bool
    status: str


class TorqueAllocator:
    """OSQP weighted least-squares torque allocation, warm-started from the caller.

    The solver workspace is a cache: ρ is reset and the iterates are warm
    started from the arguments on every call (see the module docstring).

    Args:
        n: number of joints.
        wrench_weight: (6,) diagonal of W, Drake order (rot, trans).
        regularization: ε, weight of the joint-space term.
        eps: OSQP absolute and relative tolerance.
        max_iter: OSQP iteration limit per solve.
    """

    def __init__(
        self,
        n: int,
        wrench_weight: np.ndarray | None = None,
        regularization: float = 1e-4,
        eps: float = 1e-9,
        max_iter: int = 4000,
    ) -> None:
        if not isinstance(n, int) or n < 1:
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        if not (isinstance(max_iter, int) and max_iter >= 1):
            raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
        self.n = n
        w = np.ones(6) if wrench_weight is None else np.asarray(wrench_weight, dtype=float)
        if w.shape != (6,) or np.any(w <= 0):
            raise ValueError(f"wrench_weight must be 6 values > 0, got {wrench_weight!r}")
        self._w = w
        for name, value in (("regularization", regularization), ("eps", eps)):
            if not (isinstance(value, (int, float)) and 0 < value < np.inf):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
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
            # OSQP's polish prints "Polishing not needed" to stdout whatever
            # `verbose` says; the active-set refinement below does its job.
            polishing=False,
            verbose=False,
            max_iter=max_iter,
            adaptive_rho=1,  # iteration-based adaptation (never wall-time based)
            scaling=0,  # Jacobi scaling is done in solve(), deterministically
        )
        self._rho0 = float(self._solver.settings.rho)

    def solve(
        self,
        u_des: np.ndarray,
        J_bar: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        u_warm: np.ndarray | None = None,
        y_warm: np.ndarray | None = None,
    ) -> Allocation:
        """Allocate torques.

        Args:
            u_des: (n,) desired torque, N·m.
            J_bar: (n, 6) dynamically consistent inverse of the Jacobian.
            lower: (n,) lower torque bound, N·m.
            upper: (n,) upper torque bound, N·m.
            u_warm: (n,) primal warm start (e.g. the previous torque), N·m;
                None = u_des.
            y_warm: (n,) dual warm start (the previous solve's ``y``); None = 0.

        Returns:
            :class:`Allocation`. Never raises on a solver failure.
        """
        n = self.n
        u_des = np.asarray(u_des, dtype=float)
        clipped = np.clip(u_des, lower, upper)
        if np.array_equal(clipped, u_des):  # no bound binds: u_des is the minimiser
            return Allocation(u_des.copy(), False, np.zeros(n), False, "unconstrained")
        P = J_bar @ (self._w[:, None] * J_bar.T) + self._reg * np.eye(n)
        if not (np.isfinite(P).all() and np.isfinite(clipped).all()):
            return self._fallback(u_des, clipped, "non-finite problem data")
        # Jacobi scaling x = s ∘ u: P̃ = P / (s sᵀ) has a unit diagonal.
        scale = np.sqrt(np.diag(P))
        P_s = P / np.outer(scale, scale)
        solver = self._solver
        solver.update(
            Px=P_s[self._rows, self._cols],
            q=-P_s @ (scale * u_des),
            l=scale * lower,
            u=scale * upper,
        )
        solver.update_settings(rho=self._rho0)  # forget the ρ adapted by earlier solves
        x0 = np.clip(u_des if u_warm is None else u_warm, lower, upper)
        y0 = np.zeros(n) if y_warm is None else np.asarray(y_warm, dtype=float) / scale
        solver.warm_start(x=scale * x0, y=y0)
        result = solver.solve(raise_error=False)
        if result.info.status_val not in _SOLVED or not np.isfinite(result.x).all():
            return self._fallback(u_des, clipped, str(result.info.status))
        u = np.clip(np.asarray(result.x, dtype=float) / scale, lower, upper)
        y = np.asarray(result.y, dtype=float) * scale  # duals of lo ≤ u ≤ hi
        refined = _refine_active_set(P, u_des, lower, upper, u, y)
        if refined is not None:
            u, y = refined
        return Allocation(u, True, y, False, str(result.info.status))

    def _fallback(self, u_des: np.ndarray, clipped: np.ndarray, status: str) -> Allocation:
        return Allocation(clipped, True, np.zeros(self.n), True, status)


def _refine_active_set(
    P: np.ndarray,
    u_des: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    u: np.ndarray,
    y: np.ndarray,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Exact solution on the active set that ADMM found (OSQP's polish, done here).

    Fixes the components whose dual is non-zero at their bound and solves the
    free components' equality-constrained problem exactly. Returns ``(u, y)``
    (N·m, and duals with OSQP's sign: y < 0 at a lower bound, y > 0 at an upper)
    when the result satisfies the KKT conditions of the box QP, else None (the
    ADMM solution stands).
    """
    at_lower = (y < 0) & (u <= lower + 1e-9 * (1 + np.abs(lower)))
    at_upper = (y > 0) & (u >= upper - 1e-9 * (1 + np.abs(upper)))
    fixed = at_lower | at_upper
    refined = np.where(at_lower, lower, np.where(at_upper, upper, u))
    free = ~fixed
    if free.any():
        rhs = P[free] @ u_des - P[np.ix_(free, fixed)] @ refined[fixed]
        try:
            refined[free] = np.linalg.solve(P[np.ix_(free, free)], rhs)
        except np.linalg.LinAlgError:
            return None
    gradient = P @ (refined - u_des)
    tol = 1e-9 * (1 + np.abs(gradient).max())
    kkt = (
        np.all(refined[free] >= lower[free] - tol)
        and np.all(refined[free] <= upper[free] + tol)
        and np.all(gradient[at_lower] >= -tol)
        and np.all(gradient[at_upper] <= tol)
    )
    if not kkt:
        return None
    return np.clip(refined, lower, upper), np.where(fixed, -gradient, 0.0)

