"""The blend's horizon in actions (issue 30): λ_k = max(0, 1 − k/T) per action."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from precise_insert.configs.controllers import BlendConfig
from precise_insert.controllers.blend import DecayingBlend, step_blend_weight


def test_step_weight_is_constant_over_each_action_and_reaches_zero_at_T():
    P, T = 0.065, 100
    assert step_blend_weight(0.0, P, T) == 1.0
    assert step_blend_weight(0.064, P, T) == 1.0  # still the first action
    assert step_blend_weight(P, P, T) == pytest.approx(0.99)
    assert step_blend_weight(45 * P, P, T) == pytest.approx(0.55)  # a 3 s horizon gave 0.0
    assert step_blend_weight(99 * P + 0.01, P, T) == pytest.approx(0.01)
    assert step_blend_weight(100 * P, P, T) == 0.0 and step_blend_weight(1e3, P, T) == 0.0


@pytest.mark.parametrize("kwargs, field", [(dict(action_period=0.0), "action_period"),
                                           (dict(horizon_steps=0), "horizon_steps"),
                                           (dict(horizon_steps=2.5), "horizon_steps")])
def test_step_weight_rejects_bad_input(kwargs, field):
    args = dict(t=0.0, action_period=0.065, horizon_steps=100) | kwargs
    with pytest.raises(ValueError, match=field):
        step_blend_weight(**args)


@pytest.mark.parametrize("kwargs, field", [(dict(horizon_steps=-1), "horizon_steps"),
                                           (dict(action_period=-0.1), "action_period")])
def test_config_names_the_bad_field(kwargs, field):
    with pytest.raises(ValueError, match=f"controller.blend.{field}"):
        BlendConfig(**kwargs).validate()


def test_blend_alone_needs_an_action_period_with_a_step_horizon():
    with pytest.raises(ValueError, match=r"controller.blend.action_period.*0\.0"):
        DecayingBlend(config=BlendConfig(goal_guess=[0, 0, 0], horizon_steps=10),
                      control_period=0.005, R_WD=RotationMatrix())


def test_blend_system_holds_lambda_per_action():
    # 5 ms control ticks, 20 ms actions, T = 4 actions: λ = 1, .75, .5, .25, 0 per action.
    cfg = BlendConfig(goal_guess=[0.02, 0.0, 0.0], clip=[0.005] * 3, horizon_steps=4,
                      action_period=0.02)
    builder = DiagramBuilder()
    blend = builder.AddSystem(DecayingBlend(config=cfg, control_period=0.005,
                                            R_WD=RotationMatrix()))
    src = builder.AddSystem(ConstantValueSource(AbstractValue.Make(RigidTransform())))
    builder.Connect(src.get_output_port(), blend.GetInputPort("X_WE_measured"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    ctx = blend.GetMyMutableContextFromRoot(sim.get_mutable_context())
    blend.GetInputPort("residual_desired").FixValue(ctx, np.zeros(3))
    seen = []
    for k in range(6):
        sim.AdvanceTo(0.02 * k + 0.0175)  # the last tick inside action k
        seen.append(blend.GetOutputPort("blend_weight_commanded").Eval(ctx)[0])
    assert seen == pytest.approx([1.0, 0.75, 0.5, 0.25, 0.0, 0.0])
    # eq 7 with a zero residual at P_t = 0: a′ = λ·clip(P_gc) = λ·5 mm along x.
    p = blend.GetOutputPort("X_WE_desired").Eval(ctx).translation()
    assert p == pytest.approx([0.0, 0.0, 0.0])
