"""The stage admittance's exact (zero-order-hold) step against scipy and the analytic solution."""

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource
from scipy.signal import cont2discrete

from precise_insert.configs.controllers import AdmittanceGains
from precise_insert.controllers.admittance import (
    StageAdmittanceController,
    admittance_step,
    exact_coefficients,
)
from precise_insert.controllers.analysis_linearize import linearize_admittance

EXACT = AdmittanceGains(discretization="exact")
FAST = [1e3] * 6  # a speed clamp that never acts


def _continuous(gains: AdmittanceGains, j: int):
    M, K, D = gains.mass[j], gains.stiffness[j], gains.damping[j]
    A = np.array([[0.0, 1.0], [-K / M, -D / M]])
    B = np.array([[0.0], [1.0 / M]])
    return A, B


@pytest.mark.parametrize("h", [2e-3, 5e-3, 10e-3, 50e-3])
def test_exact_coefficients_equal_scipy_zero_order_hold(h):
    c = exact_coefficients(EXACT, h)
    for j in range(6):
        A, B = _continuous(EXACT, j)
        Ad, Bd, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), h, method="zoh")
        got_A = np.array([[c[j, 0], c[j, 1]], [c[j, 2], c[j, 3]]])
        got_B = c[j, 4:6]
        assert np.allclose(got_A, Ad, rtol=1e-10, atol=1e-14), (
            f"joint {j}, h={h}: Φ {got_A} vs scipy {Ad}"
        )
        assert np.allclose(got_B, Bd[:, 0], rtol=1e-10, atol=1e-16), (
            f"joint {j}, h={h}: Γ {got_B} vs scipy {Bd[:, 0]}"
        )


def _analytic_step(M, K, D, f, t):
    """x(t) of M ẍ + D ẋ + K x = f from rest at 0 (under-, critically or over-damped)."""
    wn, zeta, xss = math.sqrt(K / M), D / (2 * math.sqrt(K * M)), f / K
    if zeta < 1:
        wd = wn * math.sqrt(1 - zeta**2)
        return xss * (
            1
            - np.exp(-zeta * wn * t)
            * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
        )
    r1 = -wn * (zeta - math.sqrt(zeta**2 - 1))
    r2 = -wn * (zeta + math.sqrt(zeta**2 - 1))
    c1 = xss * r2 / (r1 - r2)
    c2 = -xss * r1 / (r1 - r2)
    return xss + c1 * np.exp(r1 * t) + c2 * np.exp(r2 * t)


@pytest.mark.parametrize("damping", [80.0, 10.0])  # preset: ζ = 1.26; light: ζ = 0.16
def test_exact_free_space_step_matches_mass_damper_spring(damping):
    # 10 ms: the semi-implicit step refuses this period (d·h/M = 1.6 for the preset).
    h, f = 10e-3, -3.0
    gains = dataclasses.replace(EXACT, damping=[damping] * 3 + [0.1] * 3, max_speed=FAST)
    x, v = np.zeros(6), np.zeros(6)
    f_ext = np.array([0.0, 0.0, f, 0.0, 0.0, 0.0])
    xs = []
    for _ in range(60):
        x, v = admittance_step(x, v, f_ext, np.zeros(6), gains, h)
        xs.append(x[2])
    t = h * np.arange(1, 61)
    want = _analytic_step(gains.mass[2], gains.stiffness[2], damping, f, t)
    err = np.max(np.abs(np.array(xs) - want))
    assert err < 1e-9 * abs(f / gains.stiffness[2]) + 1e-15, (
        f"exact step off the analytic response by {err:.3g} m (ζ from damping {damping})"
    )


def test_exact_step_tracks_a_moved_target_from_rest():
    # Target step of 1 mm, no force: e(0) = x − x_d = −1 mm, response x_d + e(t).
    h, gains = 5e-3, dataclasses.replace(EXACT, max_speed=FAST)
    x, v, xd = np.zeros(6), np.zeros(6), np.array([0, 0, 1e-3, 0, 0, 0])
    for _ in range(20):
        x, v = admittance_step(x, v, np.zeros(6), xd, gains, h)
    M, K, D = gains.mass[2], gains.stiffness[2], gains.damping[2]
    # a target step of +a is the force step K·a seen from x (same ODE in x)
    want = _analytic_step(M, K, D, K * 1e-3, np.array([20 * h]))[0]
    assert abs(x[2] - want) < 1e-12, f"x_z after 100 ms {x[2]} vs analytic {want}"


def test_exact_speed_clamp_bounds_velocity_and_displacement():
    h, vmax = 10e-3, 1e-3
    gains = dataclasses.replace(EXACT, max_speed=[vmax] * 3 + [0.1] * 3)
    x, v = np.zeros(6), np.zeros(6)
    f_ext = np.array([0.0, 0.0, -1e3, 0.0, 0.0, 0.0])
    for k in range(30):
        x_prev = x.copy()
        x, v = admittance_step(x, v, f_ext, np.zeros(6), gains, h)
        assert abs(x[2] - x_prev[2]) <= vmax * h * (1 + 1e-12), (
            f"step {k}: moved {x[2] - x_prev[2]}"
        )
        assert abs(v[2]) <= vmax, f"step {k}: speed {v[2]} above {vmax}"
    assert math.isclose(x[2], -30 * vmax * h, rel_tol=1e-9), f"saturated travel {x[2]}"


def test_exact_and_semi_implicit_agree_as_the_period_shrinks():
    f_ext = np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0])
    semi = dataclasses.replace(EXACT, discretization="semi_implicit", max_speed=FAST)
    exact = dataclasses.replace(EXACT, max_speed=FAST)
    gaps = []
    for h in (1e-3, 1e-4):
        xs, vs, xe, ve = np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6)
        for _ in range(int(round(0.05 / h))):
            xs, vs = admittance_step(xs, vs, f_ext, np.zeros(6), semi, h)
            xe, ve = admittance_step(xe, ve, f_ext, np.zeros(6), exact, h)
        gaps.append(abs(xs[2] - xe[2]))
    assert gaps[1] < gaps[0] / 5, f"semi-implicit does not converge to the exact step: {gaps}"


def test_linearisation_differentiates_the_exact_step():
    h = 5e-3
    lp = SimpleNamespace(A=np.zeros((2, 2)), state_names=["q", "v"])
    lc = linearize_admittance(lp, EXACT, h)
    c = exact_coefficients(EXACT, h)
    Phi = np.array([[c[2, 0], c[2, 1]], [c[2, 2], c[2, 3]]])
    got = lc.A[np.ix_([2, 8], [2, 8])]
    assert np.allclose(got, Phi, rtol=1e-5, atol=1e-9), f"A (z block) {got} vs Φ {Phi}"
    iF = lc.input_names.index("F_meas")
    assert np.allclose(lc.B[[2, 8], iF], c[2, 4:6], rtol=1e-5), (
        f"B_F {lc.B[[2, 8], iF]} vs Γ {c[2, 4:6]}"
    )
    iz = lc.input_names.index("z_des")
    assert np.allclose(lc.D[2, iz], 1 - c[2, 0], rtol=1e-5), f"D_z {lc.D[2, iz]} vs 1 − Φ₁₁"


def _sim_z(gains, h, F, t_end):
    builder = DiagramBuilder()
    adm = builder.AddSystem(
        StageAdmittanceController(gains=gains, control_period=h, q0=np.zeros(6))
    )
    src = builder.AddSystem(ConstantVectorSource(np.asarray(F, dtype=float)))
    builder.Connect(src.get_output_port(), adm.GetInputPort("F_E_W_measured"))
    sim = Simulator(builder.Build())
    sim.AdvanceTo(t_end)
    return adm.GetOutputPort("stage_position_commanded").Eval(
        adm.GetMyContextFromRoot(sim.get_context())
    )


def test_controller_runs_exact_at_a_period_the_euler_step_refuses():
    h = 10e-3
    with pytest.raises(
        ValueError, match=r"controller\.admittance\.\w+ violates the discrete-time bound"
    ):
        StageAdmittanceController(
            gains=AdmittanceGains(discretization="semi_implicit"), control_period=h, q0=np.zeros(6)
        )
    ctrl = StageAdmittanceController(gains=EXACT, control_period=h, q0=np.zeros(6))
    assert ctrl.discrete_bound["enforced"] is False
    F = [0.0, 0.0, 0.0, 0.0, 0.0, -3.0]
    gains = dataclasses.replace(EXACT, max_speed=FAST)
    q = _sim_z(gains, h, F, 0.1 - 1e-9)  # 10 updates (t = 0 … 90 ms) → state at 100 ms
    want = _analytic_step(gains.mass[2], gains.stiffness[2], gains.damping[2], -3.0, 0.1)
    assert abs(q[2] - want) <= gains.resolution[2] / 2 + 1e-12, (
        f"commanded z {q[2]} vs analytic {want} (resolution {gains.resolution[2]})"
    )


def test_discretization_is_validated_by_name():
    with pytest.raises(ValueError, match=r"controller\.admittance\.discretization.*'rk4'"):
        AdmittanceGains(discretization="rk4").validate()


def test_implicit_step_solves_the_backward_euler_equations():
    gains = dataclasses.replace(EXACT, discretization="implicit", max_speed=FAST)
    h, M, K, D = 10e-3, gains.mass[2], gains.stiffness[2], gains.damping[2]
    rng = np.random.default_rng(5)
    x, v, xd, f = (rng.normal(scale=1e-4, size=6) for _ in range(4))
    x1, v1 = admittance_step(x, v, f, xd, gains, h)
    # e⁺ − h v⁺ = e;  (K h/M) e⁺ + (1 + h D/M) v⁺ = v + h f/M
    A = np.array([[1.0, -h], [K * h / M, 1.0 + h * D / M]])
    e1, w1 = np.linalg.solve(A, [x[2] - xd[2], v[2] + h * f[2] / M])
    assert np.isclose(x1[2] - xd[2], e1, rtol=1e-10, atol=1e-16), f"e⁺ {x1[2] - xd[2]} vs {e1}"
    assert np.isclose(v1[2], w1, rtol=1e-10, atol=1e-16), f"v⁺ {v1[2]} vs {w1}"


def test_implicit_step_settles_at_force_over_stiffness_at_a_long_period():
    # 100 ms: ω·h = 6.3, d·h/M = 16 — the Euler step would diverge.
    gains = dataclasses.replace(EXACT, discretization="implicit", max_speed=FAST)
    x, v = np.zeros(6), np.zeros(6)
    f_ext = np.array([0.0, 0.0, -3.0, 0.0, 0.0, 0.0])
    for _ in range(200):
        x, v = admittance_step(x, v, f_ext, np.zeros(6), gains, 0.1)
    assert np.isclose(x[2], -3.0 / gains.stiffness[2], rtol=1e-9), f"settled at {x[2]}"
    ctrl = StageAdmittanceController(gains=gains, control_period=0.1, q0=np.zeros(6))
    assert ctrl.discrete_bound["enforced"] is False
