"""QG-DDPG (seed 004) on the core: graph edges and zero actions in the replay, clipped TD targets.

Ground truth: :class:`ChainEnv` is deterministic with a known Q*
(:func:`chain_q_star`), so every stored transition's lower bound must lie at
or below Q* of its effective move, and the TD target must lie inside the
bounds of its edge.
"""

import json

import numpy as np
import pytest
import torch

from precise_insert.learning.core import LoopConfig, OffPolicyTrainer, seed_everything
from precise_insert.learning.qg_ddpg import QGDDPG, QGDDPGConfig
from precise_insert.learning.replay import ReplayBuffer
from precise_insert.learning.td3 import DDPGConfig
from precise_insert.testing import ChainEnv, chain_q_star

N, GAMMA = 4, 0.9


def _trained(steps=60, *, zero_actions=True, updates=True):
    seeds = seed_everything(3)
    env = ChainEnv(N, zero_actions=True, max_episode_steps=6, start_state=2)
    cfg = QGDDPGConfig(gamma=GAMMA, hidden=(16, 16), zero_actions=zero_actions)
    learner = QGDDPG(1, np.array([-1.0]), np.array([1.0]), cfg)
    buf = ReplayBuffer(1000, (1,), (1,), rng=seeds.buffer_rng, extras={"graph_edge": np.int64})
    loop = LoopConfig(random_steps=steps, learning_starts=16 if updates else 10**6,
                      batch_size=16)
    trainer = OffPolicyTrainer(env, learner, buf, loop, seeds=seeds,
                               radial_force=lambda obs, info: float("nan"))
    trainer.learn(steps)
    return trainer, learner, buf


@pytest.fixture(scope="module")
def stored():
    """A run without updates (storage only), shared by the storage tests."""
    return _trained(updates=False)


def _rows(buf):
    d, n = buf.data, len(buf)
    return {k: d[k][:n] for k in ("obs", "action", "reward", "next_obs", "terminated",
                                  "truncated", "episode_id", "graph_edge")}


def test_every_stored_state_gets_a_zero_action_row_and_the_time_out_end_one_more(stored):
    trainer, learner, buf = stored
    r = _rows(buf)
    real = r["episode_id"] >= 0
    za = ~real
    n_real = trainer.counters.steps
    n_trunc = int(r["truncated"][real].sum())
    assert real.sum() == n_real, (real.sum(), n_real)
    assert za.sum() == n_real + n_trunc, f"{za.sum()} zero-action rows, expected {n_real}+{n_trunc}"
    assert np.all(r["obs"][za] == r["next_obs"][za]) and np.all(r["action"][za] == 0.0)
    assert np.all(r["reward"][za] == -1.0) and not r["terminated"][za].any()
    edges = learner.graph.edge_arrays()
    e = r["graph_edge"]
    assert np.all(edges["zero_action"][e[za]]), "zero-action rows must carry self-loop edge ids"
    assert not edges["zero_action"][e[real]].any()
    assert np.allclose(edges["reward"][e], r["reward"]), "edge rewards differ from the rows'"


def test_lower_bounds_never_exceed_q_star_and_the_td_target_lies_inside_the_bounds():
    trainer, learner, buf = _trained()
    assert trainer.counters.updates > 0
    r = _rows(buf)
    lo, up = learner.graph.bounds(r["graph_edge"])
    k = np.rint(r["obs"][:, 0] * N).astype(int)
    k2 = np.rint(r["next_obs"][:, 0] * N).astype(int)
    q = chain_q_star(N, GAMMA)
    move = np.where(k2 < k, "toward", np.where(k2 == k, "stay", "away"))
    q_star = np.array([q[m][kk - 1] for m, kk in zip(move, k, strict=True)])
    assert np.all(lo <= q_star + 1e-9), f"lower bounds above Q*: {lo[lo > q_star + 1e-9]}"
    assert np.all(q_star <= up + 1e-9), "Q* above the a-priori upper bound"
    assert r["terminated"].any(), "the test needs an episode that reached the goal"
    goal_rows = r["terminated"]
    assert np.all(lo[goal_rows] == 0.0) and np.all(up[goal_rows] == 0.0)
    batch = buf.sample(64, gamma=GAMMA)
    y = learner.td_target(batch)
    b_lo, b_up = learner.graph.bounds(batch.extras["graph_edge"].numpy())
    assert y.shape == (64,)
    assert torch.all(y >= torch.as_tensor(b_lo, dtype=torch.float32) - 1e-6)
    assert torch.all(y <= torch.as_tensor(b_up, dtype=torch.float32) + 1e-6)


def test_checkpoint_state_rebuilds_the_same_graph(stored):
    _, learner, _ = stored
    state = json.loads(json.dumps(learner.extra_state()))
    fresh = QGDDPG(1, np.array([-1.0]), np.array([1.0]), learner.cfg)
    fresh.load_extra_state(state)
    ids = np.arange(learner.graph.num_edges)
    for a, b in zip(learner.graph.bounds(ids), fresh.graph.bounds(ids), strict=True):
        assert np.array_equal(a, b)
    assert fresh.td_target_bounds.__self__ is fresh.graph


def test_ddpg_configuration_and_bad_settings():
    cfg = DDPGConfig()
    assert (cfg.twin, cfg.policy_delay, cfg.target_noise, cfg.hidden, cfg.tau) == (
        False, 1, 0.0, (100, 100), 1.0)
    with pytest.raises(ValueError, match="ddpg fixes"):
        DDPGConfig(twin=True)
    with pytest.raises(ValueError, match="ddpg fixes"):
        QGDDPGConfig(twin=True)
    with pytest.raises(ValueError, match="stay_reward"):
        QGDDPGConfig(stay_reward=1.0)
    with pytest.raises(ValueError, match="zero action"):
        QGDDPG(1, np.array([0.5]), np.array([1.0]))


def test_dense_rewards_give_each_state_the_reward_that_reached_it_as_its_stay_reward():
    cfg = QGDDPGConfig(gamma=GAMMA, hidden=(8,), dense=True)
    learner = QGDDPG(1, np.array([-1.0]), np.array([1.0]), cfg)
    buf = ReplayBuffer(100, (1,), (1,), rng=np.random.default_rng(0),
                       extras={"graph_edge": np.int64})
    rewards = [-0.8, -0.5, -0.3]
    for t, r in enumerate(rewards):
        learner.store(buf, np.array([t], np.float32), np.array([0.5], np.float32), r,
                      np.array([t + 1], np.float32), False, t == 2, episode_id=0,
                      step_in_episode=t)
    rows = _rows(buf)
    za = rows["episode_id"] < 0
    # no row for the first state (unknown stay reward); states 1, 2 and the time-out end 3
    assert np.array_equal(rows["obs"][za, 0], [1.0, 2.0, 3.0]), rows["obs"][za]
    assert np.allclose(rows["reward"][za], rewards), rows["reward"][za]
    # staying forever at the time-out end is worth ρ/(1−γ): the lower bound of the last edge
    lo, _ = learner.graph.bounds(rows["graph_edge"][~za])
    assert np.isclose(lo[-1], -0.3 + GAMMA * (-0.3 / (1 - GAMMA)))
