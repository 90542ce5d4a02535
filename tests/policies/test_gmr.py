"""GMM/GMR policy: parameter recovery, BIC, analytic conditioning, regression, robustness, I/O."""

import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from precise_insert.policies.gmr import GmrPolicy

TRUE_W = np.array([0.2, 0.3, 0.5])
TRUE_MU = np.array([[-4.0, 0.0], [0.0, 3.0], [4.0, -1.0]])  # columns: a, s
TRUE_COV = np.array(
    [
        [[0.5, 0.2], [0.2, 0.4]],
        [[0.3, -0.1], [-0.1, 0.6]],
        [[0.4, 0.0], [0.0, 0.3]],
    ]
)


def _sample_mixture(n, seed, w=TRUE_W, mu=TRUE_MU, cov=TRUE_COV):
    rng = np.random.default_rng(seed)
    labels = rng.choice(len(w), size=n, p=w)
    x = np.empty((n, mu.shape[1]))
    for k in range(len(w)):
        idx = labels == k
        x[idx] = rng.multivariate_normal(mu[k], cov[k], size=idx.sum())
    return x


@pytest.fixture(scope="module")
def mixture_data():
    return _sample_mixture(3000, seed=11)


def test_recovers_known_three_component_mixture(mixture_data):
    x = mixture_data
    pol = GmrPolicy.fit(x[:, 1:], x[:, :1], k_range=[3], seed=0, reg_covar=1e-6)
    order = np.argsort(pol.means[:, 0])
    np.testing.assert_allclose(pol.weights[order], TRUE_W, atol=0.03, err_msg="weights")
    np.testing.assert_allclose(pol.means[order], TRUE_MU, atol=0.1, err_msg="means")
    np.testing.assert_allclose(pol.covariances[order], TRUE_COV, atol=0.08, err_msg="covariances")


def test_bic_picks_true_number_of_components(mixture_data):
    x = mixture_data[:1000]
    pol = GmrPolicy.fit(x[:, 1:], x[:, :1], k_range=range(1, 7), seed=0)
    assert pol.n_components == 3, f"BIC chose K={pol.n_components}; BIC per K: {pol.bic}"
    assert min(pol.bic, key=pol.bic.get) == 3
    two = _sample_mixture(800, seed=5, w=np.array([0.5, 0.5]), mu=TRUE_MU[:2], cov=TRUE_COV[:2])
    pol2 = GmrPolicy.fit(two[:, 1:], two[:, :1], k_range=range(1, 7), seed=1)
    assert pol2.n_components == 2, f"BIC chose K={pol2.n_components}; BIC per K: {pol2.bic}"


def _random_spd(rng, d):
    a = rng.standard_normal((d, d))
    return a @ a.T + d * np.eye(d)


def test_single_gaussian_gmr_is_analytic_conditional():
    rng = np.random.default_rng(2)
    mu = rng.standard_normal(5)
    cov = _random_spd(rng, 5)
    da = 2
    pol = GmrPolicy.from_mixture(weights=[1.0], means=[mu], covariances=[cov], dim_a=da)
    s = rng.standard_normal((20, 3)) * 3.0
    gain = cov[:da, da:] @ np.linalg.inv(cov[da:, da:])
    expected = mu[:da] + (s - mu[da:]) @ gain.T
    schur = cov[:da, :da] - gain @ cov[da:, :da]
    got, got_cov = pol.predict(s, clip=False, return_cov=True)
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12, err_msg="E[a|s]")
    np.testing.assert_allclose(got_cov, np.broadcast_to(schur, got_cov.shape), rtol=1e-10)


def test_two_component_gmr_matches_scipy_mixture_conditional():
    rng = np.random.default_rng(4)
    w = np.array([0.35, 0.65])
    mu = rng.standard_normal((2, 3))
    cov = np.stack([_random_spd(rng, 3), _random_spd(rng, 3)])
    pol = GmrPolicy.from_mixture(weights=w, means=mu, covariances=cov, dim_a=1)
    for s in rng.standard_normal((10, 2)):
        dens = np.array(
            [w[k] * multivariate_normal(mu[k, 1:], cov[k, 1:, 1:]).pdf(s) for k in (0, 1)]
        )
        h = dens / dens.sum()
        mu_hat = [
            mu[k, :1] + cov[k, :1, 1:] @ np.linalg.solve(cov[k, 1:, 1:], s - mu[k, 1:])
            for k in (0, 1)
        ]
        expected = h[0] * mu_hat[0] + h[1] * mu_hat[1]  # Σ h_k μ̂_k, not eq 15's Σ h_k Σ̂_k
        np.testing.assert_allclose(pol.responsibilities(s), h, rtol=1e-9, err_msg="h_k(s)")
        np.testing.assert_allclose(pol.predict(s, clip=False), expected, rtol=1e-9)


def test_fit_single_component_equals_least_squares():
    """MLE Gaussian conditional mean = ordinary least squares with intercept."""
    rng = np.random.default_rng(8)
    s = rng.normal([0.01, 2e-4], [0.005, 1e-4], size=(200, 2))  # N and m scales
    a = (s @ np.array([[3e-3], [-0.5]]) + 1e-5 * rng.standard_normal((200, 1))).reshape(-1, 1)
    pol = GmrPolicy.fit(s, a, k_range=[1], seed=0, reg_covar=1e-12)
    design = np.hstack([np.ones((200, 1)), s])
    coef, *_ = np.linalg.lstsq(design, a, rcond=None)
    probe = rng.normal([0.01, 2e-4], [0.005, 1e-4], size=(30, 2))
    expected = np.hstack([np.ones((30, 1)), probe]) @ coef
    np.testing.assert_allclose(pol.predict(probe, clip=False), expected, rtol=1e-6, atol=1e-12)


def _sine_demos(seed, n_demos=4, n_per=50, noise=0.05):
    rng = np.random.default_rng(seed)
    s = np.concatenate([np.sort(rng.uniform(0.0, 2 * np.pi, n_per)) for _ in range(n_demos)])
    a = np.sin(s) + noise * rng.standard_normal(s.size)
    return s[:, None], a[:, None]


def test_regresses_sine_from_few_noisy_demos():
    s, a = _sine_demos(seed=21)
    pol = GmrPolicy.fit(s, a, k_range=range(2, 9), seed=3)
    grid = np.linspace(0.3, 2 * np.pi - 0.3, 200)[:, None]
    err = pol.predict(grid) - np.sin(grid)
    rms, worst = float(np.sqrt(np.mean(err**2))), float(np.max(np.abs(err)))
    assert rms < 0.06 and worst < 0.15, (
        f"GMR of sin: rms {rms:.3f}, max {worst:.3f} (K={pol.n_components})"
    )


def test_same_seed_same_model_bitwise():
    s, a = _sine_demos(seed=1)
    p1 = GmrPolicy.fit(s, a, k_range=range(2, 6), seed=7)
    p2 = GmrPolicy.fit(s, a, k_range=range(2, 6), seed=7)
    p3 = GmrPolicy.fit(s, a, k_range=range(2, 6), seed=np.random.default_rng(5))
    p4 = GmrPolicy.fit(s, a, k_range=range(2, 6), seed=np.random.default_rng(5))
    for x, y in ((p1, p2), (p3, p4)):
        np.testing.assert_array_equal(x.means, y.means, err_msg="means differ for same seed")
        np.testing.assert_array_equal(x.covariances, y.covariances)
        np.testing.assert_array_equal(x.weights, y.weights)
        assert x.bic == y.bic


def test_no_nan_far_from_data():
    s, a = _sine_demos(seed=2)
    pol = GmrPolicy.fit(s, a, k_range=range(2, 8), seed=0)
    far = np.array([[1e6], [-1e12], [1e300], [-1e300], [np.finfo(float).max]])
    for clip in (True, False):
        out, cov = pol.predict(far, clip=clip, return_cov=True)
        assert np.all(np.isfinite(out)) and np.all(np.isfinite(cov)), f"non-finite: {out}, {cov}"
    lo, hi = pol.action_bounds
    clipped = pol.predict(far)
    assert np.all((clipped >= lo) & (clipped <= hi)), "clipped action outside demonstrated range"
    h = pol.responsibilities(far)
    assert np.all(np.isfinite(h)) and np.allclose(h.sum(1), 1.0), f"responsibilities {h}"


def test_callable_and_single_state_shapes():
    s, a = _sine_demos(seed=3)
    pol = GmrPolicy.fit(s, a, k_range=[4], seed=0)
    one = pol(np.array([1.0]))
    assert one.shape == (1,), f"single state gave shape {one.shape}"
    np.testing.assert_array_equal(one, pol.predict(np.array([[1.0]]))[0])


def test_save_load_roundtrip_atomic(tmp_path):
    s, a = _sine_demos(seed=4)
    pol = GmrPolicy.fit(s, a, k_range=range(2, 6), seed=0)
    path = pol.save(tmp_path / "sub" / "gmr.npz")
    assert sorted(p.name for p in path.parent.iterdir()) == ["gmr.npz"], "temp file left behind"
    back = GmrPolicy.load(path)
    grid = np.linspace(-1.0, 7.0, 50)[:, None]
    np.testing.assert_array_equal(back.predict(grid), pol.predict(grid))
    assert back.bic == pol.bic and back.action_bounds[0] == pol.action_bounds[0]


def _rewrite(path, **changes):
    with np.load(path) as d:
        arrays = {k: d[k] for k in d.files}
    for k, v in changes.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    np.savez(path, **arrays)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"weights": None}, "weights"),
        ({"weights": np.array([0.5, 0.2])}, "weights"),
        ({"covariances_z": np.zeros((2, 2, 2))}, "covariances_z"),
        ({"format_version": np.array(99)}, "format_version"),
        ({"scale": np.array([1.0, -1.0])}, "scale"),
        ({"dim_a": np.array(2)}, "dim_a"),
    ],
)
def test_load_rejects_bad_file_naming_file_and_field(tmp_path, change, field):
    pol = GmrPolicy.from_mixture(
        weights=[0.5, 0.5],
        means=[[0.0, 0.0], [1.0, 1.0]],
        covariances=[np.eye(2), np.eye(2)],
        dim_a=1,
    )
    path = pol.save(tmp_path / "p.npz")
    _rewrite(path, **change)
    with pytest.raises(ValueError, match=field) as err:
        GmrPolicy.load(path)
    assert "p.npz" in str(err.value), f"error does not name the file: {err.value}"


def test_load_rejects_non_npz(tmp_path):
    bad = tmp_path / "junk.npz"
    bad.write_text("not an archive")
    with pytest.raises(ValueError, match="junk.npz"):
        GmrPolicy.load(bad)


@pytest.mark.parametrize(
    ("call", "exc", "word"),
    [
        (lambda: GmrPolicy.fit(np.zeros((5, 1)), np.zeros((4, 1)), seed=0), ValueError, "rows"),
        (lambda: GmrPolicy.fit([[np.nan]] * 3, [[0.0]] * 3, seed=0), ValueError, "states"),
        (lambda: GmrPolicy.fit([[0.0]] * 3, [[0.0]] * 3, seed=1.5), TypeError, "seed"),
        (
            lambda: GmrPolicy.fit([[0.0]] * 3, [[0.0]] * 3, k_range=[0], seed=0),
            ValueError,
            "k_range",
        ),
        (
            lambda: GmrPolicy.fit([[0.0]] * 3, [[0.0]] * 3, seed=0, reg_covar=0.0),
            ValueError,
            "reg_covar",
        ),
    ],
)
def test_fit_bad_input(call, exc, word):
    with pytest.raises(exc, match=word):
        call()


def test_predict_bad_state():
    pol = GmrPolicy.from_mixture(
        weights=[1.0], means=[[0.0, 0.0]], covariances=[np.eye(2)], dim_a=1
    )
    with pytest.raises(ValueError, match="shape"):
        pol.predict(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        pol.predict(np.array([np.inf]))
    with pytest.raises(ValueError, match="positive definite"):
        GmrPolicy.from_mixture(
            weights=[1.0], means=[[0.0, 0.0]], covariances=[[[1.0, 2.0], [2.0, 1.0]]], dim_a=1
        )


def test_module_keeps_torch_out():
    code = (
        "import sys, precise_insert.rewards as R, precise_insert.policies.gmr as G; "
        "assert not {'torch', 'sklearn', 'pydrake'} & set(sys.modules), 'heavy import'; "
        "G.GmrPolicy, R.make_reward; "
        "assert 'torch' not in sys.modules, 'gmr imported torch'"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
