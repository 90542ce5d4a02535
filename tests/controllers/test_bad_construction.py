"""Public constructors reject bad input at construction, naming the argument.

Each case passes one bad argument (wrong type, NaN, infinity, out of range)
and expects ValueError/TypeError whose message names that argument, before
any simulation runs.
"""

import math

import numpy as np
import pytest
from plants import make_gantry_diagram
from pydrake.math import RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from precise_insert.configs.controllers import (
    AdmittanceGains,
    BlendConfig,
    DiscreteActionConfig,
    HybridGains,
    ImpedanceGains,
    SkillConfig,
)
from precise_insert.controllers.admittance import StageAdmittanceController
from precise_insert.controllers.allocation import TorqueAllocator
from precise_insert.controllers.blend import DecayingBlend
from precise_insert.controllers.discrete_actions import DiscreteActionSet, DiscreteActionSystem
from precise_insert.controllers.hybrid import HybridForceImpedanceController
from precise_insert.controllers.impedance import CartesianImpedanceController
from precise_insert.controllers.skills import Approach


def _raises(kind, needle, build):
    with pytest.raises(kind) as info:
        build()
    assert needle in str(info.value), f"message {str(info.value)!r} does not name {needle!r}"


@pytest.fixture(scope="module")
def gantry():
    builder, plant, _, instance, frame_E = make_gantry_diagram()
    plant.Finalize()
    return builder, plant, instance, frame_E


@pytest.mark.parametrize(
    ("kwargs", "kind", "needle"),
    [
        ({"gains": None}, TypeError, "gains must be a ImpedanceGains"),
        ({"gains": HybridGains()}, TypeError, "HybridGains"),
        ({"plant": None}, TypeError, "plant must be a MultibodyPlant"),
        ({"frame_E": "E"}, TypeError, "frame_E must be a Frame"),
        ({"control_period": math.inf}, ValueError, "control_period"),
        ({"control_period": math.nan}, ValueError, "control_period"),
        ({"q_posture": np.full(6, np.nan)}, ValueError, "q_posture"),
    ],
)
def test_impedance_controller_rejects(gantry, kwargs, kind, needle):
    _, plant, instance, frame_E = gantry
    args = dict(
        plant=plant,
        frame_E=frame_E,
        gains=ImpedanceGains(),
        control_period=1e-3,
        model_instance=instance,
    )
    _raises(kind, needle, lambda: CartesianImpedanceController(**{**args, **kwargs}))


def test_hybrid_controller_rejects_wrong_gains(gantry):
    _, plant, instance, frame_E = gantry
    _raises(
        TypeError,
        "gains must be a HybridGains",
        lambda: HybridForceImpedanceController(
            plant=plant,
            frame_E=frame_E,
            gains=ImpedanceGains(),
            control_period=1e-3,
            model_instance=instance,
        ),
    )


@pytest.mark.parametrize(
    ("kwargs", "kind", "needle"),
    [
        ({"gains": None}, TypeError, "gains must be an AdmittanceGains"),
        ({"gains": HybridGains()}, TypeError, "AdmittanceGains"),
        ({"control_period": math.inf}, ValueError, "control_period"),
        ({"q0": [0.0] * 5}, ValueError, "q0"),
    ],
)
def test_admittance_rejects(kwargs, kind, needle):
    args = dict(gains=AdmittanceGains(), control_period=1e-3, q0=np.zeros(6))
    _raises(kind, needle, lambda: StageAdmittanceController(**{**args, **kwargs}))


@pytest.mark.parametrize(
    ("kwargs", "kind", "needle"),
    [
        ({"config": None}, TypeError, "config must be a BlendConfig"),
        ({"R_WD": np.eye(3)}, TypeError, "R_WD must be a RotationMatrix"),
        ({"t0": math.nan}, ValueError, "t0"),
        ({"control_period": math.inf}, ValueError, "control_period"),
        ({"p_goal": [0.0, math.nan, 0.0]}, ValueError, "p_goal"),
    ],
)
def test_blend_rejects(kwargs, kind, needle):
    args = dict(
        config=BlendConfig(), control_period=1e-3, R_WD=RotationMatrix(), p_goal=[0.0, 0.0, 0.0]
    )
    _raises(kind, needle, lambda: DecayingBlend(**{**args, **kwargs}))


def test_discrete_and_skill_configs_must_have_their_type():
    _raises(TypeError, "DiscreteActionConfig", lambda: DiscreteActionSet(None))
    _raises(
        TypeError,
        "DiscreteActionConfig",
        lambda: DiscreteActionSystem(config=SkillConfig(), period=0.1, q0=np.zeros(6)),
    )
    _raises(TypeError, "SkillConfig", lambda: Approach(DiscreteActionConfig()))


@pytest.mark.parametrize("name", ["regularization", "eps"])
@pytest.mark.parametrize("value", [math.nan, math.inf, 0.0, -1.0])
def test_allocator_rejects_bad_tolerances(name, value):
    _raises(ValueError, name, lambda: TorqueAllocator(7, **{name: value}))


def test_station_rejects_a_missing_builder():
    """Drake aborts the whole process on a null builder; we must raise first."""
    from precise_insert.scenarios import make_scenario
    from precise_insert.station import add_insertion_station

    scenario = make_scenario("micro_peg")
    _raises(
        TypeError,
        "builder must be a DiagramBuilder",
        lambda: add_insertion_station(builder=None, scenario=scenario),
    )
    _raises(
        TypeError,
        "meshcat must be a Meshcat",
        lambda: add_insertion_station(builder=DiagramBuilder(), scenario=scenario, meshcat="x"),
    )


def test_run_insertion_rejects_bad_arguments_before_building():
    from precise_insert.scenarios import make_scenario
    from precise_insert.strategies import run_insertion

    scenario = make_scenario("micro_peg")
    _raises(TypeError, "scenario must be a Scenario", lambda: run_insertion("micro_peg"))
    _raises(ValueError, "settle_time", lambda: run_insertion(scenario, settle_time=math.nan))
    _raises(ValueError, "duration", lambda: run_insertion(scenario, duration=math.inf))
    _raises(TypeError, "duration", lambda: run_insertion(scenario, duration="1"))
