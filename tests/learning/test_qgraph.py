"""Qgraph bounds against exact Q* of deterministic graph MDPs (value iteration, brute force)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from precise_insert.learning.qgraph import QGraph

TERMINAL = "T"
REWARDS = (-1.0, -0.5, -0.25, 0.0)
GAMMAS = (0.5, 0.8, 0.95)


def value_iteration(actions, gamma, loose_value=None, iterations=None):
    """Exact values of a deterministic graph MDP.

    ``actions[u]`` lists ``(v, r)``; ``v == TERMINAL`` ends the episode. A
    node without actions is a loose end worth ``loose_value``. Returns
    ``V`` (dict) after enough sweeps for γ^n to vanish below 1e-14.
    """
    if iterations is None:
        iterations = int(np.ceil(np.log(1e-16) / np.log(gamma))) + 10
    nodes = set(actions) | {v for acts in actions.values() for v, _ in acts} - {TERMINAL}
    V = {u: 0.0 for u in nodes}
    V[TERMINAL] = 0.0
    for _ in range(iterations):
        new = {TERMINAL: 0.0}
        for u in nodes:
            acts = actions.get(u, [])
            new[u] = max((r + gamma * V[v] for v, r in acts), default=loose_value)
        V = new
    return V


@st.composite
def graph_cases(draw):
    n = draw(st.integers(2, 7))
    gamma = draw(st.sampled_from(GAMMAS))
    zero = draw(st.sampled_from((None, -1.0, -0.25, "per-node")))
    targets = st.sampled_from(list(range(n)) + [TERMINAL] * 2)
    true_actions = {}
    for u in range(n):
        k = draw(st.integers(1, 3))
        true_actions[u] = [(draw(targets), draw(st.sampled_from(REWARDS))) for _ in range(k)]
    flat = [(u, v, r) for u, acts in true_actions.items() for v, r in acts]
    keep = draw(st.lists(st.booleans(), min_size=len(flat), max_size=len(flat)))
    data = [e for e, k in zip(flat, keep, strict=True) if k]
    data = draw(st.permutations(data))
    if zero == "per-node":  # a state-dependent zero-action reward (dense rewards)
        zero = {u: draw(st.sampled_from(REWARDS)) for u in range(n)}
    return gamma, zero, true_actions, data


def stay_of(zero, u):
    """Zero-action reward at node u: constant, per node (dict), or None."""
    return zero.get(u) if isinstance(zero, dict) else zero


def with_zero(actions, nodes, zero):
    """The same actions plus a stay action (reward ``stay_of(zero, u)``) at each node."""
    out = {u: list(actions.get(u, [])) for u in nodes}
    if zero is not None:
        for u in nodes:
            out[u].append((u, stay_of(zero, u)))
    return out


@settings(max_examples=100, deadline=None)
@given(graph_cases())
def test_bounds_never_exceed_exact_q_and_are_exact_where_data_is_complete(case):
    gamma, zero, true_actions, data = case
    nodes = list(true_actions)
    truth = with_zero(true_actions, nodes, zero)
    V_star = value_iteration(truth, gamma)

    per_node = isinstance(zero, dict)
    g = QGraph(gamma, (-1.0, 0.0), zero_action_reward=-1.0 if per_node else zero)
    q_star = np.array([r + gamma * V_star[v] for _, v, r in data])
    edges, previous = [], np.zeros(0)
    for i, (u, v, r) in enumerate(data):  # bounds hold, and only rise, at every stage
        stays = {}
        if per_node:
            stays = {"source_stay_reward": zero[u], "target_stay_reward": zero.get(v)}
        edges.append(g.add_edge(u, v, r, v == TERMINAL, **stays))
        now, _ = g.bounds(edges)
        assert np.all(now <= q_star[: i + 1] + 1e-9), f"after edge {i}: lower bound above Q*"
        assert np.all(now[:-1] >= previous - 1e-12), f"after edge {i}: a lower bound fell"
        previous = now
    lower, upper = g.bounds(np.array(edges, dtype=np.int64))

    assert np.all(lower <= q_star + 1e-9), f"lower bound above Q*: {lower - q_star}"
    assert np.all(upper >= q_star - 1e-9), f"upper bound below Q*: {upper - q_star}"
    assert np.all(lower >= g.q_min - 1e-9) and np.all(upper <= g.q_max + 1e-9)

    # The incremental values equal value iteration on the data graph from scratch.
    seen = {u for u, _, _ in data} | {v for _, v, _ in data} - {TERMINAL}
    data_actions = with_zero({}, seen, zero)
    for u, v, r in data:
        data_actions[u].append((v, r))
    V_data = value_iteration(data_actions, gamma, loose_value=g.q_min)
    ref = np.array([r + gamma * V_data[v] for _, v, r in data])
    np.testing.assert_allclose(lower, ref, atol=1e-9, err_msg="incremental != batch VI")

    # Qgraph edges do not depend on what a loose end is worth (exact under completeness).
    mask = g.qgraph_mask()[edges] if edges else np.zeros(0, bool)
    V_hi = value_iteration(data_actions, gamma, loose_value=g.q_max)
    ref_hi = np.array([r + gamma * V_hi[v] for _, v, r in data])
    np.testing.assert_allclose(lower[mask], ref_hi[mask], atol=1e-9, err_msg="Qgraph not exact")

    # Where the data holds every true action from the target on, the bound is Q*.
    counts = {}
    for u, v, r in data:
        counts[(u, v, r)] = counts.get((u, v, r), 0) + 1

    def holds_all(u):
        need = {}
        for v, r in true_actions[u]:
            need[(u, v, r)] = need.get((u, v, r), 0) + 1
        return all(counts.get(k, 0) >= c for k, c in need.items())

    complete = {}

    def is_complete(u, stack=()):
        if u == TERMINAL:
            return True
        if u in complete:
            return complete[u]
        if u in stack:
            return True  # a cycle inside the examined closure
        ok = holds_all(u) and all(is_complete(v, stack + (u,)) for v, _ in true_actions[u])
        if not stack:
            complete[u] = ok
        return ok

    for i, (_, v, _) in enumerate(data):
        if is_complete(v):
            assert mask[i], f"edge {data[i]} has a complete target but is not in the Qgraph"
            assert lower[i] == pytest.approx(q_star[i], abs=1e-9), (
                f"edge {data[i]}: complete data below it, bound {lower[i]} != Q* {q_star[i]}"
            )


def fig2_chain(g, n):
    """Seed 004 Fig. 2 data: states n..1 lead to terminal 0; -1 per step, 0 into the goal."""
    return {k: g.add_edge(k, k - 1, 0.0 if k == 1 else -1.0, k == 1) for k in range(n, 0, -1)}


@pytest.mark.parametrize("zero", [None, -1.0])
def test_fig2_chain_bounds_are_the_exact_q(zero):
    gamma, n = 0.99, 100
    g = QGraph(gamma, (-1.0, 0.0), zero_action_reward=zero)
    chain = fig2_chain(g, n)
    k = np.arange(1, n + 1)
    q_exact = -(1 - gamma ** (k - 1)) / (1 - gamma)  # Q(k -> k-1)
    lower, upper = g.bounds(np.array([chain[i] for i in k]))
    np.testing.assert_allclose(lower, q_exact, atol=1e-9, err_msg="chain edge bounds")
    assert lower[0] == 0.0 and upper[0] == 0.0, "transition 1-0 ends at the goal: Q = 0 exactly"
    assert np.all(upper[1:] == -1.0), "a -1 step with r_max = 0 is worth at most -1"
    assert g.qgraph_mask().all(), "the whole chain reaches the terminal: all of it is Qgraph"
    if zero is not None:
        stay = np.array([g.zero_action_edge(i) for i in k])
        lo_stay, _ = g.bounds(stay)
        np.testing.assert_allclose(lo_stay, zero + gamma * q_exact, atol=1e-9)


def test_time_out_end_is_a_loose_end_without_zero_actions_and_bounded_with_them():
    gamma, rho = 0.9, -0.2
    plain = QGraph(gamma, (-1.0, 0.0))
    za = QGraph(gamma, (-1.0, 0.0), zero_action_reward=rho)
    for g in (plain, za):
        for t in range(3):  # an episode that times out after 3 steps
            g.add_transition(7, t, -0.5, False)
    last = 2
    lo_plain, up_plain = plain.bounds([last])
    lo_za, up_za = za.bounds([za.num_edges - 1])
    assert lo_plain[0] == pytest.approx(-0.5 + gamma * plain.q_min), "a-priori at the loose end"
    assert up_plain[0] == pytest.approx(-0.5 + gamma * plain.q_max)
    assert lo_za[0] == pytest.approx(-0.5 + gamma * rho / (1 - gamma)), "staying is worth ρ/(1-γ)"
    assert lo_za[0] > lo_plain[0]
    assert za.node_value((7, 3)) == pytest.approx(rho / (1 - gamma))
    assert not plain.qgraph_mask().any(), "every edge leads to the loose end"
    assert za.qgraph_mask().all(), "self-loops remove the loose end"


def test_state_dependent_stay_rewards_bound_a_dense_reward_time_out():
    gamma = 0.9
    g = QGraph(gamma, (-1.0, 0.0), zero_action_reward=-1.0)
    rewards = [-0.8, -0.5, -0.3]  # a dense reward of the state reached: staying there earns it
    edges = [g.add_transition(0, t, r, False, next_stay_reward=r) for t, r in enumerate(rewards)]
    assert g.node_value((0, 3)) == pytest.approx(-0.3 / (1 - gamma)), "stay at the last state"
    lo, _ = g.bounds(edges)
    v3 = -0.3 / (1 - gamma)  # V of each node: max(stay forever, move on)
    v2 = max(-0.5 / (1 - gamma), -0.3 + gamma * v3)
    v1 = max(-0.8 / (1 - gamma), -0.5 + gamma * v2)
    np.testing.assert_allclose(lo, [-0.8 + gamma * v1, -0.5 + gamma * v2, -0.3 + gamma * v3])
    stay_lo, stay_up = g.bounds([g.zero_action_edge_at(0, 3)])
    assert stay_lo[0] == pytest.approx(-0.3 / (1 - gamma)) and stay_up[0] == pytest.approx(-0.3)
    with pytest.raises(ValueError, match="already has stay reward"):
        g.add_transition(0, 3, -0.2, False, stay_reward=-0.1)
    with pytest.raises(ValueError, match="no zero action"):
        QGraph(gamma, (-1.0, 0.0)).add_transition(0, 0, -1.0, False, next_stay_reward=-1.0)
    assert g.num_edges == 7, "a rejected call must not change the graph"


def test_goal_reached_later_tightens_earlier_bounds_backwards():
    gamma = 0.9
    g = QGraph(gamma, (-1.0, 0.0))
    edges = [g.add_transition(0, t, -1.0, False) for t in range(4)]
    lo, _ = g.bounds(edges)
    np.testing.assert_allclose(lo, g.q_min, err_msg="before the goal: a-priori bound only")
    edges.append(g.add_transition(0, 4, 0.0, True))
    lo, _ = g.bounds(edges)
    togo = np.array([-(1 - gamma ** (4 - t)) / (1 - gamma) for t in range(5)])
    np.testing.assert_allclose(lo, togo, atol=1e-12, err_msg="discounted return to go")


def test_edge_ids_outlive_many_later_episodes():
    g = QGraph(0.95, (-1.0, 0.0), zero_action_reward=-1.0)
    first = [g.add_transition(0, t, -1.0 if t < 2 else 0.0, t == 2) for t in range(3)]
    before = g.bounds(first)
    for ep in range(1, 400):  # far more than a 300-transition memory holds
        for t in range(10):
            g.add_transition(ep, t, -1.0, False)
    after = g.bounds(first)
    np.testing.assert_array_equal(before[0], after[0])
    np.testing.assert_array_equal(before[1], after[1])


class FakeBatch:
    """The one thing the hook reads from the core's Batch: an ``extras`` dict."""

    def __init__(self, extras):
        self.extras = extras


def test_torch_hook_returns_float32_bounds_shaped_like_the_edges():
    torch = pytest.importorskip("torch")
    g = QGraph(0.9, (-1.0, 0.0), zero_action_reward=-1.0)
    ids = [g.add_transition(3, t, -1.0 if t < 4 else 0.0, t == 4) for t in range(5)]
    ref_lo, ref_up = g.bounds(np.array(ids[::-1]))
    edges = torch.tensor(ids[::-1], dtype=torch.int64)
    for shape in ((5,), (5, 1)):
        lower, upper = g.torch_bounds_hook(FakeBatch({"graph_edge": edges.reshape(shape)}))
        assert lower.shape == shape and upper.shape == shape and lower.dtype == torch.float32
        np.testing.assert_allclose(lower.flatten().numpy(), ref_lo, rtol=1e-6)
        np.testing.assert_allclose(upper.flatten().numpy(), ref_up, rtol=1e-6)
    y = torch.full((5,), 5.0)  # a TD target above the bounds, shaped (B,) as in the core
    lower, upper = g.torch_bounds_hook(FakeBatch({"graph_edge": edges}))
    clipped = torch.minimum(torch.maximum(y, lower), upper)
    assert clipped.shape == (5,), "bounds broadcast against the target"
    np.testing.assert_allclose(clipped.numpy(), ref_up, rtol=1e-6)
    with pytest.raises(ValueError, match="graph_edge"):
        g.torch_bounds_hook(FakeBatch({}))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"gamma": 1.0, "reward_range": (-1, 0)}, "gamma must lie in"),
        ({"gamma": 0.9, "reward_range": (0, -1)}, "r_min <= r_max"),
        ({"gamma": 0.9, "reward_range": (-1, 0), "zero_action_reward": 0.5}, "0.5"),
        ({"gamma": 0.9, "reward_range": (-1, float("nan"))}, "finite"),
    ],
)
def test_bad_construction_is_rejected(kwargs, match):
    with pytest.raises(ValueError, match=match):
        QGraph(**kwargs)


def test_bad_transitions_are_rejected():
    g = QGraph(0.9, (-1.0, 0.0))
    g.add_transition(0, 0, -1.0, False)
    with pytest.raises(ValueError, match="already added"):
        g.add_transition(0, 0, -1.0, False)
    with pytest.raises(ValueError, match="reward_range"):
        g.add_transition(0, 1, 2.0, False)
    g.add_transition(0, 1, 0.0, True)
    with pytest.raises(ValueError, match="terminal"):
        g.add_transition(0, 2, -1.0, False)
    with pytest.raises(ValueError, match=r"\[0, 2\)"):
        g.bounds([5])
    with pytest.raises(TypeError, match="integers"):
        g.bounds([0.5])


def test_qgraph_module_is_numpy_only_until_the_torch_hook_is_used():
    import subprocess
    import sys

    code = (
        "import sys; from precise_insert.learning.qgraph import QGraph; "
        "QGraph(0.9, (-1, 0)).add_transition(0, 0, -1.0, True); "
        "print('torch' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", "importing or filling the QGraph pulled in torch"
