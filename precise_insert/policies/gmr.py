"""GMM/GMR initial policy of seed 001 (eqs 5-15), on scikit-learn's GaussianMixture.

A Gaussian mixture is fitted to the joint samples x = [a, s] (action first,
then state, as in seed 001 eq 5) with k-means initialisation and EM
(scikit-learn), the number of components K chosen by the smallest BIC
(eq 11). Gaussian mixture regression then gives the policy a = Π(s) as the
conditional mean of a given s (eqs 12-15):

    h_k(s)  = λ_k N(s | μ_k^s, Σ_k^s) / Σ_i λ_i N(s | μ_i^s, Σ_i^s)
    μ̂_k(s) = μ_k^a + Σ_k^{as} (Σ_k^s)⁻¹ (s − μ_k^s)
    Σ̂_k    = Σ_k^a − Σ_k^{as} (Σ_k^s)⁻¹ Σ_k^{sa}
    a       = Σ_k h_k(s) μ̂_k(s)

The paper's eq 15 writes Σ h_k Σ̂_k for the mean, a slip: the conditional
mean of the mixture is Σ h_k μ̂_k, which is what is computed here.

Numerics: every dimension is standardised (zero mean, unit standard
deviation over the training data) before fitting, so that ``reg_covar`` —
added to the covariance diagonals — is relative to the data's spread and
millinewton forces sit beside micrometre steps. GMR is affine-equivariant, so
conditioning in standardised coordinates and mapping back is exact.
Responsibilities are computed in log space (log-sum-exp), and states more
than 1e6 standard deviations from the data mean are clipped there, so
prediction returns finite values for any finite state.

This module imports numpy, scipy and scikit-learn; never torch. The Drake
system form is :class:`~precise_insert.policies.gmr_system.GmrPolicySystem`.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import cho_factor, cho_solve, solve_triangular
from scipy.special import logsumexp

from precise_insert.atomic import write_npz_atomically

__all__ = ["GmrPolicy", "FORMAT_VERSION"]

FORMAT_VERSION = 1
_Z_CLIP = 1e6  # standard deviations; keeps Mahalanobis distances finite
_FIELDS = (
    "format_version",
    "dim_a",
    "weights",
    "means_z",
    "covariances_z",
    "offset",
    "scale",
    "action_low",
    "action_high",
)


def _finite_array(name: str, value: ArrayLike, ndim: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a numeric array, got {value!r}") from err
    if arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimensions, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return arr


def _seed_int(seed: int | np.random.Generator) -> int:
    """An int for scikit-learn's ``random_state`` from an int or a numpy Generator."""
    if isinstance(seed, np.random.Generator):
        return int(seed.integers(0, 2**31 - 1))
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an int or numpy.random.Generator, got {seed!r}")
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed!r}")
    return int(seed)


class GmrPolicy:
    """Gaussian mixture over [a, s] with GMR prediction a = E[a | s].

    Build with :meth:`fit` from demonstrations, with :meth:`from_mixture` from
    known parameters, or with :meth:`load` from a file written by :meth:`save`.
    Calling the policy, ``policy(s)``, is ``policy.predict(s)``.

    The mixture is kept in standardised coordinates z = (x − offset) / scale;
    :attr:`weights`, :attr:`means` and :attr:`covariances` report it in the
    data's own units.

    Args:
        weights: mixture weights λ_k, shape (K,), positive, summing to 1.
        means_z: component means in standardised coordinates, shape (K, D),
            D = dim_a + dim_s, action dimensions first.
        covariances_z: component covariances, standardised, shape (K, D, D),
            symmetric positive definite.
        dim_a: number of action dimensions (the first dim_a of D).
        offset: shift of the standardisation, data units, shape (D,).
        scale: positive scale of the standardisation, data units, shape (D,).
        action_low: lower action bound used by ``predict(clip=True)``, (dim_a,);
            may be −inf.
        action_high: upper action bound, (dim_a,), ≥ action_low; may be +inf.
        bic: optional {K: BIC} of the model selection, for reporting.
    """

    def __init__(
        self,
        *,
        weights: ArrayLike,
        means_z: ArrayLike,
        covariances_z: ArrayLike,
        dim_a: int,
        offset: ArrayLike,
        scale: ArrayLike,
        action_low: ArrayLike,
        action_high: ArrayLike,
        bic: dict[int, float] | None = None,
    ) -> None:
        w = _finite_array("weights", weights, 1)
        mu = _finite_array("means_z", means_z, 2)
        cov = _finite_array("covariances_z", covariances_z, 3)
        n_k, dim = mu.shape
        if w.shape != (n_k,) or np.any(w <= 0.0) or abs(w.sum() - 1.0) > 1e-6:
            raise ValueError(f"weights must be {n_k} positive numbers summing to 1, got {w!r}")
        if cov.shape != (n_k, dim, dim):
            raise ValueError(
                f"covariances_z must have shape {(n_k, dim, dim)}, got shape {cov.shape}"
            )
        if isinstance(dim_a, bool) or not isinstance(dim_a, (int, np.integer)):
            raise TypeError(f"dim_a must be an int, got {dim_a!r}")
        if not 1 <= dim_a < dim:
            raise ValueError(f"dim_a must be in [1, {dim - 1}] for D = {dim}, got {dim_a!r}")
        off = _finite_array("offset", offset, 1)
        sc = _finite_array("scale", scale, 1)
        if off.shape != (dim,) or sc.shape != (dim,) or np.any(sc <= 0.0):
            raise ValueError(
                f"offset and scale must have shape ({dim},) with scale > 0, got {off!r}, {sc!r}"
            )
        lo = np.asarray(action_low, dtype=float)
        hi = np.asarray(action_high, dtype=float)
        if (
            lo.shape != (dim_a,)
            or hi.shape != (dim_a,)
            or np.any(np.isnan(lo) | np.isnan(hi))
            or np.any(hi < lo)
        ):
            raise ValueError(
                f"action_low/action_high must have shape ({dim_a},) with low <= high, "
                f"got {lo!r}, {hi!r}"
            )
        if not np.allclose(cov, np.swapaxes(cov, 1, 2), rtol=1e-9, atol=1e-12):
            raise ValueError("covariances_z must be symmetric")
        self._w, self._mu, self._cov = w, mu, 0.5 * (cov + np.swapaxes(cov, 1, 2))
        self._dim_a, self._off, self._sc, self._lo, self._hi = int(dim_a), off, sc, lo, hi
        self.bic: dict[int, float] = dict(bic) if bic else {}
        self._precompute()

    # -- construction ------------------------------------------------------

    def _precompute(self) -> None:
        """Cholesky factors, GMR gains and conditional covariances per component."""
        da = self._dim_a
        n_k, dim = self._mu.shape
        ds = dim - da
        self._prec_chol = np.empty((n_k, ds, ds))  # L_k⁻¹ with Σ_k^s = L_k L_kᵀ
        self._log_norm = np.empty(n_k)
        self._gain = np.empty((n_k, da, ds))
        self._cond_cov = np.empty((n_k, da, da))
        for k in range(n_k):
            try:
                np.linalg.cholesky(self._cov[k])  # positive-definiteness check
            except np.linalg.LinAlgError:
                raise ValueError(
                    f"covariances_z[{k}] must be positive definite, got {self._cov[k]!r}"
                ) from None
            s_ss = self._cov[k, da:, da:]
            s_as = self._cov[k, :da, da:]
            chol = np.linalg.cholesky(s_ss)
            self._prec_chol[k] = solve_triangular(chol, np.eye(ds), lower=True)
            self._log_norm[k] = -np.log(np.diag(chol)).sum() - 0.5 * ds * np.log(2.0 * np.pi)
            self._gain[k] = cho_solve(cho_factor(s_ss, lower=True), s_as.T).T
            self._cond_cov[k] = self._cov[k, :da, :da] - self._gain[k] @ s_as.T

    @classmethod
    def from_mixture(
        cls,
        *,
        weights: ArrayLike,
        means: ArrayLike,
        covariances: ArrayLike,
        dim_a: int,
        action_low: ArrayLike | None = None,
        action_high: ArrayLike | None = None,
    ) -> GmrPolicy:
        """A policy from a known mixture over [a, s] in data units (no standardisation).

        Args:
            weights: (K,) mixture weights.
            means: (K, D) means, actions first.
            covariances: (K, D, D) SPD covariances.
            dim_a: number of action dimensions.
            action_low: (dim_a,) clip bound; default −inf (no clipping).
            action_high: (dim_a,) clip bound; default +inf.
        """
        mu = _finite_array("means", means, 2)
        dim = mu.shape[1]
        n_a = dim_a if isinstance(dim_a, (int, np.integer)) and dim_a > 0 else 1
        return cls(
            weights=weights,
            means_z=mu,
            covariances_z=covariances,
            dim_a=dim_a,
            offset=np.zeros(dim),
            scale=np.ones(dim),
            action_low=np.full(n_a, -np.inf) if action_low is None else action_low,
            action_high=np.full(n_a, np.inf) if action_high is None else action_high,
        )

    @classmethod
    def fit(
        cls,
        states: ArrayLike,
        actions: ArrayLike,
        *,
        k_range: Iterable[int] = range(1, 9),
        seed: int | np.random.Generator,
        reg_covar: float = 1e-4,
        n_init: int = 2,
        max_iter: int = 500,
        tol: float = 1e-5,
    ) -> GmrPolicy:
        """Fit the mixture to demonstrations and pick K by minimum BIC.

        For each K in ``k_range`` (K ≤ number of samples), scikit-learn's
        ``GaussianMixture`` (full covariances, k-means initialisation, EM) is
        fitted to the standardised [a, s] samples; BIC = n_p ln N − 2 ln L̂
        (eq 11, with the total log-likelihood: the paper's J is a mean per
        sample, but BIC needs the total for the trade-off to mean anything).

        Args:
            states: (N, dim_s) states, data units (e.g. N, m).
            actions: (N, dim_a) actions, data units (e.g. m).
            k_range: candidate numbers of components.
            seed: int or numpy Generator; same seed, same model, bitwise.
            reg_covar: added to standardised covariance diagonals (> 0).
            n_init: EM restarts per K (k-means each), best kept.
            max_iter: EM iteration limit.
            tol: EM convergence threshold on the mean log-likelihood gain.

        Returns:
            The fitted policy, with ``bic`` = {K: BIC}.
        """
        from sklearn.mixture import GaussianMixture

        s = _finite_array("states", states, 2)
        a = _finite_array("actions", actions, 2)
        if s.shape[0] != a.shape[0]:
            raise ValueError(
                f"states and actions must have the same number of rows, "
                f"got {s.shape[0]} and {a.shape[0]}"
            )
        if s.shape[0] < 2:
            raise ValueError(f"states must have at least 2 rows, got {s.shape[0]}")
        ks = sorted({int(k) for k in k_range})
        if not ks or ks[0] < 1:
            raise ValueError(f"k_range must hold integers >= 1, got {ks!r}")
        ks = [k for k in ks if k <= s.shape[0]]
        if not ks:
            raise ValueError(f"k_range has no K <= number of samples {s.shape[0]}")
        if not (np.isfinite(reg_covar) and reg_covar > 0.0):
            raise ValueError(f"reg_covar must be > 0, got {reg_covar!r}")
        random_state = _seed_int(seed)

        x = np.hstack([a, s])
        offset = x.mean(axis=0)
        scale = x.std(axis=0)
        scale = np.where(scale > 0.0, scale, 1.0)
        z = (x - offset) / scale

        best, bic = None, {}
        for k in ks:
            gm = GaussianMixture(
                n_components=k,
                covariance_type="full",
                init_params="kmeans",
                reg_covar=reg_covar,
                n_init=n_init,
                max_iter=max_iter,
                tol=tol,
                random_state=random_state,
            ).fit(z)
            bic[k] = float(gm.bic(z))
            if best is None or bic[k] < bic[best[0]]:
                best = (k, gm)
        assert best is not None
        gm = best[1]
        return cls(
            weights=gm.weights_ / gm.weights_.sum(),
            means_z=gm.means_,
            covariances_z=gm.covariances_,
            dim_a=a.shape[1],
            offset=offset,
            scale=scale,
            action_low=a.min(axis=0),
            action_high=a.max(axis=0),
            bic=bic,
        )

    # -- properties ----------------------------------------------------------

    @property
    def n_components(self) -> int:
        """Number of mixture components K."""
        return int(self._w.size)

    @property
    def dim_a(self) -> int:
        """Action dimension."""
        return self._dim_a

    @property
    def dim_s(self) -> int:
        """State dimension."""
        return int(self._mu.shape[1] - self._dim_a)

    @property
    def weights(self) -> np.ndarray:
        """Mixture weights λ_k, shape (K,)."""
        return self._w.copy()

    @property
    def means(self) -> np.ndarray:
        """Component means over [a, s] in data units, shape (K, D)."""
        return self._off + self._sc * self._mu

    @property
    def covariances(self) -> np.ndarray:
        """Component covariances over [a, s] in data units, shape (K, D, D)."""
        return self._cov * np.outer(self._sc, self._sc)

    @property
    def action_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) action bounds used when clipping, each (dim_a,), data units."""
        return self._lo.copy(), self._hi.copy()

    # -- prediction ----------------------------------------------------------

    def responsibilities(self, s: ArrayLike) -> np.ndarray:
        """h_k(s) of eq 13 for a batch (N, dim_s) or one state (dim_s,); sums to 1."""
        zs, single = self._standardise_states(s)
        h = np.exp(self._log_resp(zs))
        return h[0] if single else h

    def predict(
        self, s: ArrayLike, *, clip: bool = True, return_cov: bool = False
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """GMR conditional mean a = Σ_k h_k(s) μ̂_k(s).

        Args:
            s: one state (dim_s,) or a batch (N, dim_s), data units, finite.
            clip: clip the action to the demonstrated range ``action_bounds``
                (a base policy should not extrapolate linearly far from data).
            return_cov: also return the mixture's conditional covariance
                Σ_k h_k (Σ̂_k + μ̂_k μ̂_kᵀ) − a aᵀ (before clipping).

        Returns:
            a of shape (dim_a,) or (N, dim_a), data units; with ``return_cov``
            also the covariance, (dim_a, dim_a) or (N, dim_a, dim_a).
        """
        zs, single = self._standardise_states(s)
        h = np.exp(self._log_resp(zs))  # (N, K)
        da = self._dim_a
        dev = zs[:, None, :] - self._mu[None, :, da:]  # (N, K, ds)
        mu_hat = self._mu[None, :, :da] + np.einsum("kas,nks->nka", self._gain, dev)
        mean_z = np.einsum("nk,nka->na", h, mu_hat)
        a = self._off[:da] + self._sc[:da] * mean_z
        if not np.all(np.isfinite(a)):
            raise FloatingPointError(f"GMR produced a non-finite action for states {s!r}")
        out = np.clip(a, self._lo, self._hi) if clip else a
        if not return_cov:
            return out[0] if single else out
        second = np.einsum("nk,kab->nab", h, self._cond_cov) + np.einsum(
            "nk,nka,nkb->nab", h, mu_hat, mu_hat
        )
        cov_z = second - np.einsum("na,nb->nab", mean_z, mean_z)
        cov = 0.5 * (cov_z + np.swapaxes(cov_z, 1, 2)) * np.outer(self._sc[:da], self._sc[:da])
        return (out[0], cov[0]) if single else (out, cov)

    def __call__(self, s: ArrayLike) -> np.ndarray:
        """The policy a = Π(s): ``predict(s)`` with clipping, no covariance."""
        return self.predict(s)

    def _standardise_states(self, s: ArrayLike) -> tuple[np.ndarray, bool]:
        try:
            arr = np.asarray(s, dtype=float)
        except (TypeError, ValueError) as err:
            raise TypeError(f"s must be a numeric array, got {s!r}") from err
        single = arr.ndim == 1
        batch = arr[None, :] if single else arr
        if batch.ndim != 2 or batch.shape[1] != self.dim_s:
            raise ValueError(
                f"s must have shape ({self.dim_s},) or (N, {self.dim_s}), got shape {arr.shape}"
            )
        if not np.all(np.isfinite(batch)):
            raise ValueError(f"s must be finite, got {s!r}")
        da = self._dim_a
        z = (batch - self._off[da:]) / self._sc[da:]
        return np.clip(z, -_Z_CLIP, _Z_CLIP), single

    def _log_resp(self, zs: np.ndarray) -> np.ndarray:
        """log h_k(s), shape (N, K), by log-sum-exp."""
        dev = zs[:, None, :] - self._mu[None, :, self._dim_a :]
        white = np.einsum("kij,nkj->nki", self._prec_chol, dev)
        log_p = np.log(self._w)[None, :] + self._log_norm[None, :] - 0.5 * (white**2).sum(-1)
        return log_p - logsumexp(log_p, axis=1, keepdims=True)

    # -- persistence ---------------------------------------------------------

    def save(self, path: str | os.PathLike) -> Path:
        """Write the policy to ``path`` (.npz) atomically (temp file + rename).

        Returns:
            The path written.
        """
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        ks = np.array(sorted(self.bic), dtype=int)
        arrays = {
            "format_version": np.array(FORMAT_VERSION),
            "dim_a": np.array(self._dim_a),
            "weights": self._w,
            "means_z": self._mu,
            "covariances_z": self._cov,
            "offset": self._off,
            "scale": self._sc,
            "action_low": self._lo,
            "action_high": self._hi,
            "bic_k": ks,
            "bic": np.array([self.bic[int(k)] for k in ks], dtype=float),
        }
        return write_npz_atomically(target, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> GmrPolicy:
        """Read a policy written by :meth:`save`; ValueError names the file and field."""
        target = Path(path)
        try:
            with np.load(target, allow_pickle=False) as data:
                arrays = {name: data[name] for name in data.files}
        except FileNotFoundError:
            raise
        except (OSError, ValueError) as err:
            raise ValueError(f"{target}: not a readable .npz file ({err})") from err
        for name in _FIELDS:
            if name not in arrays:
                raise ValueError(f"{target}: missing field {name!r}")
        version = arrays["format_version"]
        if version.shape != () or int(version) != FORMAT_VERSION:
            raise ValueError(
                f"{target}: field 'format_version' must be {FORMAT_VERSION}, got {version!r}"
            )
        dim_a = arrays["dim_a"]
        if dim_a.shape != () or not np.issubdtype(dim_a.dtype, np.integer):
            raise ValueError(f"{target}: field 'dim_a' must be an integer scalar, got {dim_a!r}")
        bic = {}
        if "bic_k" in arrays and "bic" in arrays:
            if arrays["bic_k"].shape != arrays["bic"].shape:
                raise ValueError(f"{target}: fields 'bic_k' and 'bic' must have equal shapes")
            bic = {int(k): float(v) for k, v in zip(arrays["bic_k"], arrays["bic"], strict=True)}
        try:
            return cls(
                weights=arrays["weights"],
                means_z=arrays["means_z"],
                covariances_z=arrays["covariances_z"],
                dim_a=int(dim_a),
                offset=arrays["offset"],
                scale=arrays["scale"],
                action_low=arrays["action_low"],
                action_high=arrays["action_high"],
                bic=bic,
            )
        except (TypeError, ValueError) as err:
            raise ValueError(f"{target}: field {err}") from err
