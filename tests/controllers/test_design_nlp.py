"""CasADi NLP gain design: a known MIGO optimum, AD gradients, symbolic laws, bad input."""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

from precise_insert.controllers import analysis_design_nlp as N
from precise_insert.controllers.analysis import _task_force_dirs
from precise_insert.controllers.analysis_design import gains_values, gains_with
from precise_insert.controllers.analysis_loop import build_loop
from precise_insert.controllers.analysis_sampled import frequency_response
from precise_insert.scenarios import make_scenario

# First-order plant K/(τs + 1) with a dead time of DELAY samples, sampled with ZOH at h,
# under the discrete PI u = kp e + ξ, ξ⁺ = ξ + h ki e (C(z) = kp + h ki/(z − 1)): the
# classic MIGO problem (the dead time bounds ki).
TAU, K_PLANT, H, DELAY, MS = 1.0, 1.0, 0.05, 4, 1.3
A_P = math.exp(-H / TAU)
B_P = K_PLANT * (1.0 - A_P)


def _pi_loop(g):
    """Loop gain e → y, states [x; u delayed 1..DELAY; ξ]."""
    kp, ki = g[0], g[1]
    n = DELAY + 2
    A = ca.MX.zeros(n, n)
    A[0, 0], A[0, DELAY] = A_P, B_P
    A[1, n - 1] = 1.0
    for i in range(2, DELAY + 1):
        A[i, i - 1] = 1.0
    A[n - 1, n - 1] = 1.0
    B = ca.vertcat(0.0, kp, ca.MX.zeros(DELAY - 1, 1), H * ki)
    C = ca.horzcat(1.0, ca.MX.zeros(1, n - 1))
    return A, B, C, ca.DM.zeros(1, 1)


def _pi_problem() -> N.MsProblem:
    return N.MsProblem(
        names=["kp", "ki"],
        lower=np.array([1e-2, 1e-2]),
        upper=np.array([1e2, 1e2]),
        loops=[_pi_loop],
        h=H,
        objective=lambda p: -p[1],  # maximise log ki
    )


def _ms_grid(kp, ki, w):
    """Sensitivity peak of the PI loop from its transfer functions (independent of the NLP code)."""
    z = np.exp(1j * w * H)
    L = B_P * z**-DELAY / (z - A_P) * (kp + H * ki / (z - 1.0))
    # 1 + L = 0  ⇔  z^d (z − a)(z − 1) + b (kp (z − 1) + h ki) = 0
    char = np.polymul(np.polymul([1.0] + [0.0] * DELAY, [1.0, -A_P]), [1.0, -1.0])
    poles = np.roots(np.polyadd(char, B_P * np.array([kp, H * ki - kp])))
    if np.abs(poles).max() >= 1.0:
        return math.inf
    return float((1.0 / np.abs(1.0 + L)).max())


def _migo_by_grid() -> tuple[float, float]:
    """max ki s.t. Ms ≤ 1.3 on a fine frequency grid: bisection in ki, fine then finer kp grids."""
    w = np.geomspace(1e-3, math.pi / H, 20000)

    def ki_max(kp):
        lo, hi = 0.0, 100.0
        if _ms_grid(kp, 1e-6, w) > MS:
            return 0.0
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _ms_grid(kp, mid, w) <= MS else (lo, mid)
        return lo

    kps = np.geomspace(0.01, 10.0, 40)
    best = max(kps, key=ki_max)
    for span in (1.25, 1.02):
        kps = np.geomspace(best / span, best * span, 15)
        best = max(kps, key=ki_max)
    return float(best), ki_max(best)


def test_pi_migo_optimum_within_one_percent_of_a_fine_grid():
    kp_true, ki_true = _migo_by_grid()
    out = N.solve_ms(_pi_problem(), np.array([0.5, 0.2]), ms=MS)
    kp, ki = out["gains"]
    assert out["success"] and out["admissible"], out
    assert ki == pytest.approx(ki_true, rel=0.01), (kp, ki, kp_true, ki_true)
    w = np.geomspace(1e-3, math.pi / H, 20000)
    assert _ms_grid(kp, ki, w) <= MS * 1.001


def _fd_check(fn, p0, step=1e-6, rtol=1e-5):
    p = ca.MX.sym("p", p0.size)
    jac = ca.Function("constraint_jacobian", [p], [ca.jacobian(fn(p), p)])
    J = np.array(jac(p0).full())
    cols = []
    for i in range(p0.size):
        d = np.zeros(p0.size)
        d[i] = step
        cols.append(
            (np.array(fn(p0 + d).full()) - np.array(fn(p0 - d).full())).ravel() / (2 * step)
        )
    J_fd = np.array(cols).T
    scale = np.abs(J_fd).max()
    assert scale > 0
    np.testing.assert_allclose(J, J_fd, rtol=0, atol=rtol * scale)


def test_constraint_jacobian_matches_finite_differences_pi():
    prob = _pi_problem()
    fn = N.sensitivity_constraints(prob, [prob.nlp_grid(25)])
    _fd_check(fn, np.log([0.7, 0.9]))


@pytest.fixture(scope="module")
def micro_peg_problem():
    s = make_scenario("micro_peg")
    prob, ev, law = N.design_problem(s, "admittance", [1e6, 1e7], "sap", "distance")
    return s, prob, ev, law


def test_constraint_jacobian_matches_finite_differences_admittance(micro_peg_problem):
    _, prob, _, _ = micro_peg_problem
    fn = N.sensitivity_constraints(prob, [prob.nlp_grid(12), prob.nlp_grid(12)])
    _fd_check(fn, np.log([2.0, 1500.0, 3000.0]))


def _with_discretization(s, disc):
    g = dataclasses.replace(s.controller.admittance, discretization=disc)
    return dataclasses.replace(s, controller=dataclasses.replace(s.controller, admittance=g))


CASES = [
    ("micro_peg", "admittance", "semi_implicit"),
    ("micro_peg", "admittance", "exact"),
    ("micro_peg", "admittance", "implicit"),
    ("shaft_bearing", "hybrid", None),
    ("frame_insert", "impedance", None),
]


@pytest.mark.parametrize(("scenario", "target", "disc"), CASES)
def test_symbolic_law_equals_numerical_linearisation(scenario, target, disc):
    s = make_scenario(scenario)
    if disc is not None:
        s = _with_discretization(s, disc)
    prob, ev, law = N.design_problem(s, target, [1e6], "sap", "distance")
    base = getattr(s.controller, target)
    lp = ev.plants[1e6]
    v0 = gains_values(target, base)
    rng = np.random.default_rng(3)
    checked = 0
    for trial in range(4):
        v = {n: v0[n] * (float(np.exp(rng.uniform(-0.6, 0.6))) if trial else 1.0) for n in v0}
        g = gains_with(target, base, v)
        try:
            lc = N.numeric_law(target, ev.model, lp, g, ev.h, preload=ev.preload)
        except ValueError:  # outside the LeafSystem's discrete bound
            continue
        sym = law.numeric(v)
        for a, b in zip(sym, (lc.A, lc.B, lc.C, lc.D), strict=True):
            assert a.shape == b.shape
            if b.size:
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-8 * max(np.abs(b).max(), 1e-12))
        # the composed loop gain equals build_loop's at these gains
        brk = N._BREAK[target]
        loops = build_loop(
            lp,
            lc,
            ev.timing,
            measurement=ev.meas,
            break_point=brk,
            break_dirs=_task_force_dirs(lp) if brk == "command_z" else None,
            discretization="sap",
        )
        w = np.geomspace(1e-2, math.pi / ev.h * 0.999, 40)
        ref = frequency_response(loops.loop_gain, w)
        mats = (np.array(m.full()) for m in prob.numeric_loops()[0]([v[n] for n in law.names]))
        got = N.numeric_response(*mats, w, ev.h)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8 * np.abs(ref).max())
        checked += 1
    assert checked >= 3


def test_design_nlp_micro_peg_result_passes_the_exact_check():
    s = make_scenario("micro_peg")
    out = N.design_nlp(s, "admittance", k_nominal=2e6, samples=2, discretization="sap")
    assert out["method"] == "nlp" and out["solver"]["status"]
    if out["found"]:
        assert all(r["stable"] and r["surplus"] >= 0 for r in out["per_stiffness"]), out
        assert set(out["gains"]) == {"mass_z", "damping_z", "stiffness_z"}
    else:
        assert out["gains"] is None


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"k_nominal": -1.0}, "k_nominal"),
        ({"k_nominal": 1e6, "ms": 0.9}, "ms"),
        ({"k_nominal": 1e6, "objective": "fastest"}, "objective"),
        ({"k_nominal": 1e6, "factor": 0.5}, "factor"),
        ({"k_nominal": 1e6, "samples": 0}, "samples"),
        ({"k_nominal": 1e6, "discretization": "rk4"}, "discretization"),
    ],
)
def test_bad_input_names_the_field(kwargs, field):
    s = make_scenario("micro_peg")
    with pytest.raises(ValueError, match=field):
        N.design_nlp(s, "admittance", **kwargs)
    with pytest.raises(ValueError, match="target"):
        N.design_nlp(s, "pid", k_nominal=1e6)
