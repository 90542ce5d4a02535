"""Admittance, nominal + decaying blend and the discrete action set on fixed inputs."""

import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from precise_insert.configs.controllers import (
    AdmittanceGains,
    BlendConfig,
    DiscreteActionConfig,
)
from precise_insert.controllers.admittance import StageAdmittanceController, quantize
from precise_insert.controllers.blend import (
    DecayingBlend,
    blend_weight,
    blended_action,
    nominal_action,
)
from precise_insert.controllers.discrete_actions import DiscreteActionSet

H = 1e-3


def _admittance_sim(F, t_end, gains=None):
    gains = gains or AdmittanceGains()
    builder = DiagramBuilder()
    adm = builder.AddSystem(
        StageAdmittanceController(gains=gains, control_period=H, q0=np.zeros(6))
    )
    src = builder.AddSystem(ConstantVectorSource(np.asarray(F, dtype=float)))
    builder.Connect(src.get_output_port(), adm.GetInputPort("F_E_W_measured"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(t_end)
    return adm.GetOutputPort("stage_position_commanded").Eval(
        adm.GetMyContextFromRoot(sim.get_context())
    )


def test_admittance_settles_at_force_over_stiffness_on_resolution_grid():
    gains = AdmittanceGains()
    F = [0.0, 0.0, 0.004, 0.0, 0.0, -3.0]  # τz = 4 mN·m, fz = −3 N
    q = _admittance_sim(F, 10.0, gains)  # 15 time constants D/K of the z axis
    expect = np.array([0, 0, -3.0 / gains.stiffness[2], 0, 0, 0.004 / gains.stiffness[5]])
    res = np.asarray(gains.resolution)
    assert np.all(np.abs(q - expect) <= res / 2 + 1e-12), f"stage {q} vs F/K {expect}"
    assert np.allclose(q / res, np.round(q / res)), f"command off the resolution grid: {q}"


def test_admittance_speed_limit():
    gains = AdmittanceGains(max_speed=[1e-3] * 3 + [0.1] * 3)
    q = _admittance_sim([0, 0, 0, 0, 0, -1e3], 0.05, gains)
    assert abs(q[2]) <= 1e-3 * 0.05 + 1e-6, f"moved {q[2]} m in 50 ms at 1 mm/s"


def test_admittance_rejects_gains_beyond_discrete_bound():
    with pytest.raises(ValueError, match="admittance.stiffness"):
        StageAdmittanceController(
            gains=AdmittanceGains(stiffness=[1e6] * 6, discretization="semi_implicit"),
            control_period=H,
            q0=np.zeros(6),
        )
    with pytest.raises(ValueError, match="admittance.mass"):
        AdmittanceGains(mass=[0, 1, 1, 1, 1, 1]).validate()


def test_quantize_rounds_to_grid():
    assert np.allclose(quantize(np.array([1.4e-6, -2.6e-6]), np.array([1e-6, 1e-6])), [1e-6, -3e-6])


def test_nominal_and_blend_reproduce_eqs_7_8():
    p, goal, clip = np.array([0.0, 0.0, 0.1]), np.array([0.05, -0.002, 0.0]), np.array([0.01] * 3)
    a_ct = nominal_action(p, goal, clip)
    assert np.allclose(a_ct, [0.01, -0.002, 0.09])
    assert blend_weight(0.0, 2.0) == 1.0 and blend_weight(0.5, 2.0) == 0.75
    assert blend_weight(3.0, 2.0) == 0.0
    a_t = np.array([1.0, 2.0, 3.0])
    assert np.allclose(blended_action(a_t, a_ct, 0.5, 2.0), 0.25 * a_t + 0.75 * a_ct)


def test_decaying_blend_system_outputs_eq7_at_control_steps():
    cfg = BlendConfig(goal_guess=[0.02, 0.0, 0.0], clip=[0.005] * 3, horizon=0.01)
    builder = DiagramBuilder()
    blend = builder.AddSystem(DecayingBlend(config=cfg, control_period=H, R_WD=RotationMatrix()))
    X = builder.AddSystem(ConstantValueSource(AbstractValue.Make(RigidTransform([0.0, 0.0, 0.1]))))
    a = builder.AddSystem(ConstantVectorSource(np.array([0.0, 0.001, 0.1])))
    builder.Connect(X.get_output_port(), blend.GetInputPort("X_WE_measured"))
    builder.Connect(a.get_output_port(), blend.GetInputPort("residual_desired"))
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.004 + 1e-9)
    ctx = blend.GetMyContextFromRoot(sim.get_context())
    lam = blend.GetOutputPort("blend_weight_commanded").Eval(ctx)[0]
    p = blend.GetOutputPort("X_WE_desired").Eval(ctx).translation()
    a_ct = np.array([0.005, 0.0, 0.095])  # p + clip(goal − p, ±5 mm)
    assert math.isclose(lam, 0.6, abs_tol=1e-9), f"λ at t=4 ms, T=10 ms: {lam}"
    assert np.allclose(p, 0.4 * np.array([0.0, 0.001, 0.1]) + 0.6 * a_ct), f"a′ {p}"


def _blend_sim(p_meas, residual, horizon=0.01):
    cfg = BlendConfig(goal_guess=[0.02, 0.0, 0.0], clip=[0.005] * 3, horizon=horizon)
    builder = DiagramBuilder()
    blend = builder.AddSystem(DecayingBlend(config=cfg, control_period=H, R_WD=RotationMatrix()))
    X = builder.AddSystem(ConstantValueSource(AbstractValue.Make(RigidTransform(p_meas))))
    a = builder.AddSystem(ConstantVectorSource(np.asarray(residual, dtype=float)))
    builder.Connect(X.get_output_port(), blend.GetInputPort("X_WE_measured"))
    builder.Connect(a.get_output_port(), blend.GetInputPort("residual_desired"))
    return Simulator(builder.Build()), blend


def test_decaying_blend_goal_is_a_context_parameter_reset_with_the_context():
    p_meas, a_t = np.array([0.0, 0.0, 0.1]), np.array([0.0, 0.001, 0.1])
    sim, blend = _blend_sim(p_meas, a_t)
    default = sim.get_context().Clone()
    ctx = blend.GetMyMutableContextFromRoot(sim.get_mutable_context())
    assert np.array_equal(blend.get_goal(ctx), [0.02, 0.0, 0.0]), "default goal not in Context"
    blend.set_goal(ctx, [-0.003, 0.02, 0.1])
    sim.AdvanceTo(0.004 + 1e-9)
    p = blend.GetOutputPort("X_WE_desired").Eval(ctx).translation()
    a_ct = p_meas + np.clip(np.array([-0.003, 0.02, 0.1]) - p_meas, -0.005, 0.005)
    assert np.allclose(a_ct, [-0.003, 0.005, 0.1]), a_ct
    assert np.allclose(p, 0.4 * a_t + 0.6 * a_ct), f"a′ {p} does not use the goal in the Context"
    # Restoring the default Context restores the default goal (the env's reset path).
    sim.get_mutable_context().SetTimeStateAndParametersFrom(default)
    ctx = blend.GetMyMutableContextFromRoot(sim.get_mutable_context())
    assert np.array_equal(blend.get_goal(ctx), [0.02, 0.0, 0.0])
    blend.set_reference(ctx, [0.1, 0.2, 0.3])
    p = blend.GetOutputPort("X_WE_desired").Eval(ctx).translation()
    assert np.array_equal(p, [0.1, 0.2, 0.3]), f"held reference {p} not set"


@pytest.mark.parametrize("bad", [[0.0, 0.0], [0.0, np.nan, 0.0], "abc"])
def test_decaying_blend_rejects_bad_goal(bad):
    sim, blend = _blend_sim([0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    ctx = blend.GetMyMutableContextFromRoot(sim.get_mutable_context())
    with pytest.raises((ValueError, TypeError), match="p_goal"):
        blend.set_goal(ctx, bad)


def test_discrete_actions_match_seed_000_table_and_modulation():
    acts = DiscreteActionSet(DiscreteActionConfig())
    d = math.radians(0.2)
    assert np.allclose(acts.stage_delta(1), [3e-6, 0, -70e-6, -d, 0, 0])
    assert np.allclose(acts.stage_delta(4), [0, -3e-6, -70e-6, 0, d, 0])
    mod = DiscreteActionSet(DiscreteActionConfig(modulate=True, k_max=10.0))
    assert np.isclose(mod.stage_delta(0, reward=0.5)[2], -70e-6 * math.exp(0.5))
    assert np.isclose(mod.stage_delta(0, reward=-100.0)[2], -70e-6 * 0.05), "K not clamped to k_min"
    with pytest.raises(ValueError, match="action index"):
        acts.stage_delta(5)
