"""The stage admittance with the target fed forward (``reference="feedforward"``, issue 29)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from precise_insert.configs.controllers import AdmittanceGains
from precise_insert.controllers.admittance import StageAdmittanceController

H = 2e-3


def _command(gains, *, target, force, t_end):
    builder = DiagramBuilder()
    adm = builder.AddSystem(StageAdmittanceController(gains=gains, control_period=H,
                                                      q0=np.zeros(6)))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = adm.GetMyMutableContextFromRoot(sim.get_mutable_context())
    adm.GetInputPort("F_E_W_measured").FixValue(ctx, force)
    adm.GetInputPort("stage_position_desired").FixValue(ctx, target)
    sim.AdvanceTo(t_end)
    return adm.GetOutputPort("stage_position_commanded").Eval(ctx)


def test_a_target_step_is_executed_at_the_stage_speed_not_at_d_over_k():
    target = np.array([0.0, 0.0, -30e-6, 0.0, 0.0, 0.0])
    ff = AdmittanceGains(reference="feedforward")
    # 30 µm at max_speed 5 mm/s: 10 µm per 2 ms period → there after 3 updates (t = 0, 2, 4 ms)
    z = _command(ff, target=target, force=np.zeros(6), t_end=5e-3)[2]
    assert z == pytest.approx(-30e-6, abs=1e-12), f"feedforward command {z} after 3 periods"
    z2 = _command(ff, target=target, force=np.zeros(6), t_end=3e-3)[2]
    assert z2 == pytest.approx(-20e-6, abs=1e-12), "the step is rate-limited to max_speed·h"
    spring = _command(AdmittanceGains(), target=target, force=np.zeros(6), t_end=5e-3)[2]
    assert abs(spring) < 2e-6, f"the spring reference lags (D/K = 0.65 s): {spring}"


def test_a_held_force_offsets_the_command_by_force_over_stiffness():
    gains = AdmittanceGains(reference="feedforward")
    target = np.array([1e-4, 0.0, -2e-4, 0.0, 0.0, 0.0])
    force = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.1])  # 0.1 N up on the part (Drake order τ; f)
    z = _command(gains, target=target, force=force, t_end=6.0)[2]  # ≫ D/K
    want = -2e-4 + 0.1 / gains.stiffness[2]
    assert z == pytest.approx(want, abs=gains.resolution[2]), f"settled at {z}, want {want}"


def test_reference_is_validated_by_name():
    with pytest.raises(ValueError, match=r"controller\.admittance\.reference.*'ahead'"):
        AdmittanceGains(reference="ahead").validate()
