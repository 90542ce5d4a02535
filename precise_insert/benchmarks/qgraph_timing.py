"""Cost of the Qgraph: incremental updates and bound look-ups next to a DDPG update.

``python -m precise_insert.benchmarks.qgraph_timing`` prints one JSON object;
:func:`measure_qgraph_cost` is what ``bench learners`` can call for its
"Qgraph bound share" row. The reference update is seed 004's DDPG step
(actor and critic with two hidden layers of 100, 4-D state, 2-D action, Adam,
no target networks) on the same batch size, timed in the same process, so the
share is a ratio measured side by side.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from precise_insert.learning.qgraph import QGraph


def _median_seconds(fn: Callable[[], Any], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def build_episode_graph(
    n_transitions: int, rng: np.random.Generator, *, zero_actions: bool = True,
    max_episode_len: int = 1000, gamma: float = 0.99,
) -> tuple[QGraph, np.ndarray, dict[str, float]]:
    """Sparse-reward episodes (half reach the goal, half time out) into a QGraph.

    Returns the graph, the real transitions' edge ids (n_transitions,), and
    add_transition timings in seconds (``mean``, ``median``, ``p99``, ``max``;
    on a shared machine the max is mostly the OS preempting the process).
    """
    g = QGraph(gamma, (-1.0, 0.0), zero_action_reward=-1.0 if zero_actions else None)
    edges = np.empty(n_transitions, dtype=np.int64)
    times = np.empty(n_transitions)
    i, episode = 0, 0
    while i < n_transitions:
        length = int(rng.integers(20, max_episode_len + 1))
        success = bool(rng.random() < 0.5)
        for t in range(length):
            if i == n_transitions:
                break
            last = success and t == length - 1
            t0 = time.perf_counter()
            edges[i] = g.add_transition(episode, t, 0.0 if last else -1.0, last)
            times[i] = time.perf_counter() - t0
            i += 1
        episode += 1
    stats = {"mean": times.mean(), "median": np.median(times), "p99": np.quantile(times, 0.99),
             "max": times.max()}
    return g, edges, {k: float(v) for k, v in stats.items()}


def measure_qgraph_cost(
    n_transitions: int = 10_000, memory: int = 300, batch: int = 64, seed: int = 0,
    repeats: int = 500,
) -> dict[str, float]:
    """Per-update costs in microseconds and the bound share of a DDPG update.

    Batches are drawn (seeded) from the ``memory`` latest transitions, as from
    seed 004's 300-transition replay memory over a graph that kept them all.
    """
    import torch
    from torch import nn

    rng = np.random.default_rng(seed)
    graph, edges, add = build_episode_graph(n_transitions, rng)
    recent = edges[-memory:]
    ids = rng.choice(recent, size=batch)

    class Batch:
        extras = {"graph_edge": torch.as_tensor(ids)}

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        torch.manual_seed(seed)
        actor = nn.Sequential(nn.Linear(4, 100), nn.Tanh(), nn.Linear(100, 100), nn.Tanh(),
                              nn.Linear(100, 2), nn.Tanh())
        critic = nn.Sequential(nn.Linear(6, 100), nn.ReLU(), nn.Linear(100, 100), nn.ReLU(),
                               nn.Linear(100, 1))
        opt_a = torch.optim.Adam(actor.parameters(), 1e-3)
        opt_c = torch.optim.Adam(critic.parameters(), 1e-3)
        s, a, r = torch.randn(batch, 4), torch.rand(batch, 2) * 2 - 1, -torch.ones(batch, 1)
        s2 = torch.randn(batch, 4)

        def ddpg_update() -> None:
            with torch.no_grad():
                target = r + 0.99 * critic(torch.cat([s2, actor(s2)], 1))
            loss = ((critic(torch.cat([s, a], 1)) - target) ** 2).mean()
            opt_c.zero_grad()
            loss.backward()
            opt_c.step()
            pi_loss = -critic(torch.cat([s, actor(s)], 1)).mean()
            opt_a.zero_grad()
            pi_loss.backward()
            opt_a.step()

        hook = _median_seconds(lambda: graph.torch_bounds_hook(Batch()), repeats)
        update = _median_seconds(ddpg_update, repeats)
        bounds = _median_seconds(lambda: graph.bounds(ids), repeats)
    finally:
        torch.set_num_threads(threads)
    return {
        "transitions": n_transitions,
        "edges_with_zero_actions": graph.num_edges,
        "memory": memory,
        "batch": batch,
        **{f"add_transition_{k}_us": 1e6 * v for k, v in add.items()},
        "bounds_numpy_us": 1e6 * bounds,
        "bounds_torch_hook_us": 1e6 * hook,
        "ddpg_update_us": 1e6 * update,
        "bound_share_of_update": hook / (hook + update),
    }


if __name__ == "__main__":
    print(json.dumps(measure_qgraph_cost(), indent=1))
