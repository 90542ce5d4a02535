"""Rows of ``bench learners`` for the seed-002/004 learners.

* Recurrent TD3 (seed 002 nets: 200, 100, LSTM 40, 200, 100) at window
  w = 20, batch 64, updates/s including sampling the windows from the
  core's flat replay; the peer is the feed-forward TD3 with the same fully
  connected widths on the same replay and batch (ratio = recurrent / FF),
  interleaved in one process like the other rows.
* Qgraph bound share: :func:`~precise_insert.benchmarks.qgraph_timing.measure_qgraph_cost`
  (bound look-up of a batch of 64 next to seed 004's DDPG update, 300-transition
  memory over a graph of 10 000 transitions).
"""

from __future__ import annotations

import numpy as np


def recurrent_td3_row(args, seed: int, interleave) -> dict:
    """Updates/s of recurrent TD3 (w = 20, batch 64) vs feed-forward TD3."""
    from precise_insert.learning.core import seed_everything
    from precise_insert.learning.recurrent_td3 import RecurrentTD3, RecurrentTD3Config
    from precise_insert.learning.replay import ReplayBuffer

    seeds = seed_everything(seed)
    rng = np.random.default_rng(seed)
    n, obs_dim, a_dim, ep_len = 20_000, 12, 3, 100
    buf = ReplayBuffer(n, (obs_dim,), (a_dim,), rng=seeds.buffer_rng)
    step = np.arange(n) % ep_len
    buf.add_batch(rng.normal(size=(n, obs_dim)).astype(np.float32),
                  rng.uniform(-1, 1, (n, a_dim)).astype(np.float32), -np.ones(n),
                  rng.normal(size=(n, obs_dim)).astype(np.float32), np.zeros(n, bool),
                  step == ep_len - 1, episode_id=np.arange(n) // ep_len, step_in_episode=step)
    low, high = -np.ones(a_dim), np.ones(a_dim)
    rec = RecurrentTD3(obs_dim, low, high, RecurrentTD3Config())
    ff = RecurrentTD3(obs_dim, low, high, RecurrentTD3Config(recurrent=False))

    def run(learner):
        def go(count):
            for _ in range(count):
                learner.update(buf.sample(64, gamma=learner.gamma, seq_len=learner.seq_len))
        return go

    count = max(1, args.updates // 4)  # an LSTM step costs several MLP steps
    ups = interleave({"ours": run(rec), "peer": run(ff)}, args.rounds, count)
    return {"learner": "td3-recurrent (w=20)", "peer": "feed-forward TD3, same FC widths",
            "batch": 64, "updates_per_s": ups["ours"], "peer_updates_per_s": ups["peer"],
            "ratio": ups["ours"] / ups["peer"]}


def qgraph_row(args, seed: int) -> dict:
    """The Qgraph cost row (microseconds and the bound share of a DDPG update)."""
    from precise_insert.benchmarks.qgraph_timing import measure_qgraph_cost

    return measure_qgraph_cost(seed=seed, repeats=max(50, args.updates))
