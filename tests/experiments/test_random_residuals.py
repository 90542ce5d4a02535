"""Seed 004's random baselines: each process against its defining distribution."""

import numpy as np
import pytest

from precise_insert.experiments.random_residuals import (
    OU_DT,
    OU_THETA,
    RandomResidual,
    ou_variance,
)


def test_uniform_fills_the_range_evenly():
    x = RandomResidual("uniform").episode(20000, 2, np.random.default_rng(0))
    assert x.shape == (20000, 2) and np.all(np.abs(x) <= 3.0)
    # U(-3, 3): mean 0, variance 36/12 = 3; 4-sigma bounds of the estimators
    assert abs(x.mean()) < 4 * np.sqrt(3 / x.size)
    assert x.var() == pytest.approx(3.0, rel=0.03)


def test_normal_has_sigma_and_is_clipped_to_the_limit():
    x = RandomResidual("normal", 1.0).episode(20000, 2, np.random.default_rng(1))
    assert x.std() == pytest.approx(1.0, rel=0.03), "sigma 1 N·m, clipping at 3 sigma is rare"
    wide = RandomResidual("normal", 3.0).episode(20000, 2, np.random.default_rng(2))
    assert np.abs(wide).max() == 3.0, "sigma = limit: clipped at +-3 N·m"
    # P(|N(0, 9)| > 3) = 0.3173: the share sitting on the bounds
    assert np.mean(np.abs(wide) == 3.0) == pytest.approx(0.3173, abs=0.015)


def test_ou_follows_its_recursion_and_variance_from_zero():
    sigma, T = 1.0, 300
    x = RandomResidual("ou", sigma).episode(T, 1, np.random.default_rng(3))[:, 0]
    rng = np.random.default_rng(3)  # the same draws, recursion by hand
    xi, state, want = rng.standard_normal((T, 1))[:, 0], 0.0, []
    for k in range(T):
        want.append(state)
        state = state - OU_THETA * state * OU_DT + sigma * np.sqrt(OU_DT) * xi[k]
    np.testing.assert_allclose(x, want, rtol=0, atol=1e-12)
    assert x[0] == 0.0, "each episode starts at x_0 = 0"
    # across many episodes the spread at step k is the analytic sqrt(Var(x_k))
    many = np.stack([RandomResidual("ou", sigma).episode(T, 1, np.random.default_rng(s))[:, 0]
                     for s in range(2000)])
    for k in (1, 10, 100, 299):
        assert many[:, k].std() == pytest.approx(np.sqrt(ou_variance(sigma, k)), rel=0.08), k
    assert ou_variance(sigma, 10**6) == pytest.approx(sigma**2 / (2 - OU_THETA * OU_DT),
                                                      rel=1e-9), "stationary variance"


def test_same_seed_same_torques_and_bad_input_names_the_field():
    a = RandomResidual("ou", 3.0).episode(50, 2, np.random.default_rng(7))
    b = RandomResidual("ou", 3.0).episode(50, 2, np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    assert RandomResidual("normal", 1.5).name == "normal_s1.5"
    with pytest.raises(ValueError, match="kind.*'pink'"):
        RandomResidual("pink", 1.0)
    with pytest.raises(ValueError, match="sigma"):
        RandomResidual("normal", 0.0)
    with pytest.raises(ValueError, match="sigma"):
        RandomResidual("uniform", 1.0)
    with pytest.raises(ValueError, match="limit"):
        RandomResidual("uniform", limit=-3.0)
    with pytest.raises(ValueError, match="steps"):
        RandomResidual("uniform").episode(0, 2, np.random.default_rng(0))
