"""Sampled-data loop analysis against analytic discrete margins and brute-force simulation."""

import math

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from precise_insert.controllers.analysis import analyze_loop
from precise_insert.controllers.analysis_linearize import LinearController
from precise_insert.controllers.analysis_model import LinearPlant
from precise_insert.controllers.analysis_sampled import Timing, loop_margins

H = 1e-3


def _force_plant(m: float, d: float, k: float) -> LinearPlant:
    """m ẍ + d ẋ + k x = u (+ w); outputs [x, ẋ, z_E = x, f_contact = k x]; m = 0: first order."""
    if m == 0.0:
        A, B = np.array([[-k / d]]), np.array([[1.0 / d]])
        C = np.array([[1.0], [1.0], [k]])
        states = ["x"]
    else:
        A = np.array([[0.0, 1.0], [-k / m, -d / m]])
        B = np.array([[0.0], [1.0 / m]])
        C = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [k, 0.0]])
        states = ["x", "v"]
    return LinearPlant(
        A=A,
        B_u=B,
        B_w=B.copy(),
        C=C,
        state_names=states,
        output_names=[f"y_{s}" for s in states] + ["z_E", "f_contact"],
        u0=np.zeros(1),
        J=None,
        M=None,
    )


def _force_pi(kp: float, ki: float, n_states: int) -> LinearController:
    """u = f_ref + kp (f_ref − F) + ξ, ξ⁺ = ξ + h ki (f_ref − F) (the hybrid's force law)."""
    zeros = [0.0] * n_states
    return LinearController(
        A=np.eye(1),
        B=np.array([zeros + [-H * ki, H * ki]]),
        C=np.eye(1),
        D=np.array([zeros + [-kp, 1.0 + kp]]),
        input_names=[f"y_{s}" for s in (["x"] if n_states == 1 else ["x", "v"])]
        + ["F_meas", "f_ref"],
        state_names=["xi"],
        uses_force=True,
    )


def _analyze(lp, lc, k):
    return analyze_loop(
        "force PI", lp, lc, Timing(H, H), break_point="force_measured_z", break_dirs=None, k_env=k
    )


def test_first_order_pi_loop_margins_are_the_analytic_ones():
    # d ẋ + k x = u, f = k x: ZOH gives (1 − a)/(z − a), a = e^{−hk/d}. A PI whose zero
    # cancels a (ki = kp (1 − a)/h) and the one-step latency leave L = K/((z − 1) z),
    # K = kp (1 − a): GM = 1/K, and |L| = 1 at 2 sin(θ/2) = K with ∠L = −π/2 − 3θ/2.
    k, d, kp = 1e4, 20.0, 0.8
    a = math.exp(-H * k / d)
    lc = _force_pi(kp, kp * (1 - a) / H, 1)
    lc.D[0, -1] = kp  # no feed-forward: u = kp e + ξ, so L is exactly K/((z − 1) z)
    res = _analyze(_force_plant(0.0, d, k), lc, k)
    K = kp * (1 - a)
    theta = 2 * math.asin(K / 2)
    assert res.stable, res.to_json()
    assert res.margins.gain_margin_db == pytest.approx(-20 * math.log10(K), abs=1e-6)
    assert res.margins.phase_margin_deg == pytest.approx(90 - 1.5 * math.degrees(theta), abs=1e-6)
    assert res.margins.gain_crossover_rad_s == pytest.approx(theta / H, rel=1e-6)


def _zoh_second_order(m, d, k):
    """Closed-form ZOH pulse transfer function of k/(m s² + d s + k) (underdamped)."""
    wn = math.sqrt(k / m)
    zeta = d / (2 * math.sqrt(k * m))
    wd = wn * math.sqrt(1 - zeta**2)
    e, c, s = math.exp(-zeta * wn * H), math.cos(wd * H), math.sin(wd * H)
    r = zeta * wn / wd
    num = [1 - e * (c + r * s), e * e + e * (r * s - c)]
    den = [1.0, -2 * e * c, e * e]
    return num, den


def _analytic_gain_margin(m, d, k, kp, ki):
    """GM of L = (1 + kp − ... ) from the closed-form ZOH TF and the exact phase crossover."""
    num, den = _zoh_second_order(m, d, k)

    def L(theta):
        z = np.exp(1j * theta)
        G = np.polyval(num, z) / np.polyval(den, z)
        C = kp + ki * H / (z - 1)  # feedback path of the measured force
        return C * G / z  # one step of actuation latency

    grid = np.linspace(1e-4, math.pi - 1e-6, 20000)
    im = np.array([L(t).imag for t in grid])
    crossings = [
        brentq(lambda t: L(t).imag, grid[i], grid[i + 1], xtol=1e-14)
        for i in np.flatnonzero(np.diff(np.sign(im)))
    ]
    if L(math.pi).real < 0:  # L(−1) is real: the Nyquist point is a phase crossover
        crossings.append(math.pi)
    ups = [-1 / L(t).real for t in crossings if -1 < L(t).real < 0]
    assert ups, "the test loop must have a phase crossover inside the unit circle"
    return min(ups)


def test_mass_spring_pi_loop_gain_margin_matches_closed_form_zoh():
    m, d, k, kp, ki = 2.0, 400.0, 1e5, 0.5, 5.0
    lp = _force_plant(m, d, k)
    res = _analyze(lp, _force_pi(kp, ki, 2), k)
    gm = _analytic_gain_margin(m, d, k, kp, ki)
    assert res.stable, res.to_json()
    assert res.margins.gain_margin_db == pytest.approx(20 * math.log10(gm), abs=1e-4), (
        f"sampled-data GM {res.margins.gain_margin_db} dB vs closed form {20 * math.log10(gm)}"
    )
    # The margin is where the closed loop itself goes unstable: scale the feedback gains.
    for factor, expect in ((0.98 * gm, True), (1.02 * gm, False)):
        scaled = _force_pi(kp * factor, ki * factor, 2)
        scaled.D[0, -1] = 1.0 + kp  # the reference path is not in the loop
        got = _analyze(lp, scaled, k).stable
        assert got is expect, f"gain x{factor:.3f}: stable {got}, expected {expect}"


def _brute_force_growth(lp: LinearPlant, kp: float, kd: float, steps: int = 3000) -> float:
    """|x| after ``steps`` periods / |x0| by exact stepping: u_k = −kp x_k − kd v_k applied
    one period late (ZOH), independent of the analysis code."""
    A, B = lp.A, lp.B_u
    E = scipy.linalg.expm(np.block([[A, B], [np.zeros((1, 3))]]) * H)
    Phi, Gam = E[:2, :2], E[:2, 2:]
    x, u_held = np.array([1e-3, 0.0]), 0.0
    for _ in range(steps):
        u_new = -kp * x[0] - kd * x[1]
        x = Phi @ x + Gam[:, 0] * u_held
        u_held = u_new
        if np.linalg.norm(x) > 1.0:  # grown a thousandfold: diverging
            break
    return float(np.linalg.norm(x) / 1e-3)


def test_continuous_stable_but_sampled_unstable_loop_is_reported_unstable():
    # A stiff PD on a mass: stable in continuous time for any gains; with the 1 ms hold
    # and one period of latency the fast mode (ω h ≈ 0.7) goes unstable.
    m, kp, kd = 1.0, 5e5, 200.0
    lp = _force_plant(m, 1e-9, 0.0)
    law = LinearController(
        A=np.zeros((0, 0)),
        B=np.zeros((0, 4)),
        C=np.zeros((1, 0)),
        D=np.array([[-kp, -kd, 0.0, 0.0]]),
        input_names=["y_x", "y_v", "F_meas", "f_ref"],
        state_names=[],
        uses_force=False,
    )
    res = analyze_loop(
        "PD",
        lp,
        law,
        Timing(H, H),
        break_point="command_z",
        break_dirs=(np.ones(1), np.ones(1)),
        k_env=0.0,
    )
    assert _brute_force_growth(lp, kp, kd) > 1e3, "ground truth: the sampled loop must diverge"
    assert res.continuous_stable, "the continuous idealisation of a PD on a mass is stable"
    assert not res.stable and res.spectral_radius > 1.0, res.to_json()
    assert not res.meets_margins()
    # and a soft PD that the brute-force stepping finds decaying is reported stable
    soft = LinearController(**{**law.__dict__, "D": np.array([[-1e3, -60.0, 0.0, 0.0]])})
    ok = analyze_loop(
        "PD",
        lp,
        soft,
        Timing(H, H),
        break_point="command_z",
        break_dirs=(np.ones(1), np.ones(1)),
        k_env=0.0,
    )
    assert _brute_force_growth(lp, 1e3, 60.0) < 1e-3 and ok.stable, ok.to_json()


def test_loop_margins_reject_mimo_and_substeps_must_divide():
    import control as ct

    with pytest.raises(ValueError, match="SISO"):
        loop_margins(ct.ss(np.eye(2) * 0.5, np.eye(2), np.eye(2), np.zeros((2, 2)), H))
    with pytest.raises(ValueError, match="plant_step"):
        Timing(plant_step=3e-4, control_period=1e-3)
