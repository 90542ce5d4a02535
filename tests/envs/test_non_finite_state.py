"""A plant state that turns NaN without any system raising ends the episode as a
``simulator_failure`` truncation with a reason; the observation stays finite."""

import numpy as np

from precise_insert.configs.envs import DiscreteEnvConfig
from precise_insert.envs.discrete import DiscreteInsertionEnv


class _CorruptingSimulator:
    """Delegates to the real Simulator, then writes NaN into the plant velocities."""

    def __init__(self, sim):
        self._real, self._sim = sim.simulator, sim

    def AdvanceTo(self, t):  # noqa: N802 (Drake's name)
        self._real.AdvanceTo(t)
        plant = self._sim.handles.plant
        plant_ctx = plant.GetMyMutableContextFromRoot(self._real.get_mutable_context())
        state = plant_ctx.get_mutable_discrete_state_vector()
        state.SetAtIndex(state.size() - 1, np.nan)  # bypasses Drake's own finiteness check

    def __getattr__(self, name):
        return getattr(self._real, name)


def test_nan_plant_state_is_a_simulator_failure_truncation():
    env = DiscreteInsertionEnv(DiscreteEnvConfig(max_episode_steps=5))
    obs0, _ = env.reset(seed=0)
    sim = env.sim
    real = sim.simulator
    sim.simulator = _CorruptingSimulator(sim)
    try:
        obs, reward, terminated, truncated, info = env.step(0)
    finally:
        sim.simulator = real
    assert truncated and not terminated, f"a NaN state must truncate: {info}"
    assert info["truncation_reason"] == "simulator_failure", info
    assert "non-finite plant state" in info["error"], info["error"]
    assert np.isfinite(obs).all() and np.array_equal(obs, obs0), "the last finite obs is kept"
    assert np.isfinite(reward), f"reward {reward} is not finite"
