"""Every shipped contact loop, at its preset's control period and plant step (issue 24).

Ground truth is the sampled-data loop as the simulation closes it: Drake's SAP
step (implicit in the contact spring and the stage's PD actuators) between
samples, zero-order hold, one plant step of actuation latency, the preset's
force path. Each loop must be stable with PM >= 45° and GM >= 6 dB at the
stiffness identified from the preset's own simulation and stay so over
[k/10, 10 k]. ``analyze validate`` checks that this model predicts the
simulated steps (tests/controllers/test_validate_cases.py).
"""

import pytest

from precise_insert.controllers.analysis import analyze_scenario
from precise_insert.controllers.analysis_design import SHIPPED_LOOPS, stiffness_sweep
from precise_insert.controllers.contact_stiffness import identified_stiffness
from precise_insert.scenarios import make_scenario


@pytest.mark.slow
@pytest.mark.parametrize(("preset", "target"), SHIPPED_LOOPS)
def test_shipped_loop_is_stable_with_margins_over_the_stiffness_range(preset, target):
    scenario = make_scenario(preset)
    k = identified_stiffness(scenario).k_normal
    res = analyze_scenario(scenario, target, k_env=k)
    m = res.margins
    assert res.stable, (
        f"{preset} {target}: spectral radius {res.spectral_radius:.4f} >= 1 at k {k:.3g}"
    )
    assert res.meets_margins(), (
        f"{preset} {target} at k {k:.3g} N/m: PM {m.phase_margin_deg} deg, "
        f"GM {m.gain_margin_db} dB (need 45 deg / 6 dB; "
        f"loop gain stable {res.extras.get('loop_gain_stable')})"
    )
    sweep = stiffness_sweep(scenario, target, k_nominal=k)
    bad = [r for r in sweep["rows"] if not r["stable"]]
    assert not bad and sweep["meets_everywhere"], (
        f"{preset} {target} over k/10..10k: {sweep['rows']}"
    )


def test_the_old_stage_admittance_was_unstable_and_the_check_says_so():
    # The 0.5 kg / 80 N·s/m / 2e3 N/m admittance shipped before issue 24: its
    # coupled mode √(k_eff/M) ≈ 600 rad/s at a 2 ms period diverges.
    import dataclasses

    scenario = make_scenario("micro_peg")
    old = dataclasses.replace(
        scenario.controller.admittance,
        mass=[0.5] * 3 + [1e-3] * 3,
        damping=[80.0] * 3 + [0.1] * 3,
        stiffness=[2e3] * 3 + [2.0] * 3,
        discretization="semi_implicit",
    )
    k = identified_stiffness(scenario).k_normal
    res = analyze_scenario(scenario, "admittance", k_env=k, gains=old)
    assert not res.stable and res.spectral_radius > 1.1, res.spectral_radius
    assert not res.meets_margins()
