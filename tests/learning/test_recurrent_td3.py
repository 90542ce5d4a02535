"""Recurrent TD3 (seed 002) on the core: windows from the core's sequence replay, memory that pays.

Ground truth (training): on :class:`CueGoalEnv` the goal side is visible only in
the first observation, so any memoryless policy succeeds with probability
at most 1/2 (analytic, see the env's docstring); the recurrent TD3 learns to
remember the cue. Over 100 evaluation episodes the feed-forward rate exceeds
0.75 with probability below 1e-6 under the analytic bound, so the test
cannot flake on that side; the recurrent side is seeded and deterministic.

The actor needs TD3's ``preactivation_penalty``: the best action here is the
Box edge, so without it the tanh saturates (pre-activation about −6.5 for
both cues after 800 steps, seed 0) before the critic has learned the cue,
its gradient vanishes and the actor stays on one side (success 0.52) while
the critic already ranks the cued side first. With ρ = 0.01 the
pre-activation stays near ±3 and success is 1.0 (seeds 0, 1 and 2, 800 steps).
"""

import numpy as np
import pytest
import torch

from precise_insert.learning.core import (
    LoopConfig,
    OffPolicyTrainer,
    evaluate_policy,
    seed_everything,
)
from precise_insert.learning.recurrent_td3 import (
    NominalPolicy,
    RecurrentTD3,
    RecurrentTD3Config,
    pack_window,
)
from precise_insert.learning.replay import ReplayBuffer
from precise_insert.testing import CueGoalEnv

TINY = dict(window=4, input_fc=(32,), lstm=16, output_fc=(32,), hidden=(32, 32),
            exploration_noise=0.5, gamma=0.5, policy_delay=1, preactivation_penalty=0.01)


def _cue_env():
    return CueGoalEnv(step_size=1.0, max_episode_steps=4)


def _train(recurrent: bool, steps: int, seed: int = 0):
    seeds = seed_everything(seed)
    learner = RecurrentTD3(2, np.array([-1.0]), np.array([1.0]),
                           RecurrentTD3Config(recurrent=recurrent, **TINY))
    buf = ReplayBuffer(10_000, (2,), (1,), rng=seeds.buffer_rng)
    loop = LoopConfig(learning_starts=100, random_steps=100, batch_size=32)
    trainer = OffPolicyTrainer(_cue_env(), learner, buf, loop, seeds=seeds)
    trainer.learn(steps)
    return learner, loop, trainer


def _success(learner, loop, episodes=100):
    ev = evaluate_policy(_cue_env(), learner, episodes=episodes, seed=7, config=loop)
    return float(np.mean([row["return"] > 0 for row in ev["episodes"]]))  # +10 only on success


def test_updates_read_sequence_windows_and_losses_stay_finite():
    torch.set_num_threads(1)
    learner, loop, trainer = _train(True, 150)
    assert learner.seq_len == 4 and trainer.counters.updates == 51  # steps 100..150
    batch = trainer.buffer.sample(8, seq_len=4)
    result = learner.update(batch)
    assert all(np.isfinite(v) for v in result.losses.values()), result.losses
    with pytest.raises(ValueError, match="sequence windows"):
        learner.update(trainer.buffer.sample(8))
    a = learner.act(np.array([[0.0, 1.0], [0.0, 0.0]], np.float32), explore=True, step=0,
                    rng=np.random.default_rng(0))
    assert a.shape == (1,) and -1.0 <= a[0] <= 1.0


def test_the_packed_mask_hides_padding():
    learner = RecurrentTD3(2, np.array([-1.0]), np.array([1.0]),
                           RecurrentTD3Config(**{**TINY, "window": 3}))
    obs = torch.tensor([[[5.0, 5.0], [0.0, 1.0], [0.5, 0.0]]])
    other = obs.clone()
    other[0, 0] = torch.tensor([-7.0, 3.0])  # only the padded step differs
    mask = torch.tensor([[False, True, True]])
    with torch.no_grad():
        assert torch.equal(learner.actor(pack_window(obs, mask)),
                           learner.actor(pack_window(other, mask)))


def test_nominal_policy_returns_the_appended_base_action():
    policy = NominalPolicy(3)
    obs = np.array([9.0, 8.0, 0.1, -0.2, 0.3], np.float32)
    assert np.array_equal(policy.act(obs, explore=True, step=0, rng=None), obs[-3:])
    with pytest.raises(ValueError, match="action_dim"):
        NominalPolicy(0)


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="window"):
        RecurrentTD3Config(window=0)
    with pytest.raises(ValueError, match="layer widths"):
        RecurrentTD3Config(lstm=0)
    with pytest.raises(TypeError, match="RecurrentTD3Config"):
        RecurrentTD3(2, np.array([-1.0]), np.array([1.0]), object())


@pytest.mark.training
def test_recurrent_td3_remembers_the_cue_where_feed_forward_cannot():
    torch.set_num_threads(1)
    recurrent = _success(*_train(True, 800)[:2])
    feed_forward = _success(*_train(False, 800)[:2])
    assert recurrent >= 0.9, f"recurrent TD3 succeeded in {recurrent:.2f} of episodes"
    assert feed_forward <= 0.75, f"feed-forward TD3 succeeded in {feed_forward:.2f} (bound 1/2)"


def test_replay_windows_take_the_short_check_and_anything_else_the_full_one():
    from precise_insert.learning.recurrent_td3 import Windows

    rng = np.random.default_rng(0)
    buf = ReplayBuffer(200, (2,), (1,), rng=np.random.default_rng(1))
    step = np.arange(200) % 7
    buf.add_batch(rng.normal(size=(200, 2)).astype(np.float32),
                  rng.uniform(-1, 1, (200, 1)).astype(np.float32), rng.normal(size=200),
                  rng.normal(size=(200, 2)).astype(np.float32), step == 6, np.zeros(200, bool),
                  episode_id=np.arange(200) // 7, step_in_episode=step)
    s = buf.sample(32, seq_len=5).sequences
    assert bool((s.length < 5).any()) and bool((s.length == 5).any())
    for obs, mask, length in ((s.obs, s.mask, s.length), (s.next_obs, s.next_mask, s.next_length)):
        fast, full = Windows.of_replay(obs, mask, length), Windows.of(obs, mask)
        assert torch.equal(fast.obs, full.obs) and torch.equal(fast.lengths, full.lengths)
    # a right-aligned window (acting layout) is not the replay's: the full check aligns it
    right = torch.zeros(1, 3, 2)
    right[0, 1:] = torch.tensor([[1.0, 2.0], [3.0, 4.0]])
    w = Windows.of_replay(right, torch.tensor([[0.0, 1.0, 1.0]]), torch.tensor([2]))
    assert torch.equal(w.obs[0, :2], right[0, 1:]) and w.lengths.tolist() == [2]
    with pytest.raises(ValueError, match="contiguous"):
        Windows.of_replay(right, torch.tensor([[1.0, 0.0, 1.0]]), torch.tensor([2]))
    bad = s.obs.clone()
    bad[0, -1, 0] = float("inf")  # on padding or not: the short check refuses it
    if int(s.length[0]) < 5:
        w = Windows.of_replay(bad, s.mask, s.length)  # padding: the full check zeroes it
        assert bool(torch.isfinite(w.obs).all())
    else:
        with pytest.raises(ValueError, match="NaN or inf"):
            Windows.of_replay(bad, s.mask, s.length)
