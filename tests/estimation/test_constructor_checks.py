"""Plant-effect constructors reject bad arguments, naming them (before any simulation)."""

import math

import numpy as np
import pytest

from precise_insert.estimation.plant_effects import JointFriction


@pytest.mark.parametrize(
    ("kwargs", "needle"),
    [
        ({"num_positions": 0, "viscous": [], "coulomb": []}, "num_positions"),
        ({"num_positions": -1, "viscous": [0.1], "coulomb": [0.1]}, "num_positions"),
        ({"num_positions": 1.5, "viscous": [0.1], "coulomb": [0.1]}, "num_positions"),
        (
            {"num_positions": 1, "viscous": [0.1], "coulomb": [0.1], "stribeck_velocity": 0.0},
            "rad/s",
        ),
        (
            {"num_positions": 1, "viscous": [0.1], "coulomb": [0.1], "stribeck_velocity": math.inf},
            "stribeck_velocity",
        ),
    ],
)
def test_joint_friction_rejects(kwargs, needle):
    with pytest.raises(ValueError) as info:
        JointFriction(**kwargs)
    assert needle in str(info.value), f"message {str(info.value)!r} does not name {needle!r}"


def test_joint_friction_accepts_a_numpy_joint_count():
    friction = JointFriction(num_positions=np.int64(1), viscous=[0.5], coulomb=[0.0])
    ctx = friction.CreateDefaultContext()
    friction.get_input_port().FixValue(ctx, [0.0, 2.0])
    assert friction.get_output_port().Eval(ctx)[0] == pytest.approx(-1.0), "τ = −b·v = −1 N·m"
