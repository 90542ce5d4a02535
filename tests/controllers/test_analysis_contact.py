"""Contact stiffness identification, the stored table, robust design and the CLI."""

import copy
import dataclasses
import json

import pytest

from precise_insert.controllers import contact_stiffness as cs
from precise_insert.controllers.analysis import analyze_scenario
from precise_insert.controllers.analysis_design import design_robust, gains_with
from precise_insert.models_sdf.geometry import ContactProperties, HoleGeometry, PegGeometry
from precise_insert.scenarios import make_scenario, preset_names


def _flat_press_scenario(modulus: float):
    """A cube (4 mm, sharp edges) pressed by the stage on a wide flat plate."""
    s = make_scenario("micro_peg")
    s.peg = PegGeometry(shape="square", radius=2e-3, length=4e-3, chamfer=0.0, mass=2e-3)
    s.hole = HoleGeometry(
        style="plate", clearance=20e-6, depth=3e-3, chamfer=0.1e-3, outer_half_width=10e-3
    )
    s.contact = ContactProperties(peg_hydroelastic_modulus=modulus, peg_resolution_hint=1e-3)
    return s.validate()


@pytest.mark.slow
def test_flat_press_stiffness_matches_the_hydroelastic_formula():
    # Drake's compliant box: pressure E·d/h with d the depth below the face and h the
    # smallest half size, so a flat face of area A pressed by δ carries E·A·δ/h:
    # k = E·(2r)²/min(r, L/2).
    E = 1e7
    s = _flat_press_scenario(E)
    r, L = s.peg.radius, s.peg.length
    k_formula = E * (2 * r) ** 2 / min(r, L / 2)
    got = cs.identify_contact_stiffness(s, lateral=False)
    assert got.k_normal == pytest.approx(k_formula, rel=0.05), (
        f"identified {got.k_normal:.4g} N/m vs hydroelastic formula {k_formula:.4g} N/m "
        f"(points {got.normal_points})"
    )
    forces = [p[0] for p in got.normal_points]
    assert forces[0] < forces[1], f"the press levels did not increase the force: {forces}"


def test_every_preset_has_a_stored_identification_under_its_current_key():
    table = cs.load_table()
    for name in preset_names():
        s = make_scenario(name)
        entry = table.get(cs.scenario_key(s))
        assert entry is not None, (
            f"{name}: no identified stiffness for the current physics; run "
            f"`precise-insert analyze contact --scenario {name} --store`"
        )
        assert entry["scenario"] == name and entry["k_normal"] > 0, entry
        assert entry["operating_force"] == cs.operating_force(s)


def test_key_follows_the_contact_and_the_stage_force_follows_the_strategy():
    from precise_insert.strategies import StageStrategyGains

    s = make_scenario("micro_peg")
    t = copy.deepcopy(s)
    t.contact.peg_hydroelastic_modulus *= 2
    assert cs.scenario_key(s) != cs.scenario_key(t), "a stiffer peg must not reuse the entry"
    t = copy.deepcopy(s)
    t.controller.impedance.nullspace_damping += 1.0
    assert cs.scenario_key(s) == cs.scenario_key(t), "gains do not change the contact"
    assert cs.STAGE_OPERATING_FORCE == StageStrategyGains().push_force
    t = copy.deepcopy(s)
    t.hole.top_face_rings = True
    assert cs.scenario_key(s) != cs.scenario_key(t), "a re-triangulated top face is new contact"


@pytest.mark.slow
def test_robust_design_meets_its_margins_or_says_none_exist():
    s = make_scenario("micro_peg")
    # Start from the lightly damped admittance shipped before issue 24 (unstable in contact).
    s.controller.admittance = dataclasses.replace(
        s.controller.admittance, mass=[0.5] * 3 + [1e-3] * 3, damping=[80.0] * 3 + [0.1] * 3
    )
    k = cs.identified_stiffness(s).k_normal
    good = {"mass_z": (2.0, 5.0), "damping_z": (800.0, 2000.0), "stiffness_z": (2000.0, 5000.0)}
    out = design_robust(s, "admittance", k_nominal=k, samples=2, candidates=3, bounds=good)
    assert out["found"] and not out["shipped_meets"], out
    assert out["k_env_interval"] == pytest.approx([k / 10, k * 10])
    gains = gains_with("admittance", s.controller.admittance, out["gains"])
    for k_check in out["k_env_interval"]:  # re-check independently through the public API
        res = analyze_scenario(s, "admittance", k_env=k_check, gains=gains)
        assert res.meets_margins(), (k_check, res.to_json()["phase_margin_deg"])
    bad = {"mass_z": (0.05, 0.1), "damping_z": (5.0, 10.0), "stiffness_z": (2000.0, 2001.0)}
    none = design_robust(s, "admittance", k_nominal=k, samples=2, candidates=2, bounds=bad)
    assert not none["found"] and none["gains"], none
    assert min(r["surplus"] for r in none["per_stiffness"]) < 0, none["per_stiffness"]
    with pytest.raises(ValueError, match="bounds"):
        design_robust(s, "admittance", k_nominal=k, bounds={"mass_z": (1.0, 2.0)})


def test_cli_analyze_uses_the_identified_stiffness(capsys, tmp_path):
    from precise_insert.cli import main

    assert main(["analyze", "hybrid", "--scenario", "shaft_bearing", "--json",
                 "--plots", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    k = cs.identified_stiffness(make_scenario("shaft_bearing")).k_normal
    assert out["k_env"] == pytest.approx(k) and out["k_env_source"].startswith("identified")
    period_ms = f"h = {make_scenario('shaft_bearing').control_period * 1e3:g} ms"
    assert out["stability_checked"].startswith("sampled-data") and period_ms in out["loop"]
    assert set(out["models"]) >= {"plant", "controller", "loop_gain", "closed_loop"}
    assert (tmp_path / "shaft_bearing_hybrid_bode.png").stat().st_size > 1000
    assert main(["analyze", "contact", "--scenario", "micro_peg", "--json"]) == 0
    contact = json.loads(capsys.readouterr().out)
    assert contact["k_normal"] == pytest.approx(
        cs.identified_stiffness(make_scenario("micro_peg")).k_normal
    )
    assert main(["analyze", "impedance", "--scenario", "micro_peg"]) == 2
    assert "does not drive a stage" in capsys.readouterr().err
