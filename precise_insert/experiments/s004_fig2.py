"""Seed 004 Fig. 2: a DDPG critic on a 100-state chain, without and with zero actions and QG bounds.

The data (:func:`~precise_insert.testing.fig2_transitions`): the
chain transitions k → k − 1 (reward −1, 0 into the terminal state 0), plus a
zero-action self-loop (reward −1) at every state for "ZA". The replay is
filled once; the core's DDPG (:func:`~precise_insert.learning.qg_ddpg.seed004_ddpg_config`:
one critic with two hidden layers of 100, Adam 1e-3, no target network)
trains its critic with the actor frozen at the trivial chain policy a = −1
(:class:`ConstantActor`). Conditions: "chain", "ZA", "ZA+QG" (the TD target
clipped to the QGraph bounds through TD3's ``td_target_bounds`` hook).

Measured (:func:`measure`): after a warm-up, every ``snapshot_every``
updates the critic's Q(k, −1), k = 1..n, over several seeds; per state the
spread (std over snapshots and seeds), the bias against
Q*(k) = −(1 − γ^(k−1))/(1 − γ), and the share of predictions outside the
graph's bounds [LB, UB] of the chain edge. :func:`figure` draws them.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from precise_insert.learning.core import update_targets
from precise_insert.learning.qg_ddpg import seed004_ddpg_config
from precise_insert.learning.qgraph import QGraph
from precise_insert.learning.replay import ReplayBuffer
from precise_insert.learning.td3 import TD3
from precise_insert.testing import chain_q_star, fig2_transitions

__all__ = ["CONDITIONS", "ConstantActor", "figure", "measure", "run_condition"]

CONDITIONS = ("chain", "ZA", "ZA+QG")


class ConstantActor(nn.Module):
    """A frozen policy: the same action (in [−1, 1]) for every observation, (B, D) → (B, A)."""

    def __init__(self, action: np.ndarray) -> None:
        super().__init__()
        a = torch.as_tensor(np.asarray(action, np.float32).reshape(-1))
        if not bool(((a >= -1) & (a <= 1)).all()):
            raise ValueError(f"action must lie in [-1, 1], got {action!r}")
        self.action = nn.Parameter(a, requires_grad=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.action.expand(obs.shape[0], -1)


def _graph_and_replay(condition: str, n: int, gamma: float, seed: int):
    zero = condition != "chain"
    d = fig2_transitions(n, zero_actions=zero)
    g = QGraph(gamma, (-1.0, 0.0), zero_action_reward=-1.0 if zero else None)
    chain_edge = np.empty(n, np.int64)  # edge of k -> k-1 at index k-1
    for k in range(n, 0, -1):
        chain_edge[k - 1] = g.add_edge(k, k - 1, 0.0 if k == 1 else -1.0, k == 1)
    m = len(d["state"])
    rb = ReplayBuffer(m, (1,), (1,), rng=np.random.default_rng(seed),
                      extras={"graph_edge": np.int64})
    for i in range(m):
        k, k2 = int(d["state"][i]), int(d["next_state"][i])
        edge = chain_edge[k - 1] if k2 == k - 1 else g.zero_action_edge(k)
        rb.add(d["obs"][i], d["action"][i], float(d["reward"][i]), d["next_obs"][i],
               bool(d["terminated"][i]), False, episode_id=i, step_in_episode=0,
               extras={"graph_edge": np.int64(edge)})
    return g, rb, chain_edge


def run_condition(
    condition: str, seed: int, *, updates: int = 6000, n_states: int = 100, gamma: float = 0.99,
    batch_size: int = 64, snapshot_every: int = 100, warmup: float = 0.25,
) -> dict:
    """Train one critic; return its Q snapshots and the chain edges' bounds.

    Returns:
        ``snapshots`` (S, n) Q(k, −1) for k = 1..n, ``lower``, ``upper`` (n,)
        the bounds of the chain edges, ``q_star`` (n,).
    """
    if condition not in CONDITIONS:
        raise ValueError(f"condition must be one of {CONDITIONS}, got {condition!r}")
    g, rb, chain_edge = _graph_and_replay(condition, n_states, gamma, seed)
    torch.manual_seed(seed)
    cfg = seed004_ddpg_config(gamma=gamma, exploration_noise=0.0)
    hook = g.torch_bounds_hook if condition == "ZA+QG" else None
    learner = TD3(1, np.array([-1.0]), np.array([1.0]), cfg, actor=ConstantActor([-1.0]),
                  td_target_bounds=hook)
    obs = torch.arange(1, n_states + 1, dtype=torch.float32)[:, None] / n_states
    act = -torch.ones(n_states, 1)
    snaps, start = [], int(warmup * updates)
    for u in range(updates):
        if u >= start and u % snapshot_every == 0:
            with torch.no_grad():
                snaps.append(learner.critics[0](obs, act).numpy().copy())
        result = learner.update(rb.sample(batch_size, gamma=gamma))
        if result.update_targets:
            update_targets(learner.target_pairs(), learner.target, u + 1)
    lower, upper = g.bounds(chain_edge)
    return {"snapshots": np.array(snaps), "lower": lower, "upper": upper,
            "q_star": chain_q_star(n_states, gamma)["toward"]}


def measure(*, seeds=(0, 1, 2), tol: float = 1e-3, **kwargs) -> dict:
    """Per condition: spread, bias and shares outside the bounds (see the module docstring).

    Returns:
        condition → dict with ``spread`` (n,) std of Q(k, −1) over snapshots
        and seeds, ``bias`` (n,) mean Q − Q*, ``spread_k_le_10``,
        ``spread_k_gt_50``, ``bias_mean``, ``abs_err_mean``,
        ``frac_below_lower``, ``frac_above_upper`` (shares of all
        predictions beyond ``tol``) and the arrays ``lower``, ``upper``, ``q_star``.
    """
    out = {}
    for cond in CONDITIONS:
        runs = [run_condition(cond, s, **kwargs) for s in seeds]
        q = np.concatenate([r["snapshots"] for r in runs])  # (S·seeds, n)
        lo, up, qs = runs[0]["lower"], runs[0]["upper"], runs[0]["q_star"]
        spread, bias = q.std(axis=0), (q - qs).mean(axis=0)
        n = q.shape[1]
        out[cond] = {
            "spread": spread, "bias": bias, "lower": lo, "upper": up, "q_star": qs,
            "mean_q": q.mean(axis=0),
            "spread_k_le_10": float(spread[: min(10, n)].mean()),
            "spread_k_gt_50": float(spread[n // 2:].mean()),
            "bias_mean": float(bias.mean()),
            "abs_err_mean": float(np.abs(q - qs).mean()),
            "frac_below_lower": float((q < lo - tol).mean()),
            "frac_above_upper": float((q > up + tol).mean()),
        }
    return out


def figure(result: dict):
    """Mean predicted Q(k, −1) ± spread per condition, Q* and the QG lower bound.

    Returns:
        matplotlib.figure.Figure (no pyplot state).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 3.5))
    ax_q, ax_s = fig.subplots(1, 2)
    first = result[CONDITIONS[0]]
    k = np.arange(1, len(first["q_star"]) + 1)
    for cond in CONDITIONS:
        r = result[cond]
        ax_q.plot(k, r["mean_q"], label=cond)
        ax_q.fill_between(k, r["mean_q"] - r["spread"], r["mean_q"] + r["spread"], alpha=0.2)
        ax_s.plot(k, r["spread"], label=cond)
    ax_q.plot(k, first["q_star"], "k--", label="Q*")
    ax_q.plot(k, result["ZA+QG"]["lower"], "k:", label="QG lower bound (ZA)")
    ax_q.set(xlabel="state k", ylabel="Q(k, -1)", title="critic prediction")
    ax_s.set(xlabel="state k", ylabel="std over snapshots and seeds", title="spread")
    ax_q.legend(fontsize=7)
    ax_s.legend(fontsize=7)
    fig.tight_layout()
    return fig
