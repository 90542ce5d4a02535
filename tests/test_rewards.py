"""Rewards of seeds 000-004 against values worked out by hand from the papers' formulas."""

import math

import numpy as np
import pytest

from precise_insert import rewards as R

# ---------------------------------------------------------------- seed 000


@pytest.mark.parametrize(
    ("f_r", "expected"),
    [
        (0.0, 1.0),  # F_T/F_R infinite, saturates at 1
        (0.05, 1.0),  # ln(1 + 2) = 1.0986 -> min(1, .) = 1
        (0.10, math.log(2.0)),  # at the threshold
        (0.12, math.log(1.0 + 0.1 / 0.12)),  # F_R - F_T = delta: still positive branch
        (0.15, -math.log(1.0 + 1.5)),  # beyond F_T + delta
        (0.30, -1.0),  # -ln 4 = -1.386 -> max(-1, .) = -1
    ],
)
def test_log_ratio_reward_matches_eq8_by_hand(f_r, expected):
    got = float(R.log_ratio_force_reward(f_r))
    assert got == pytest.approx(expected, abs=1e-12), f"r({f_r} N) = {got}, expected {expected}"


def test_log_ratio_reward_uses_beta_and_delta():
    p = R.LogRatioRewardParams(F_T=0.1, delta=0.0, beta=0.5)
    got = R.log_ratio_force_reward([0.05, 0.2, 0.1000001], p)
    expected = [math.log(2.0), -math.log(2.0), -math.log(1.0 + 0.5 * 1.000001)]
    np.testing.assert_allclose(got, expected, rtol=1e-9, err_msg="beta/delta not applied as eq 8")


def test_log_ratio_from_components_and_step_modulation():
    f_r = R.radial_force([0.06, 0.0], [0.08, 0.0])
    np.testing.assert_allclose(f_r, [0.1, 0.0], err_msg="F_R = sqrt(Fx^2 + Fy^2) wrong")
    r = R.log_ratio_force_reward(f_r)
    k = R.step_modulation(r)
    np.testing.assert_allclose(k, [2.0, math.e], rtol=1e-12, err_msg="K = e^r wrong")


def test_log_ratio_vectorised_elementwise():
    rng = np.random.default_rng(3)
    f = rng.uniform(0.0, 0.4, size=(4, 5))
    got = R.log_ratio_force_reward(f)
    assert got.shape == (4, 5), f"shape {got.shape} != input shape"
    scalar = np.vectorize(lambda x: float(R.log_ratio_force_reward(x)))(f)
    np.testing.assert_array_equal(got, scalar, err_msg="array result differs from scalar calls")


# ---------------------------------------------------------------- seed 001

# (f_r N, d_z m, expected Phi) worked by hand with the default rule table.
FUZZY_CASES = [
    (0.0, 400e-6, 0.0),  # small force, large feed: best
    (0.0, 0.0, -0.5),  # small force, no feed
    (0.030, 0.0, -0.75),  # large force, small feed
    (0.030, 400e-6, -1.0),
    (0.0075, 100e-6, (-0.5 - 0.25 - 0.5 - 0.5) / 4.0),  # four rules at 0.5 each
    (0.0225, 300e-6, (-0.5 - 0.75 - 1.0 - 1.0) / 4.0),
    # mu_f = (1/3, 2/3, 0), mu_d = (1/2, 1/2, 0): zeta = 1/3, 1/3, 1/2, 1/2
    (0.010, 100e-6, (-0.5 / 3 - 0.25 / 3 - 0.25 - 0.25) / (5.0 / 3.0)),
    (0.0, 1e-3, 0.0),  # feed clipped to 400 um
    (0.0, -1e-4, -0.5),  # retraction counts as zero feed
]


@pytest.mark.parametrize(("f_r", "d_z", "expected"), FUZZY_CASES)
def test_fuzzy_reward_by_hand(f_r, d_z, expected):
    got = float(R.fuzzy_reward(f_r, d_z))
    assert got == pytest.approx(expected, abs=1e-12), (
        f"Phi({f_r} N, {d_z} m) = {got}, expected {expected}"
    )


def test_fuzzy_reward_vectorised_broadcast_and_range():
    rng = np.random.default_rng(0)
    f = rng.uniform(0.0, 0.03, size=(6, 1))
    d = rng.uniform(0.0, 400e-6, size=(1, 7))
    got = R.fuzzy_reward(f, d)
    assert got.shape == (6, 7), f"broadcast shape {got.shape} != (6, 7)"
    assert np.all((got >= -1.0) & (got <= 0.0)), f"Phi out of [-1, 0]: {got}"
    for i in range(6):
        for j in range(7):
            assert got[i, j] == float(R.fuzzy_reward(f[i, 0], d[0, j])), "array != scalar call"


def test_fuzzy_memberships_partition_of_unity():
    x = np.linspace(-0.01, 0.04, 101)
    mu = R.fuzzy_memberships(x, (0.0, 0.015, 0.03))
    np.testing.assert_allclose(mu.sum(-1), 1.0, err_msg="memberships must sum to 1")
    assert mu[np.searchsorted(x, 0.015), 1] == pytest.approx(1.0), "medium must peak at 15 mN"


def test_hierarchical_reward_cases():
    f_r = np.array([0.01, 0.031, 0.01, 0.01, 0.031, 0.0])
    d_z = np.array([1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 400e-6])
    k = np.array([10, 10, 51, 3, 5, 50])
    success = np.array([True, False, False, False, True, True])
    got = R.hierarchical_reward(f_r, d_z, k, success)
    expected = [
        1.0 - 10 / 50,  # r1 at a successful end
        -1.0,  # force out of range
        -1.0,  # k > k_max
        float(R.fuzzy_reward(0.01, 1e-4)),  # r2 during the episode
        -1.0,  # violation wins over success
        0.0,  # success exactly at k_max: r1 = 0
    ]
    np.testing.assert_allclose(got, expected, atol=1e-12, err_msg="eq 21-23 case analysis")
    np.testing.assert_array_equal(
        R.hierarchical_violation(f_r, k), [False, True, True, False, True, False]
    )


def test_hierarchical_uses_k_max():
    p = R.HierarchicalRewardParams(k_max=20)
    assert float(R.hierarchical_reward(0.0, 0.0, 5, True, p)) == pytest.approx(0.75)
    assert float(R.hierarchical_reward(0.0, 0.0, 21, False, p)) == -1.0


# ---------------------------------------------------------------- seeds 002, 003, 004


def test_sparse_rewards_seed002_and_seed004():
    np.testing.assert_array_equal(R.sparse_reward([True, False, False]), [100.0, -1.0, -1.0])
    np.testing.assert_array_equal(R.sparse_reward([1, 0], R.SEED004_SPARSE), [0.0, -1.0])


@pytest.mark.parametrize(
    ("d", "expected"),
    [
        (0.0, 0.0),
        (0.007, math.exp(-0.2) - 1.0),
        (0.035, math.exp(-1.0) - 1.0),
        (0.070, math.exp(-2.0) - 1.0),
    ],
)
def test_distance_reward_eq8(d, expected):
    got = float(R.distance_reward(d))
    assert got == pytest.approx(expected, abs=1e-12), f"r({d} m) = {got}, expected {expected}"


def test_distance_termination_zone():
    np.testing.assert_array_equal(R.distance_out_of_zone([0.069, 0.070, 0.0701]), [0, 0, 1])


def test_pose_reward_by_hand():
    got = R.pose_reward([0.0, 0.015, 0.015, 10.0], [0.0, 0.7, 0.0, 100.0])
    e1 = math.exp(-1.0)
    expected = [0.0, e1 - 1.0, 0.5 * (1.0 + e1) - 1.0, -1.0]
    np.testing.assert_allclose(got, expected, atol=1e-12, err_msg="seed 004 dense reward")


def _rot(axis, angle):
    from scipy.spatial.transform import Rotation

    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return Rotation.from_rotvec(axis * angle).as_matrix()


def test_pose_error_norms_ignore_z_rotation():
    p = np.array([[0.003, 0.004, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    Rm = np.stack([_rot([1, 0, 0], 0.2), _rot([0, 0, 1], 1.0), _rot([1, 1, 0], 0.3)])
    dp, dr = R.pose_error_norms(p, Rm)
    np.testing.assert_allclose(dp, [0.005, 0.0, 0.0], atol=1e-15, err_msg="position norm")
    np.testing.assert_allclose(dr, [0.2, 0.0, 0.3], atol=1e-12, err_msg="xy angle-axis norm")


# ---------------------------------------------------------------- composition


def test_weighted_sum_and_make_reward():
    total = R.WeightedSum(((1.0, R.make_reward("sparse")), (2.0, R.make_reward("distance"))))
    assert total.signals == ("success", "d_xy"), f"signals {total.signals}"
    got = total({"success": np.array([True, False]), "d_xy": np.array([0.0, 0.035])})
    np.testing.assert_allclose(got, [100.0, -1.0 + 2.0 * (math.exp(-1.0) - 1.0)])
    seed4 = R.make_reward("sparse", R.SEED004_SPARSE)
    assert float(seed4({"success": True})) == 0.0


def test_callable_rewards_match_functions():
    sig = {
        "f_radial": 0.012,
        "d_z": 2e-4,
        "k": 7,
        "success": False,
        "position_error": 0.01,
        "rotation_error": 0.1,
    }
    assert R.LogRatioForceReward()(sig) == R.log_ratio_force_reward(0.012)
    assert R.HierarchicalReward()(sig) == R.hierarchical_reward(0.012, 2e-4, 7, False)
    assert R.PoseReward()(sig) == R.pose_reward(0.01, 0.1)


def test_missing_signal_and_unknown_name_raise():
    with pytest.raises(ValueError, match="d_xy"):
        R.DistanceReward()({"success": True})
    with pytest.raises(ValueError, match="nope"):
        R.make_reward("nope")
    with pytest.raises(TypeError, match="DistanceRewardParams"):
        R.make_reward("distance", R.PoseRewardParams())


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("factory", "field"),
    [
        (lambda: R.LogRatioRewardParams(F_T=0.0), "F_T"),
        (lambda: R.LogRatioRewardParams(delta=-0.01), "delta"),
        (lambda: R.LogRatioRewardParams(beta=float("nan")), "beta"),
        (lambda: R.FuzzyRewardParams(f_r_peaks=(0.0, 0.02, 0.01)), "f_r_peaks"),
        (lambda: R.FuzzyRewardParams(d_z_peaks=(1e-4, 2e-4)), "d_z_peaks"),
        (lambda: R.FuzzyRewardParams(rule_table=((0.0, 0.0),)), "rule_table"),
        (lambda: R.FuzzyRewardParams(rule_table=((0.5,) * 3,) * 3), "rule_table"),
        (lambda: R.HierarchicalRewardParams(k_max=0), "k_max"),
        (lambda: R.HierarchicalRewardParams(k_max=2.5), "k_max"),
        (lambda: R.SparseRewardParams(step=1.0, success=0.0), "success"),
        (lambda: R.DistanceRewardParams(K=-0.07), "K"),
        (lambda: R.PoseRewardParams(sigma_P=0.0), "sigma_P"),
        (lambda: R.PoseRewardParams(sigma_R=float("inf")), "sigma_R"),
    ],
)
def test_bad_params_raise_naming_field(factory, field):
    with pytest.raises(ValueError, match=field):
        factory().validate()


def test_bad_params_rejected_by_reward_calls():
    with pytest.raises(ValueError, match="F_T"):
        R.log_ratio_force_reward(0.1, R.LogRatioRewardParams(F_T=-1.0))
    with pytest.raises(ValueError, match="K"):
        R.DistanceReward(R.DistanceRewardParams(K=0.0))


@pytest.mark.parametrize(
    "call",
    [
        lambda: R.log_ratio_force_reward(-0.01),
        lambda: R.log_ratio_force_reward(float("nan")),
        lambda: R.fuzzy_reward(0.01, float("nan")),
        lambda: R.distance_reward([0.01, -0.02]),
        lambda: R.pose_reward(0.01, float("inf")),
        lambda: R.hierarchical_reward(0.01, 1e-4, -1, False),
    ],
)
def test_bad_signal_values_raise(call):
    with pytest.raises(ValueError):
        call()


def test_non_boolean_success_raises():
    with pytest.raises(TypeError, match="success"):
        R.sparse_reward([0.5])
