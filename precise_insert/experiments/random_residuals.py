"""Seed 004's random baselines: residual torques drawn instead of the actor's output.

Seed 004 § VI-A: "instead of the actor net output, the residual policy
consists of randomly sampled actions in the same output range. We compare
uniform sampling and two of the standard noise processes for exploration …
Gaussian noise ('normal') and Ornstein-Uhlenbeck ('ou'), both with different
σ" (footnote 1: OU with θ = 1 and dt = 0.01). The paper does not give its σ
values; ours are stated where the baselines are configured (``s004.py``).

Conventions (our reading, the paper is silent on them):

- uniform: each torque ~ U(−limit, limit), independently per step and axis.
- normal: each torque ~ N(0, σ²), independently per step, clipped to ±limit.
- ou: x_0 = 0 at every episode start (the usual reset of the exploration
  process, as in OpenAI Baselines' ``OrnsteinUhlenbeckActionNoise`` with
  μ = 0), x_{k+1} = x_k − θ·x_k·dt + σ·√dt·ξ_k, ξ_k ~ N(0, 1); the applied
  torque is x_k clipped to ±limit (the process itself is not clipped).
  With θ = 1, dt = 0.01 the process is slow: Var(x_k) = σ²·dt·(1 − a^{2k}) /
  (1 − a²), a = 1 − θ·dt, i.e. std ≈ 0.1·σ·√k for k ≪ 100 and → 0.71·σ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["KINDS", "OU_DT", "OU_THETA", "RandomResidual", "ou_variance"]

KINDS = ("uniform", "normal", "ou")
OU_THETA, OU_DT = 1.0, 0.01  # seed 004, footnote 1


@dataclass(frozen=True)
class RandomResidual:
    """One random baseline.

    Attributes:
        kind: "uniform", "normal" or "ou".
        sigma: σ of "normal" and "ou", N·m (ignored, and must be 0, for "uniform").
        limit: bound of each residual torque, N·m (seed 004: 3).
    """

    kind: str
    sigma: float = 0.0
    limit: float = 3.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, got {self.kind!r}")
        if not (isinstance(self.limit, (int, float)) and math.isfinite(self.limit)
                and self.limit > 0):
            raise ValueError(f"limit must be a finite number > 0 (N·m), got {self.limit!r}")
        if not (isinstance(self.sigma, (int, float)) and math.isfinite(self.sigma)):
            raise ValueError(f"sigma must be a finite number (N·m), got {self.sigma!r}")
        if self.kind == "uniform" and self.sigma != 0:
            raise ValueError(f"sigma applies to 'normal' and 'ou' only, got {self.sigma!r} "
                             "for 'uniform'")
        if self.kind != "uniform" and self.sigma <= 0:
            raise ValueError(f"sigma must be > 0 for {self.kind!r}, got {self.sigma!r}")

    @property
    def name(self) -> str:
        """File-safe name, e.g. ``uniform``, ``normal_s1.5``, ``ou_s1.5``."""
        return self.kind if self.kind == "uniform" else f"{self.kind}_s{self.sigma:g}"

    @property
    def label(self) -> str:
        """Table label, e.g. ``Random residual, normal σ = 1.5 N·m``."""
        if self.kind == "uniform":
            return f"Random residual, uniform ±{self.limit:g} N·m"
        extra = f", θ = {OU_THETA:g}, dt = {OU_DT:g}" if self.kind == "ou" else ""
        return f"Random residual, {self.kind} σ = {self.sigma:g} N·m{extra}"

    def episode(self, steps: int, size: int, rng: np.random.Generator) -> np.ndarray:
        """The residual torques of one episode.

        Args:
            steps: policy steps T.
            size: torques per step (2: [τx, τy]).
            rng: the seeded generator of all draws.

        Returns:
            (T, size) torques, N·m, each within ±``limit``.
        """
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {steps!r}")
        if self.kind == "uniform":
            return rng.uniform(-self.limit, self.limit, size=(steps, size))
        if self.kind == "normal":
            x = self.sigma * rng.standard_normal((steps, size))
        else:
            xi = rng.standard_normal((steps, size))
            x = np.empty((steps, size))
            state = np.zeros(size)
            for k in range(steps):
                x[k] = state
                state = state - OU_THETA * state * OU_DT + self.sigma * math.sqrt(OU_DT) * xi[k]
        return np.clip(x, -self.limit, self.limit)


def ou_variance(sigma: float, k: int) -> float:
    """Var(x_k) of the unclipped OU recursion from x_0 = 0 (see the module docstring), N·m²."""
    a = 1.0 - OU_THETA * OU_DT
    return sigma**2 * OU_DT * (1.0 - a ** (2 * k)) / (1.0 - a**2)
