"""add_learned_controller is the env's own wiring: an env episode replayed through it, bitwise.

No learner here (tests/learning/test_policy_system.py covers trained runs):
a :class:`ReplayPolicy` outputs the env's recorded actions (SI units) at the
env's policy instants, in the policy system's place, and a plain Drake
Simulator on the station + :func:`add_learned_controller` diagram must give
the plant state (q, v) of the env after every step, bitwise. The cases hold
seed 002's start_above_goal (the reset order of issue 30, with the F/T
sensor's episode seed drawn after the goal), the GMR base and the discrete
env's modulated steps.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem

from precise_insert.configs.envs import DiscreteEnvConfig, InsertionEnvConfig
from precise_insert.envs.learned_controller import (
    ActionSource,
    PolicyClock,
    add_learned_controller,
)
from precise_insert.station import add_insertion_station

SENSED = "estimation.wrench_source=sensed"
NEAR = ["robot.standoff=5e-5", "insertion_depth=3e-4"]


class ReplayPolicy(LeafSystem):
    """Outputs ``actions[k]`` from policy instant k on (a policy system's ports and clock)."""

    def __init__(self, actions, period: float) -> None:
        super().__init__()
        self._actions = np.asarray(actions, dtype=float)
        self.policy_period = period
        self._a = self.DeclareDiscreteState(BasicVector(np.zeros(self._actions.shape[1])))
        self.clock = PolicyClock(self, period, self._act)
        self.DeclareStateOutputPort("action_commanded", self._a)

    def _act(self, context, state, k: int) -> None:
        state.get_mutable_discrete_state(self._a).SetFromVector(
            self._actions[min(k, len(self._actions) - 1)])


def _s002_config(**more):
    from precise_insert.experiments.s002 import PAPER_TASK, paper_env_config

    return paper_env_config([*PAPER_TASK, SENSED], env={"max_episode_steps": 6, **more})


def _gmr():
    """tests/envs/test_base_policies.py's GMR: a = [0, 0, −20 µm] + diag(−g, −g, g)·f."""
    from precise_insert.policies.gmr import GmrPolicy

    B = np.diag([-1e-5, -1e-5, 1e-5])
    cov = np.block([[B @ B.T + 1e-14 * np.eye(3), B], [B.T, np.eye(3)]])
    return GmrPolicy.from_mixture(weights=[1.0], means=[[0.0, 0.0, -20e-6, 0.0, 0.0, 0.0]],
                                  covariances=[cov], dim_a=3)


CASES = {
    "s002_start_above_goal_sensed": lambda: (_s002_config(), None),
    "gmr_pin_header_sensed": lambda: (InsertionEnvConfig(
        base_policy="gmr", max_episode_steps=8, scenario_overrides=[SENSED, *NEAR]), _gmr()),
    "discrete_micro_peg_modulated": lambda: (DiscreteEnvConfig(
        max_episode_steps=6, scenario_overrides=NEAR), None),
}


def _env_episode(config, gmr, seed):
    from precise_insert.envs import make_env

    kwargs = {"gmr_policy": gmr} if gmr is not None else {}
    env = make_env("precise_insert/Insertion-v0" if isinstance(config, InsertionEnvConfig)
                   else "precise_insert/DiscreteInsertion-v0", config, **kwargs)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    sim = env.sim
    plant = sim.handles.plant

    def state():
        return plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(sim.context))

    states, times, actions = [state()], [], []
    while True:
        if isinstance(config, InsertionEnvConfig):
            a = rng.uniform(-1.0, 1.0, env.action_space.shape)
            actions.append(a * env.base_policy.limit)
        else:
            a = int(rng.integers(5))
            actions.append([float(a)])
        _, _, te, tr, _ = env.step(a)
        states.append(state())
        times.append(sim.time)
        if te or tr:
            break
    return env, np.array(states), times, actions


@pytest.mark.parametrize("name", sorted(CASES))
def test_replayed_env_actions_give_the_env_trajectory_bitwise(name):
    config, gmr = CASES[name]()
    env, env_states, times, actions = _env_episode(config, gmr, seed=5)
    policy = ReplayPolicy(actions, env.policy_period)
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=env.scenario)
    learned = add_learned_controller(builder=builder, station=station, policy_system=policy,
                                     scenario=env.scenario, env_config=env.config,
                                     gmr_policy=gmr)
    simulator = Simulator(builder.Build())
    start = learned.start_episode(simulator, seed=5)
    plant = station.plant
    states = [plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(
        simulator.get_context()))]
    for t in times:
        simulator.AdvanceTo(t)
        states.append(plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(
            simulator.get_context())))
    states = np.array(states)
    moved = np.abs(env_states[-1] - env_states[0]).max()
    assert len(times) >= 3 and moved > 1e-6, f"{name}: vacuous episode ({len(times)}, {moved})"
    diff = np.abs(states - env_states).max(axis=1)
    assert not np.any(diff), (f"{name}: the diagram left the env's trajectory from step "
                              f"{np.flatnonzero(diff)[0]} (max |Δ| per step {diff.tolist()})")
    if isinstance(config, InsertionEnvConfig) and config.start_above_goal > 0:
        # the start is the goal-first one: E straight above the assumed goal, 10 cm up
        X_WH = station.X_WH
        p_HGc = X_WH.inverse() @ start["goal_assumed"]
        env.reset(seed=5)
        p_HE = env.sim.X_HE().translation()
        assert np.allclose(p_HE[:2], p_HGc[:2], atol=1e-6), (p_HE, p_HGc)
        assert p_HE[2] == pytest.approx(p_HGc[2] + config.start_above_goal, abs=1e-6)
    env.close()


def test_the_env_diagram_is_the_learned_controller_diagram_but_for_the_action_source():
    """One wiring: the env's systems are add_learned_controller's, with an ActionSource where
    the diagram has the policy."""
    from precise_insert.envs.insertion import InsertionEnv

    env = InsertionEnv(InsertionEnvConfig(base_policy="hybrid", max_episode_steps=2))
    policy = ReplayPolicy([[0.0, 0.0]], env.policy_period)
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=env.scenario)
    add_learned_controller(builder=builder, station=station, policy_system=policy,
                           scenario=env.scenario, env_config=env.config)
    learned = sorted(type(s).__name__ for s in builder.GetSystems())
    in_env = sorted(type(s).__name__ for s in env.sim.diagram.GetSystems())
    assert "ActionSource" in in_env and "ReplayPolicy" in learned
    learned[learned.index("ReplayPolicy")] = "ActionSource"
    assert sorted(learned) == in_env, f"env {in_env} != learned {sorted(learned)}"
    assert list(env.sim.inputs) == ["action_requested"], list(env.sim.inputs)


def test_action_source_latches_at_the_policy_instant():
    """The requested action reaches action_commanded only at the first step at/after t_k
    (here, alone in a Simulator, steps end where AdvanceTo stops, as the env's do at t_k)."""
    period = 0.01
    source = ActionSource(size=2, period=period)
    simulator = Simulator(source)
    ctx = simulator.get_mutable_context()
    port = source.get_input_port(0)
    port.FixValue(ctx, [1.0, 2.0])
    simulator.Initialize()
    out = source.get_output_port(0)
    assert np.array_equal(out.Eval(ctx), [0.0, 0.0]), "latched before the first step"
    simulator.AdvanceTo(period / 2)
    assert np.array_equal(out.Eval(ctx), [1.0, 2.0]), "step 0 did not latch the action"
    port.FixValue(ctx, [3.0, 4.0])
    simulator.AdvanceTo(period * 0.9)
    assert np.array_equal(out.Eval(ctx), [1.0, 2.0]), "changed inside the policy period"
    simulator.AdvanceTo(period)
    assert np.array_equal(out.Eval(ctx), [1.0, 2.0]), "changed before the step at t_1"
    simulator.AdvanceTo(period * 1.5)
    assert np.array_equal(out.Eval(ctx), [3.0, 4.0]), "step 1 did not latch the new action"


def test_a_modulated_discrete_policy_with_another_reward_is_refused():
    policy = ReplayPolicy([[0.0]], 0.1)
    config = DiscreteEnvConfig(reward="pose")
    from precise_insert.envs import load_env_scenario

    scenario = load_env_scenario(config.scenario, [])
    builder = DiagramBuilder()
    station = add_insertion_station(builder=builder, scenario=scenario)
    with pytest.raises(ValueError, match="env_config.reward ''"):
        add_learned_controller(builder=builder, station=station, policy_system=policy,
                               scenario=scenario, env_config=config)
