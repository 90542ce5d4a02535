"""One action rule for the continuous envs: outside the [-1, 1] box is an error."""

import numpy as np
import pytest

from precise_insert.envs.episode import ACTION_TOLERANCE, check_action


def test_in_range_actions_pass_unchanged_and_float_rounding_lands_on_the_box():
    a = np.array([-1.0, 0.25, 1.0])
    assert np.array_equal(check_action(a, 3), a)
    edge = check_action(np.array([1.0 + ACTION_TOLERANCE / 2, -1.0 - ACTION_TOLERANCE / 2]), 2)
    assert np.array_equal(edge, [1.0, -1.0]), f"rounding slack not set onto the box: {edge}"


@pytest.mark.parametrize("bad", [np.full(3, 5.0), np.array([0.0, 1.001, 0.0]), [-2.0, 0, 0]])
def test_out_of_range_actions_are_rejected_quoting_them(bad):
    with pytest.raises(ValueError, match=r"action must lie in the action space \[-1, 1\]"):
        check_action(bad, 3)


def test_insertion_env_rejects_an_out_of_range_action_without_stepping():
    from precise_insert.configs.envs import InsertionEnvConfig
    from precise_insert.envs import make_env

    env = make_env("precise_insert/Insertion-v0", InsertionEnvConfig(max_episode_steps=5))
    env.reset(seed=0)
    t0 = env.unwrapped.sim.simulator.get_context().get_time()
    with pytest.raises(ValueError, match="action must lie in the action space"):
        env.step(np.full(3, 5.0))
    t1 = env.unwrapped.sim.simulator.get_context().get_time()
    assert t1 == t0, f"a rejected action advanced the simulation from {t0} s to {t1} s"
