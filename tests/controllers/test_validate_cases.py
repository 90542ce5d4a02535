"""``analyze validate``: the SAP loop model against the simulated station (issue 24).

Ground truth is the simulation. The linear model must agree within 20 % (or the
floors of ``analysis_validate.compare``) on every figure of the free-space
impedance step, on rise and steady state of the preloaded in-contact steps (its
undamped contact spring overestimates their overshoot: BENCHMARKS.md, "Shipped
loops"), and on rise, overshoot and steady state of the stage admittance step
(whose settling the 1 µm command quantum sets).
"""

import numpy as np
import pytest

from precise_insert.controllers import analysis_validate as V
from precise_insert.controllers.contact_stiffness import identified_stiffness, operating_force
from precise_insert.scenarios import make_scenario


def _agree(case, metrics):
    bad = {m: (case.metrics["simulated"][m], case.metrics["sap"][m])
           for m in metrics if not case.agreement["sap"][m]}
    assert not bad, f"{case.scenario}/{case.name}: simulated vs sap disagree on {bad}"


@pytest.mark.slow
def test_arm_steps_free_space_and_in_contact():
    arm = make_scenario("shaft_bearing")
    k, f_op = identified_stiffness(arm).k_normal, operating_force(arm)
    free = V.impedance_case(arm)
    _agree(free, V.METRICS)
    for case in (V.impedance_contact_case(arm, k_env=k, force=f_op), V.hybrid_case(arm, k_env=k)):
        assert case.stable["sap"], f"{case.name}: the SAP loop model is unstable"
        assert not any("lifted off" in n for n in case.notes), case.notes
        _agree(case, ("rise_time", "steady_state_error"))
        half = case.simulated[len(case.simulated) // 2 :]
        assert np.ptp(half) < 0.02 * abs(case.step), (
            f"{case.name}: the simulation still swings {np.ptp(half):.3g} N over its last half"
        )


@pytest.mark.slow
def test_stage_admittance_step():
    stage = make_scenario("micro_peg")
    case = V.admittance_case(
        stage, k_env=identified_stiffness(stage).k_normal, force=operating_force(stage)
    )
    assert case.stable["sap"] and case.stable["zoh"], case.stable
    _agree(case, ("overshoot_pct", "rise_time", "steady_state_error"))
