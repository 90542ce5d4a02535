"""Replay storage, sum tree, PER, n-step and sequence windows against brute-force references."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from precise_insert.learning.replay import PrioritySpec, ReplayBuffer
from precise_insert.learning.sum_tree import SumTree

FAST = settings(max_examples=40, deadline=None)


# ---------------------------------------------------------------- sum tree
@FAST
@given(
    st.lists(st.floats(0.0, 10.0), min_size=1, max_size=37).filter(lambda p: sum(p) > 1e-3),
    st.integers(0, 2**31 - 1),
)
def test_sum_tree_frequencies_follow_priorities_chi_square(priorities, seed):
    p = np.array(priorities)
    tree = SumTree(p.size)
    tree.set(np.arange(p.size), p)
    assert tree.total == pytest.approx(p.sum()), "root is not the sum of the leaves"
    rng = np.random.default_rng(seed)
    draws = 20000
    idx, got_p = tree.sample(draws, rng, stratified=False)
    assert np.all(p[idx] > 0), "sampled an item of zero priority"
    np.testing.assert_array_equal(got_p, p[idx])
    counts = np.bincount(idx, minlength=p.size)
    expected = draws * p / p.sum()
    # Pearson's χ² needs expected counts of about 5 or more: pool the rarer items in one bin
    # (hypothesis found an item of 1.5e-2 expected draws drawn once, p = 5e-11).
    big = expected >= 5
    obs, exp = counts[big].astype(float), expected[big]
    rare_obs, rare_exp = counts[~big].sum(), expected[~big].sum()
    if rare_exp >= 5 or not big.any():
        obs, exp = np.append(obs, rare_obs), np.append(exp, rare_exp)
    elif rare_exp > 0:  # too rare for a bin of its own: joins the smallest one
        k = int(np.argmin(exp))
        obs[k], exp[k] = obs[k] + rare_obs, exp[k] + rare_exp
    if (exp > 0).sum() > 1:
        chi2, pval = stats.chisquare(obs, exp)
        assert pval > 1e-4, f"frequencies {obs} vs expected {exp} (p={pval:.2e})"


# Priorities are 0 or |δ| + ε (ε ≥ 1e-12): subnormal ones would make the reference's own
# linspace round up to the total (hypothesis found capacity=1, priority 5e-324).
PRIORITY = st.one_of(st.just(0.0), st.floats(1e-12, 5))


@FAST
@given(st.integers(1, 50), st.lists(st.tuples(st.integers(0, 49), PRIORITY), max_size=60))
def test_sum_tree_updates_match_brute_force(capacity, updates):
    tree = SumTree(capacity)
    ref = np.zeros(capacity)
    for i, v in updates:
        i = i % capacity
        tree.set(np.array([i]), np.array([v]))
        ref[i] = v
    np.testing.assert_allclose(tree.get(np.arange(capacity)), ref)
    assert tree.total == pytest.approx(ref.sum(), abs=1e-9)
    if ref.sum() > 0:  # find() against the brute-force cumulative sum
        u = np.linspace(0, ref.sum(), 17, endpoint=False)
        expect = np.searchsorted(np.cumsum(ref), u, side="right")
        np.testing.assert_array_equal(tree.find(u), expect)


def test_sum_tree_duplicate_indices_last_wins_and_rejects_bad_input():
    tree = SumTree(5)
    tree.set(np.array([1, 1, 1]), np.array([1.0, 2.0, 3.0]))
    assert tree.get(np.array([1]))[0] == 3.0 and tree.total == 3.0
    with pytest.raises(ValueError, match="priorities"):
        tree.set(np.array([0]), np.array([np.nan]))
    with pytest.raises(ValueError, match="indices"):
        tree.set(np.array([5]), np.array([1.0]))
    with pytest.raises(ValueError, match="capacity"):
        SumTree(0)


# ---------------------------------------------------------------- helpers
def _fill(buf, episodes, rng, start_id=0):
    """Add episodes (list of (length, end_kind)); returns the flat log in insertion order."""
    log = []
    eid = start_id
    for length, kind in episodes:
        for t in range(length):
            last = t == length - 1
            term, trunc = (last and kind == "term"), (last and kind == "trunc")
            obs = rng.normal(size=buf.obs_shape).astype(np.float32)
            nxt = rng.normal(size=buf.obs_shape).astype(np.float32)
            r = float(rng.normal())
            buf.add(obs, np.zeros(buf.action_shape, np.float32), r, nxt, term, trunc,
                    episode_id=eid, step_in_episode=t)
            log.append(dict(obs=obs, next_obs=nxt, r=r, term=term, trunc=trunc, ep=eid, t=t))
        eid += 1
    return log


def _slot_map(buf, log):
    """Map ring slot -> position in log for the transitions still stored."""
    n = len(log)
    kept = range(max(0, n - buf.capacity), n)
    return {buf.demo_capacity + (i % buf.capacity): i for i in kept}


episodes_st = st.lists(
    st.tuples(st.integers(1, 9), st.sampled_from(["term", "trunc", "open"])), min_size=1, max_size=8
)


# ---------------------------------------------------------------- n-step
@FAST
@given(episodes_st, st.integers(1, 5), st.integers(3, 30), st.floats(0.0, 1.0), st.integers(0, 999))
def test_nstep_returns_equal_brute_force(episodes, n, capacity, gamma, seed):
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(capacity, (2,), (1,), rng=np.random.default_rng(seed))
    log = _fill(buf, episodes, rng)
    slots = _slot_map(buf, log)
    batch = buf.sample(64, n_step=n, gamma=gamma)
    stored = set(slots.values())
    for row, slot in enumerate(batch.indices):
        i = slots[int(slot)]
        ret, m, j = 0.0, 0, i
        while True:  # brute force over the insertion log
            ret += gamma**m * log[j]["r"]
            m += 1
            if log[j]["term"] or log[j]["trunc"] or m == n:
                break
            if j + 1 not in stored or log[j + 1]["ep"] != log[j]["ep"]:
                break
            j += 1
        assert batch.nstep_reward[row].item() == pytest.approx(ret, rel=1e-5, abs=1e-5), (
            f"n-step return at log {i}: got {batch.nstep_reward[row].item()}, want {ret}"
        )
        np.testing.assert_array_equal(batch.nstep_next_obs[row].numpy(), log[j]["next_obs"])
        assert batch.nstep_terminated[row].item() == float(log[j]["term"])
        assert batch.nstep_discount[row].item() == pytest.approx(gamma**m, rel=1e-6)


# ---------------------------------------------------------------- windows
@FAST
@given(episodes_st, st.integers(1, 6), st.integers(2, 25), st.integers(0, 999))
def test_windows_never_cross_episode_start_or_write_pointer(episodes, L, capacity, seed):
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(capacity, (3,), (1,), rng=np.random.default_rng(seed))
    log = _fill(buf, episodes, rng)
    slots = _slot_map(buf, log)
    oldest = min(slots.values())
    batch = buf.sample(48, seq_len=L)
    seq = batch.sequences
    for row, slot in enumerate(batch.indices):
        i = slots[int(slot)]
        # brute force: steps back from i within the episode and still stored
        first = i
        while first - 1 >= oldest and log[first - 1]["ep"] == log[i]["ep"] and i - first + 1 < L:
            first -= 1
        length = i - first + 1
        assert seq.length[row].item() == length, f"window at log {i}: length {seq.length[row]}"
        mask = seq.mask[row].numpy()
        np.testing.assert_array_equal(mask, (np.arange(L) < length).astype(np.float32))
        for k in range(length):
            np.testing.assert_array_equal(seq.obs[row, k].numpy(), log[first + k]["obs"])
        assert np.all(seq.obs[row, length:].numpy() == 0), "padding is not zero"
        np.testing.assert_array_equal(seq.obs[row, length - 1].numpy(), batch.obs[row].numpy())
        # the history of s_{i+1}: the last L-1 stored obs of the episode up to s_i, then s_{i+1}
        first_n = max(first, i - (L - 2)) if L > 1 else i + 1
        want = [log[k]["obs"] for k in range(first_n, i + 1)] + [log[i]["next_obs"]]
        assert seq.next_length[row].item() == len(want), f"next history at log {i}"
        for k, o in enumerate(want):
            np.testing.assert_array_equal(seq.next_obs[row, k].numpy(), o)


# ---------------------------------------------------------------- demos + PER
@FAST
@given(st.integers(1, 12), st.integers(2, 15), st.integers(20, 80), st.integers(0, 999))
def test_demo_partition_survives_wraparound_and_is_sampled(n_demo, capacity, n_agent, seed):
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(capacity, (2,), (), rng=np.random.default_rng(seed), action_dtype=np.int64,
                       demo_capacity=n_demo, priority=PrioritySpec(alpha=0.6, demo_bonus=0.5))
    demo_obs = rng.normal(size=(n_demo, 2)).astype(np.float32)
    buf.add_demonstrations(demo_obs, np.arange(n_demo) % 3, np.ones(n_demo), demo_obs,
                           np.zeros(n_demo, bool), np.zeros(n_demo, bool),
                           episode_id=np.full(n_demo, -5), step_in_episode=np.arange(n_demo))
    for k in range(n_agent):
        buf.add(np.full(2, k, np.float32), 1, 0.0, np.zeros(2, np.float32), False, k % 7 == 6,
                episode_id=k // 7, step_in_episode=k % 7)
    np.testing.assert_array_equal(buf.data["obs"][:n_demo], demo_obs)
    assert buf.data["is_demo"][:n_demo].all() and not buf.data["is_demo"][n_demo:].any()
    assert len(buf) == n_demo + capacity
    b = buf.sample(256)
    buf.update_priorities(b.indices, np.zeros(256))  # all |δ| = 0: demos keep the bonus
    prob = buf.probabilities()
    p_demo, p_agent = prob[0], prob[n_demo]
    ratio = ((0.5 + 1e-6) / 1e-6) ** 0.6
    touched = np.zeros(prob.size, bool)
    touched[b.indices] = True
    if touched[0] and touched[n_demo]:
        assert p_demo / p_agent == pytest.approx(ratio, rel=1e-6), "demo bonus ε_d not applied"
    b2 = buf.sample(512)
    assert (b2.indices < n_demo).any(), "demonstrations are never sampled"


def test_priority_updates_consistent_with_sampling_and_weights():
    buf = ReplayBuffer(8, (1,), (1,), rng=np.random.default_rng(3),
                       priority=PrioritySpec(alpha=1.0, eps=1e-6))
    for k in range(8):
        buf.add([k], [0.0], 0.0, [k], False, False, episode_id=0, step_in_episode=k)
    b = buf.sample(8)
    np.testing.assert_allclose(b.weights.numpy(), 1.0)  # all at max priority: uniform
    td = np.array([0, 0, 0, 0, 0, 0, 0, 3.0])
    buf.update_priorities(np.arange(8), td)
    idx_counts = np.zeros(8)
    for _ in range(400):
        b = buf.sample(16, beta=0.5)
        idx_counts += np.bincount(b.indices, minlength=8)
    p = (np.abs(td) + 1e-6) / (np.abs(td) + 1e-6).sum()
    assert idx_counts[7] / idx_counts.sum() == pytest.approx(p[7], abs=1e-3)
    # new items come in at the running max priority (3 + ε)
    buf.add([9], [0.0], 0.0, [9], False, False, episode_id=1, step_in_episode=0)
    assert buf.tree.get(np.array([0]))[0] == pytest.approx(3.0 + 1e-6)
    # importance weights (N P)^-β / max
    b = buf.sample(64, beta=0.5)
    prob = buf.probabilities()[b.indices]
    w = (8 * prob) ** -0.5
    np.testing.assert_allclose(b.weights.numpy(), w / w.max(), rtol=1e-5)


def test_state_dict_roundtrip_and_bad_input():
    buf = ReplayBuffer(5, (2,), (1,), rng=np.random.default_rng(0), priority=PrioritySpec(),
                       extras={"graph_edge": np.int64})
    for k in range(7):
        buf.add(np.full(2, k), [0.1], 1.0, np.zeros(2), False, False, episode_id=0,
                step_in_episode=k, extras={"graph_edge": 10 + k})
    other = ReplayBuffer(5, (2,), (1,), rng=np.random.default_rng(0), priority=PrioritySpec(),
                         extras={"graph_edge": np.int64})
    other.load_state_dict(buf.state_dict())
    for k in buf.data:
        np.testing.assert_array_equal(other.data[k], buf.data[k])
    np.testing.assert_array_equal(other.probabilities(), buf.probabilities())
    b = other.sample(4)
    assert set(b.extras["graph_edge"].tolist()) <= {12, 13, 14, 15, 16}
    with pytest.raises(ValueError, match="reward must be finite"):
        buf.add(np.zeros(2), [0.0], float("nan"), np.zeros(2), False, False, episode_id=0,
                step_in_episode=0, extras={"graph_edge": 0})
    with pytest.raises(ValueError, match="extras"):
        buf.add(np.zeros(2), [0.0], 0.0, np.zeros(2), False, False, episode_id=0, step_in_episode=0)
    with pytest.raises(ValueError, match="capacities differ"):
        ReplayBuffer(6, (2,), (1,), rng=np.random.default_rng(0),
                     extras={"graph_edge": np.int64}).load_state_dict(buf.state_dict())
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(3, (1,), (1,), rng=np.random.default_rng(0)).sample(2)


@pytest.mark.parametrize("capacity, branching", [(5000, 32), (777, 4), (1, 2)])
def test_sum_tree_multi_level_find_matches_cumsum(capacity, branching):
    rng = np.random.default_rng(capacity)
    p = rng.random(capacity) * (rng.random(capacity) < 0.7)  # zeros scattered
    p[-1] = 0.5
    tree = SumTree(capacity, branching)
    tree.set(np.arange(capacity), p)
    u = np.sort(rng.random(500)) * p.sum()
    np.testing.assert_array_equal(tree.find(u), np.searchsorted(np.cumsum(p), u, side="right"))
    assert p[tree.find(np.array([p.sum() * (1 + 1e-12)]))[0]] > 0, "rounding past the total"
    other = SumTree(capacity, branching)
    other.load_state_dict(tree.state_dict())
    np.testing.assert_array_equal(other.find(u), tree.find(u))


@FAST
@given(st.integers(1, 9), st.integers(1, 30), st.integers(0, 99))
def test_add_batch_equals_repeated_add(capacity, n, seed):
    rng = np.random.default_rng(seed)
    cols = (rng.normal(size=(n, 2)), rng.normal(size=(n, 1)), rng.normal(size=n),
            rng.normal(size=(n, 2)), rng.random(n) < 0.2, rng.random(n) < 0.2)
    ep, st_ = np.arange(n) // 4, np.arange(n) % 4
    one = ReplayBuffer(capacity, (2,), (1,), rng=np.random.default_rng(0), priority=PrioritySpec())
    many = ReplayBuffer(capacity, (2,), (1,), rng=np.random.default_rng(0), priority=PrioritySpec())
    for i in range(n):
        one.add(*(c[i] for c in cols), episode_id=ep[i], step_in_episode=st_[i])
    many.add_batch(*cols, episode_id=ep, step_in_episode=st_)
    assert (one.ptr, one.agent_size) == (many.ptr, many.agent_size)
    for k in one.data:
        np.testing.assert_array_equal(one.data[k], many.data[k], err_msg=k)
    np.testing.assert_array_equal(one.probabilities(), many.probabilities())


@FAST
@given(st.integers(1, 3000), st.sampled_from([2, 4, 32]), st.integers(0, 2**31 - 1))
def test_sum_tree_set_paths_keep_every_level_equal_to_a_rebuild(capacity, branching, seed):
    """Sorted, duplicated and shuffled updates leave the same tree as a rebuild from the leaves."""
    rng = np.random.default_rng(seed)
    tree = SumTree(capacity, branching)
    ref = np.zeros(capacity)
    for step in range(12):
        n = int(rng.integers(1, 80))
        idx = rng.integers(0, capacity, n)
        if step % 3 == 0:
            idx = np.unique(idx)  # strictly increasing: the no-duplicate fast path
        elif step % 3 == 1:
            idx = np.sort(idx)  # sorted, duplicates likely at small capacities
        p = rng.random(idx.size) * (rng.random(idx.size) < 0.8)
        tree.set(idx, p)
        for i, v in zip(idx, p, strict=True):  # brute force: sequential, the last one wins
            ref[i] = v
    np.testing.assert_array_equal(tree.get(np.arange(capacity)), ref, "leaves differ")
    rebuilt = SumTree(capacity, branching)
    rebuilt.load_state_dict({"priorities": ref})
    for level, (got, want) in enumerate(zip(tree._levels, rebuilt._levels, strict=True)):
        np.testing.assert_array_equal(got, want, f"level {level} is not the sum of its blocks")


def test_update_priorities_rejects_bad_input_and_changes_nothing():
    buf = ReplayBuffer(6, (1,), (1,), rng=np.random.default_rng(0),
                       priority=PrioritySpec(alpha=2.0, eps=1e-6))
    for k in range(6):
        buf.add([k], [0.0], 0.0, [k], False, False, episode_id=0, step_in_episode=k)
    before, max_before = buf.tree.get(np.arange(6)).copy(), buf.max_priority
    bad = [
        ([0, 1], [1.0, float("nan")], "td_errors must be finite"),
        ([0, 1], [float("-inf"), 1.0], "td_errors must be finite"),
        ([0, 6], [1.0, 1.0], r"indices must lie in \[0, 6\)"),
        ([-1, 2], [1.0, 1.0], r"indices must lie in \[0, 6\)"),
        ([0], [1e200], "overflow under alpha=2.0"),  # (1e200)^2 is inf
        ([0, 1], [1.0], "td_errors must have 2 entries"),
    ]
    for idx, td, msg in bad:
        with pytest.raises(ValueError, match=msg):
            buf.update_priorities(np.array(idx), np.array(td))
        np.testing.assert_array_equal(buf.tree.get(np.arange(6)), before, f"{msg} changed the tree")
        assert buf.max_priority == max_before, f"{msg} changed the running max priority"
    buf.update_priorities(np.array([3, 3, 1]), np.array([1.0, 2.0, 0.5]))  # duplicate: last wins
    np.testing.assert_allclose(buf.tree.get(np.array([1, 3])), [(0.5 + 1e-6) ** 2, (2 + 1e-6) ** 2])
    assert buf.max_priority == pytest.approx(2.0 + 1e-6)
