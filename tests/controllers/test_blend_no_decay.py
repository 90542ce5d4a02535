"""Seed 002's "without decay" ablation: ``BlendConfig.decay=False`` passes the reference through."""

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource, ConstantVectorSource

from precise_insert.configs.controllers import BlendConfig
from precise_insert.controllers.blend import DecayingBlend

H = 0.001


def test_no_decay_holds_lambda_at_zero_and_sends_the_given_reference():
    cfg = BlendConfig(goal_guess=[0.02, 0.0, 0.0], clip=[0.005] * 3, horizon=0.01, decay=False)
    builder = DiagramBuilder()
    blend = builder.AddSystem(DecayingBlend(config=cfg, control_period=H, R_WD=RotationMatrix()))
    X = builder.AddSystem(ConstantValueSource(AbstractValue.Make(RigidTransform([0.0, 0.0, 0.1]))))
    a_t = np.array([0.0, 0.001, 0.1])
    a = builder.AddSystem(ConstantVectorSource(a_t))
    builder.Connect(X.get_output_port(), blend.GetInputPort("X_WE_measured"))
    builder.Connect(a.get_output_port(), blend.GetInputPort("residual_desired"))
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.004 + 1e-9)  # with decay λ would be 0.6 here
    ctx = blend.GetMyContextFromRoot(sim.get_context())
    assert blend.GetOutputPort("blend_weight_commanded").Eval(ctx)[0] == 0.0
    assert np.allclose(blend.GetOutputPort("X_WE_desired").Eval(ctx).translation(), a_t)


def test_decay_must_be_a_bool():
    with pytest.raises(TypeError, match="controller.blend.decay"):
        BlendConfig(decay="no").validate()
