"""Recurrent actor/critic: shapes, masking against a step-by-step LSTM reference, gradients."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from precise_insert.learning.recurrent import (  # noqa: E402
    RecurrentActor,
    RecurrentCritic,
    RecurrentSizes,
    make_window,
)


@pytest.fixture(autouse=True)
def one_thread():
    """Tiny nets on a shared 2-core machine: one thread avoids contention."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


TINY = RecurrentSizes(input_fc=(16, 12), lstm=8, output_fc=(16,))


def window_batch(B=6, L=7, obs_dim=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    obs = torch.randn(B, L, obs_dim, generator=g)
    lengths = torch.tensor([L, 1, 3, L - 1, 2, 5][:B])
    mask = torch.arange(L).unsqueeze(0) >= (L - lengths).unsqueeze(1)
    return obs, mask, lengths


def reference_summary(memory, x_real):
    """Step-by-step LSTMCell from a zero state over real steps only (ground truth)."""
    lstm = memory.lstm
    cell = torch.nn.LSTMCell(lstm.input_size, lstm.hidden_size)
    with torch.no_grad():
        cell.weight_ih.copy_(lstm.weight_ih_l0)
        cell.weight_hh.copy_(lstm.weight_hh_l0)
        cell.bias_ih.copy_(lstm.bias_ih_l0)
        cell.bias_hh.copy_(lstm.bias_hh_l0)
    h = torch.zeros(1, lstm.hidden_size)
    c = torch.zeros(1, lstm.hidden_size)
    for t in range(x_real.shape[0]):
        h, c = cell(x_real[t : t + 1], (h, c))
    return h


def test_default_sizes_are_seed_002s():
    actor, critic = RecurrentActor(5, 2), RecurrentCritic(5, 2)
    widths = [m.out_features for m in actor.modules() if isinstance(m, torch.nn.Linear)]
    assert widths == [200, 100, 200, 100, 2] and actor.memory.lstm.hidden_size == 40
    assert critic.obs_fc[0].out_features == 200 and critic.action_fc[0].out_features == 200
    assert critic.joint_fc[0].out_features == 100 and critic.memory.lstm.hidden_size == 40
    head = [m.out_features for m in critic.head if isinstance(m, torch.nn.Linear)]
    assert head == [200, 100, 1]


def test_shapes_and_action_range():
    torch.manual_seed(0)
    obs, mask, _ = window_batch()
    actor = RecurrentActor(3, 2, TINY, action_scale=3.0)
    critic = RecurrentCritic(3, 2, TINY)
    a = actor(obs * 100, mask)
    assert a.shape == (6, 2) and bool((a.abs() <= 3.0).all())
    assert critic(obs, mask, a).shape == (6, 1)


def test_padded_steps_do_not_change_the_output_and_match_a_stepwise_lstm():
    torch.manual_seed(1)
    obs, mask, lengths = window_batch()
    actor, critic = RecurrentActor(3, 2, TINY), RecurrentCritic(3, 2, TINY)
    action = torch.randn(6, 2)
    garbage = torch.where(mask.unsqueeze(2), obs, torch.full_like(obs, 1e6))
    a0, q0 = actor(obs, mask), critic(obs, mask, action)
    torch.testing.assert_close(actor(garbage, mask), a0, rtol=0, atol=0)
    torch.testing.assert_close(critic(garbage, mask, action), q0, rtol=0, atol=0)
    for i, n in enumerate(lengths.tolist()):
        real = obs[i, -n:]
        short = actor(real.unsqueeze(0), torch.ones(1, n, dtype=torch.bool))
        torch.testing.assert_close(short, a0[i : i + 1], rtol=1e-5, atol=1e-6)
        with torch.no_grad():
            h = reference_summary(actor.memory, actor.input_fc(real))
            ref = actor.action_scale * torch.tanh(actor.head(h))
        torch.testing.assert_close(a0[i : i + 1].detach(), ref, rtol=1e-5, atol=1e-6)


def test_gradients_reach_every_parameter_and_no_padded_step():
    torch.manual_seed(2)
    obs, mask, lengths = window_batch()
    obs.requires_grad_(True)
    critic = RecurrentCritic(3, 2, TINY)
    action = torch.randn(6, 2, requires_grad=True)
    critic(obs, mask, action).sum().backward()
    for name, p in critic.named_parameters():
        assert p.grad is not None and torch.isfinite(p.grad).all(), f"{name}: no finite gradient"
        assert p.grad.abs().sum() > 0, f"{name}: zero gradient"
    assert bool((obs.grad[~mask] == 0).all()), "padded steps received gradient"
    first_real = obs.grad[torch.arange(6), (7 - lengths)]
    assert bool((first_real.abs().sum(dim=1) > 0).all()), "first real step gets no gradient"
    assert bool((action.grad.abs().sum(dim=1) > 0).all())


def test_lstm_actor_learns_a_cue_that_only_the_first_step_shows():
    """Target = the sign shown at the first step; later steps are noise.

    Any function of the last observation alone has mean squared error >= 1
    (the cue is independent of it, E[cue²] = 1); the recurrent actor gets far below.
    """
    torch.manual_seed(3)
    g = torch.Generator().manual_seed(3)
    actor = RecurrentActor(2, 1, TINY)
    opt = torch.optim.Adam(actor.parameters(), lr=1e-2)
    B, L = 64, 5
    for _ in range(150):
        cue = torch.randint(0, 2, (B, 1), generator=g).float() * 2 - 1
        obs = torch.randn(B, L, 2, generator=g) * 0.5
        obs[:, 0, 1] = cue[:, 0]
        obs[:, 1:, 1] = 0.0
        mask = torch.ones(B, L, dtype=torch.bool)
        loss = ((actor(obs, mask) - cue) ** 2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert loss.item() < 0.2, f"recurrent actor failed to remember the cue: mse {loss.item()}"


def test_left_aligned_float_masks_give_the_same_output_as_right_aligned():
    """The core's sequence replay puts the real steps first (float 0/1 mask)."""
    torch.manual_seed(4)
    obs, mask, lengths = window_batch()
    actor, critic = RecurrentActor(3, 2, TINY), RecurrentCritic(3, 2, TINY)
    left = torch.zeros_like(obs)
    for i, n in enumerate(lengths.tolist()):
        left[i, :n] = obs[i, -n:]
    left_mask = (torch.arange(7).unsqueeze(0) < lengths.unsqueeze(1)).float()
    action = torch.randn(6, 2)
    torch.testing.assert_close(actor(left, left_mask), actor(obs, mask), rtol=1e-6, atol=1e-6)
    torch.testing.assert_close(
        critic(left, left_mask, action), critic(obs, mask, action), rtol=1e-6, atol=1e-6
    )


@pytest.mark.parametrize(
    ("mask_rows", "match"),
    [
        ([[True, False, True]], "contiguous"),
        ([[False, False, False]], "needs a real step"),
        ([[0.0, 0.5, 1.0]], "only 0 and 1"),
    ],
)
def test_bad_masks_are_rejected(mask_rows, match):
    actor = RecurrentActor(2, 1, TINY)
    with pytest.raises((ValueError, TypeError), match=match):
        actor(torch.zeros(1, 3, 2), torch.tensor(mask_rows))


def test_bad_inputs_are_rejected():
    actor, critic = RecurrentActor(2, 1, TINY), RecurrentCritic(2, 1, TINY)
    ones = torch.ones(1, 3, dtype=torch.bool)
    with pytest.raises(ValueError, match=r"\(B, L, 2\)"):
        actor(torch.zeros(1, 3, 4), ones)
    with pytest.raises(TypeError, match="mask must be a tensor"):
        actor(torch.zeros(1, 3, 2), [[True, True, True]])
    nan = torch.zeros(1, 3, 2)
    nan[0, 2, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        actor(nan, ones)
    with pytest.raises(ValueError, match=r"action must have shape \(1, 1\)"):
        critic(torch.zeros(1, 3, 2), ones, torch.zeros(1, 2))
    with pytest.raises(ValueError, match="widths"):
        RecurrentSizes(input_fc=(), lstm=4)


def test_make_window_left_pads_with_a_mask():
    obs = np.arange(6, dtype=np.float32).reshape(3, 2)
    w, m = make_window(obs, 5)
    np.testing.assert_array_equal(m, [False, False, True, True, True])
    np.testing.assert_array_equal(w[2:], obs)
    assert not w[:2].any()
    w, m = make_window(obs, 2)
    np.testing.assert_array_equal(w, obs[1:])
    assert m.all()


def _left_aligned_batch(B=9, L=7, obs_dim=3, seed=5):
    """Left-aligned windows of mixed lengths (1 … L), zero padding, as the replay cuts them."""
    g = torch.Generator().manual_seed(seed)
    lengths = torch.tensor([L, 1, 3, L - 1, 2, 5, L, 4, 1][:B])
    obs = torch.randn(B, L, obs_dim, generator=g)
    mask = torch.arange(L).unsqueeze(0) < lengths.unsqueeze(1)
    return obs * mask.unsqueeze(2), mask, lengths


def _packed_reference(net, obs, lengths, action=None):
    """The networks' output with the LSTM over packed sequences (the old realisation)."""
    x = obs.transpose(0, 1)
    if action is None:
        h = net.memory.packed(net.input_fc(x), lengths)
        return net.action_scale * torch.tanh(net.head(h))
    return net.q_from_summary(net.memory.packed(net.obs_fc(x), lengths), action)


def _grads(net, out, weights):
    net.zero_grad(set_to_none=True)
    (out * weights).sum().backward()
    return {n: p.grad.clone() for n, p in net.named_parameters()}


@pytest.mark.parametrize("sizes", [TINY, RecurrentSizes()], ids=["tiny", "seed002"])
def test_padded_batch_and_gather_equal_packed_sequences_with_their_gradients(sizes):
    """Issue 26: the LSTM over the padded batch, read at each row's last real step, computes
    what packed sequences compute: the same outputs and the same parameter gradients."""
    torch.manual_seed(6)
    obs, mask, lengths = _left_aligned_batch()
    actor, critic = RecurrentActor(3, 2, sizes), RecurrentCritic(3, 2, sizes)
    action = torch.randn(9, 2)
    w_a, w_q = torch.randn(9, 2), torch.randn(9, 1)
    for net, args, w in ((actor, (), w_a), (critic, (action,), w_q)):
        fast = net(obs, mask, *args)
        ref = _packed_reference(net, obs, lengths, *args)
        name = type(net).__name__
        torch.testing.assert_close(fast, ref, rtol=1e-5, atol=1e-6,
                                   msg=lambda m, n=name: f"{n} output: {m}")
        g_fast, g_ref = _grads(net, net(obs, mask, *args), w), _grads(
            net, _packed_reference(net, obs, lengths, *args), w)
        for name in g_ref:
            torch.testing.assert_close(g_fast[name], g_ref[name], rtol=1e-4, atol=1e-6,
                                       msg=lambda m, p=name: f"gradient of {p}: {m}")


def test_padding_content_reaches_neither_the_output_nor_the_gradients():
    """Finite garbage after a row's last real step (the aligned path keeps what it gets)."""
    torch.manual_seed(7)
    obs, mask, lengths = _left_aligned_batch()
    garbage = torch.where(mask.unsqueeze(2), obs, torch.full_like(obs, 123.0))
    critic = RecurrentCritic(3, 2, TINY)
    action, w = torch.randn(9, 2), torch.randn(9, 1)
    clean = critic.forward_aligned(obs, lengths, action)
    dirty = critic.forward_aligned(garbage, lengths, action)
    torch.testing.assert_close(dirty, clean, rtol=0, atol=0)
    g_clean, g_dirty = _grads(critic, clean, w), _grads(
        critic, critic.forward_aligned(garbage, lengths, action), w)
    for name in g_clean:
        torch.testing.assert_close(g_dirty[name], g_clean[name], rtol=1e-6, atol=1e-7,
                                   msg=lambda m, p=name: f"gradient of {p}: {m}")
