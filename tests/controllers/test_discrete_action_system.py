"""DiscreteActionSystem: seed 000's action table and K = e^r as a stage command LeafSystem."""

import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from precise_insert.configs.controllers import DiscreteActionConfig
from precise_insert.controllers.discrete_actions import (
    DiscreteActionSystem,
    add_discrete_action_system,
)
from precise_insert.scenarios import make_scenario
from precise_insert.station import add_insertion_station

D = math.radians(0.2)
# Seed 000 §IV-C, [x, y, z, θx, θy] with d = 3 µm, d_z = 70 µm, θ = 0.2°, as 6-vectors.
TABLE = {
    0: [0.0, 0.0, -70e-6, 0.0, 0.0, 0.0],
    1: [3e-6, 0.0, -70e-6, -D, 0.0, 0.0],
    2: [-3e-6, 0.0, -70e-6, D, 0.0, 0.0],
    3: [0.0, 3e-6, -70e-6, 0.0, -D, 0.0],
    4: [0.0, -3e-6, -70e-6, 0.0, D, 0.0],
}
Q0 = np.array([1e-3, -2e-3, 5e-3, 0.01, -0.02, 0.03])


def _step(system, ctx, action, reward=None):
    system.GetInputPort("action_commanded").FixValue(ctx, np.atleast_1d(action).astype(float))
    if reward is not None:
        system.GetInputPort("reward_measured").FixValue(ctx, [reward])
    ctx.SetDiscreteState(system.EvalUniquePeriodicDiscreteUpdate(ctx))
    return system.GetOutputPort("stage_position_commanded").Eval(ctx).copy()


def test_index_input_accumulates_the_table():
    system = DiscreteActionSystem(config=DiscreteActionConfig(), period=0.01, q0=Q0)
    ctx = system.CreateDefaultContext()
    assert np.allclose(system.GetOutputPort("stage_position_commanded").Eval(ctx), Q0)
    expected = Q0.copy()
    for action in (0, 1, 2, 3, 4, 4, 1):
        expected += TABLE[action]
        q = _step(system, ctx, action)
        assert np.allclose(q, expected, rtol=0, atol=1e-15), f"after action {action}: {q}"


def test_one_hot_input_with_k_equals_e_to_the_r():
    cfg = DiscreteActionConfig(modulate=True, k_min=0.05, k_max=3.0)
    system = DiscreteActionSystem(config=cfg, period=0.01, q0=np.zeros(6), one_hot=True)
    ctx = system.CreateDefaultContext()
    q = _step(system, ctx, np.eye(5)[3], reward=0.5)
    want = np.array(TABLE[3])
    want[2] *= math.exp(0.5)
    assert np.allclose(q, want, atol=1e-15), f"K = e^0.5 step {q}, want {want}"
    z = q[2]
    q = _step(system, ctx, np.eye(5)[0], reward=-100.0)  # e^r below k_min: K = 0.05
    assert math.isclose(q[2] - z, -70e-6 * 0.05, rel_tol=1e-12), f"K clamp: dz {q[2] - z}"
    z = q[2]
    q = _step(system, ctx, np.eye(5)[0], reward=10.0)  # e^r above k_max: K = 3
    assert math.isclose(q[2] - z, -70e-6 * 3.0, rel_tol=1e-12), f"K clamp: dz {q[2] - z}"


def test_without_modulation_the_reward_is_ignored():
    system = DiscreteActionSystem(config=DiscreteActionConfig(), period=0.01, q0=np.zeros(6))
    ctx = system.CreateDefaultContext()
    q = _step(system, ctx, 0, reward=2.0)
    assert np.allclose(q, TABLE[0], atol=1e-15), f"unmodulated step scaled by the reward: {q}"


def test_one_action_per_period_in_a_simulator():
    builder = DiagramBuilder()
    system = add_discrete_action_system(
        builder=builder, config=DiscreteActionConfig(), period=0.01, q0=Q0
    )
    src = builder.AddSystem(ConstantVectorSource([2.0]))
    builder.Connect(src.get_output_port(), system.GetInputPort("action_commanded"))
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.0499)  # updates at 0.01, 0.02, 0.03, 0.04
    q = system.GetOutputPort("stage_position_commanded").Eval(
        system.GetMyContextFromRoot(sim.get_context())
    )
    assert np.allclose(q, Q0 + 4 * np.array(TABLE[2]), atol=1e-15), f"4 actions expected, {q}"


def test_drives_the_micro_stage():
    scenario = make_scenario("micro_peg")
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=scenario)
    system = add_discrete_action_system(
        builder=builder, config=scenario.controller.discrete, period=0.05, q0=station.q0
    )
    src = builder.AddSystem(ConstantVectorSource([1.0]))
    builder.Connect(src.get_output_port(), system.GetInputPort("action_commanded"))
    builder.Connect(
        system.GetOutputPort("stage_position_commanded"),
        station.ports["stage_position_commanded"],
    )
    sim = Simulator(builder.Build())
    sim.AdvanceTo(0.149)  # actions at 0.05 and 0.10, then 49 ms to settle
    pc = station.plant.GetMyContextFromRoot(sim.get_context())
    q = station.plant.GetPositions(pc, station.robot_instance)
    moved = q - station.q0
    want = 2 * np.array(TABLE[1])
    assert np.allclose(moved[:3], want[:3], atol=2e-6), f"stage moved {moved[:3]} m, want {want}"
    assert np.allclose(moved[3:], want[3:], atol=1e-4), f"stage turned {moved[3:]} rad"


@pytest.mark.parametrize(
    "one_hot, value",
    [(False, 5.0), (False, -1.0), (False, 1.5), (False, math.nan), (True, [1, 1, 0, 0, 0])],
)
def test_bad_action_raises_naming_the_port(one_hot, value):
    system = DiscreteActionSystem(
        config=DiscreteActionConfig(), period=0.01, q0=np.zeros(6), one_hot=one_hot
    )
    ctx = system.CreateDefaultContext()
    with pytest.raises(ValueError, match="action_commanded"):
        _step(system, ctx, value)


def test_bad_construction():
    with pytest.raises(ValueError, match="period"):
        DiscreteActionSystem(config=DiscreteActionConfig(), period=0.0, q0=np.zeros(6))
    with pytest.raises(ValueError, match="q0"):
        DiscreteActionSystem(config=DiscreteActionConfig(), period=0.01, q0=np.zeros(5))
    with pytest.raises(ValueError, match="d_z"):
        DiscreteActionSystem(config=DiscreteActionConfig(d_z=-1.0), period=0.01, q0=np.zeros(6))
