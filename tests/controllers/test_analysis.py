"""Analysis: Linearize poles vs the analytic 1-DOF model, margins, design, CLI."""

import json
import math

import numpy as np
import pytest
from plants import add_gantry, z_mass
from pydrake.multibody.plant import MultibodyPlant

from precise_insert.configs.controllers import HybridGains, ImpedanceGains
from precise_insert.controllers import analysis

H = 1e-3


def _gantry_model():
    plant = MultibodyPlant(0.0)
    instance, frame_E = add_gantry(plant)
    plant.Finalize()
    return analysis.AnalysisModel(plant, frame_E, instance, np.zeros(6))


def _closest(poles, target):
    p = np.array([complex(re, im) for re, im in poles])
    return p[np.argmin(np.abs(p - target))]


def test_linearized_poles_match_analytic_mass_spring_damper():
    k, zeta, k_env = 400.0, 0.4, 2000.0
    gains = ImpedanceGains(
        stiffness=np.diag([30.0] * 3 + [k] * 3).tolist(),
        damping_ratio=zeta,
        nullspace_stiffness=0.0,
        nullspace_damping=0.0,
    )
    res = analysis.analyze_impedance(_gantry_model(), gains, k_env=k_env, control_period=H)
    m = z_mass()
    d = 2 * zeta * math.sqrt(k * m)  # modal damping designed on the free-space mode
    analytic = np.roots([m, d, k + k_env])
    for p in analytic:
        got = _closest(res["poles"], p)
        assert abs(got - p) / abs(p) < 0.05, f"pole {got} vs analytic {p}"
    assert res["stable"] and res["passive"], res
    assert res["discrete"]["ok"], res["discrete"]


def test_hybrid_force_loop_margins_and_discrete_check_match_routh():
    model = _gantry_model()
    ok = analysis.analyze_hybrid(model, HybridGains(), k_env=1e4, control_period=H)
    assert ok["stable"] and ok["gain_margin_db"] > 6 and ok["phase_margin_deg"] > 30, ok
    # Routh for m s³ + d s² + k(1+kp) s + k ki: unstable once ki > d (1 + kp) / m.
    m = ok["task_mass_z"]
    bad = HybridGains(force_damping=10.0, force_ki=3.0 * 10.0 * 1.5 / m)
    res = analysis.analyze_hybrid(model, bad, k_env=1e4, control_period=H)
    assert not res["discrete"]["ok"], "discrete check passed a Routh-unstable force loop"
    assert res["phase_margin_deg"] is None or res["phase_margin_deg"] < 0, res["phase_margin_deg"]


def test_passivity_check_on_known_systems():
    A = np.array([[0.0, 1.0], [-100.0, -2.0]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[0.0, 1.0]])  # velocity out of a mass-spring-damper: positive real
    w = np.logspace(-1, 3, 200)
    assert analysis.passivity_check(A, B, C, w)["passive"]
    assert not analysis.passivity_check(A, B, -C, w)["passive"]


def test_casadi_design_meets_its_constraints():
    out = analysis.design_gains(
        m_z=3.0, k_env_range=(1e3, 1e5), control_period=H, max_overshoot=0.05, max_peak_force=30.0
    )
    worst = out["predicted"]["worst"]
    assert worst["stable"], out
    assert worst["overshoot"] <= 0.05 + 1e-6, worst
    assert worst["peak_force"] <= 30.0 + 1e-3, worst
    assert all(r["omega_h"] <= 0.3 + 1e-6 for r in out["predicted"]["per_environment"])
    with pytest.raises(ValueError, match="k_env_range"):
        analysis.design_gains(m_z=3.0, k_env_range=(1e5, 1e3), control_period=H)


@pytest.mark.slow
def test_cli_analyze_json_keys(capsys, tmp_path):
    from precise_insert.cli import main

    for target in ("impedance", "hybrid", "design"):
        args = ["analyze", target, "--json"] + (
            ["--plots", str(tmp_path)] if target != "design" else []
        )
        assert main(args) == 0
        out = json.loads(capsys.readouterr().out)
        for key in ("stable", "poles", "gain_margin_db", "phase_margin_deg", "passive"):
            assert key in out, f"{target}: missing {key}"
        if target == "design":
            assert (
                "gains" in out and "predicted_overshoot" in out and "predicted_settling_time" in out
            )
    assert (tmp_path / "hybrid_bode.png").stat().st_size > 1000
