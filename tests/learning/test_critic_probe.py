"""The mean-Q probe of seed 004 Fig. 6: the newest transitions, the first critic, no draws."""

import numpy as np
import pytest
import torch

from precise_insert.learning.critic_probe import mean_q, newest_slots
from precise_insert.learning.replay import ReplayBuffer
from precise_insert.learning.td3 import DDPG, DDPGConfig


def _filled(capacity: int, n: int) -> ReplayBuffer:
    buf = ReplayBuffer(capacity, (3,), (2,), rng=np.random.default_rng(0))
    for i in range(n):
        obs = np.full(3, float(i), np.float32)
        buf.add(obs, np.full(2, 0.01 * i, np.float32), -1.0, obs, False, False,
                episode_id=0, step_in_episode=i)
    return buf


def test_newest_slots_follow_the_ring_after_wraparound():
    buf = _filled(5, 7)  # transitions 0..6 into 5 slots: slots hold 5, 6, 2, 3, 4
    slots = newest_slots(buf, 3)
    assert buf.data["obs"][slots, 0].tolist() == [6.0, 5.0, 4.0], "newest first"
    assert newest_slots(buf, 100).size == 5, "never more than the memory holds"
    with pytest.raises(ValueError, match="count"):
        newest_slots(buf, 0)


def test_mean_q_is_the_first_critics_mean_over_the_newest_and_draws_nothing():
    torch.manual_seed(0)
    learner = DDPG(3, -np.ones(2), np.ones(2), DDPGConfig())
    buf = _filled(50, 30)
    slots = newest_slots(buf, 10)
    with torch.no_grad():
        expected = learner.critics[0](torch.as_tensor(buf.data["obs"][slots]),
                                      torch.as_tensor(buf.data["action"][slots])).mean().item()
    state = torch.get_rng_state()
    assert mean_q(learner, buf, count=10) == pytest.approx(expected, rel=1e-6)
    assert torch.equal(state, torch.get_rng_state()), "the probe must not draw from torch's RNG"
    assert np.isnan(mean_q(learner, _filled(5, 0))), "empty memory: NaN, not 0"
    with pytest.raises(TypeError, match="critics"):
        mean_q(object(), buf)
