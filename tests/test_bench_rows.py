"""bench sim rows: plant step column, Drake/peer ratio, and the "before" overrides."""

from types import SimpleNamespace

import numpy as np
import pytest

from precise_insert.benchmarks.sim import add_peer_ratio, baseline_overrides, measure
from precise_insert.scenarios import Scenario, apply_overrides, make_scenario, preset_names


@pytest.mark.parametrize("name", preset_names())
def test_baseline_overrides_restore_the_pre_issue_14_defaults(name):
    before = apply_overrides(make_scenario(name), baseline_overrides(name))
    old = Scenario()  # the dataclass defaults every preset used before issue 14
    assert (before.time_step, before.control_period) == (old.time_step, old.control_period)
    assert before.contact.model == old.contact.model == "primitive"
    assert before.controller.arm_mode == old.controller.arm_mode == "torque"


def test_shaft_bearings_before_is_its_soft_shaft_without_margin():
    before = apply_overrides(make_scenario("shaft_bearing"), baseline_overrides("shaft_bearing"))
    old = Scenario().contact  # shaft_bearing used the contact defaults before issue 14
    assert before.contact.peg_hydroelastic_modulus == old.peg_hydroelastic_modulus == 5e8
    assert before.contact.hydroelastic_margin == old.hydroelastic_margin == 0.0
    assert before.contact.approximation == old.approximation == "sap"
    assert make_scenario("shaft_bearing").contact.peg_hydroelastic_modulus == 1e10, "after"


def test_rows_carry_the_plant_step_and_the_peer_ratio():
    scenario = make_scenario("round_peg_20um")
    X = np.tile(np.eye(4), (3, 1, 1))
    X[:, 2, 3] = scenario.robot.standoff  # hanging above the hole: no penetration
    trial = SimpleNamespace(
        inserted=False,
        termination="time_limit",
        X_HE=X,
        F_E_W=np.zeros((3, 6)),
        probe_index=None,
        sim_time_s=1.5,
        wall_time_s=3.0,
        cpu_time_s=2.5,
    )
    row = measure(scenario, trial, name="round_peg_20um/after", engine="drake")
    assert row["plant_time_step_s"] == scenario.time_step
    assert row["real_time_factor"] == pytest.approx(0.5)
    assert row["cpu_real_time_factor"] == pytest.approx(0.6)
    peers = [
        {"name": "round_peg_20um/mujoco_default", "engine": "mujoco", "real_time_factor": 4.0},
        {"name": "round_peg_20um/mujoco_stiff", "engine": "mujoco", "real_time_factor": 2.0},
    ]
    other = {"name": "micro_peg", "engine": "drake", "real_time_factor": 1.0}
    rows = [row, other, *peers]
    add_peer_ratio(rows)
    assert row["drake_over_peer_rtf"] == pytest.approx(0.5 / 4.0), (
        "ratio is not Drake / default peer"
    )
    assert row["drake_over_peer_rtf_by_peer"]["round_peg_20um/mujoco_stiff"] == pytest.approx(0.25)
    assert "drake_over_peer_rtf" not in other, "only round_peg_20um rows get the peer ratio"
