"""TD3 on the core: Pendulum-v1 (training), DDPG as a configuration, the TD-target bounds hook."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from precise_insert.learning.core import LoopConfig, OffPolicyTrainer, seed_everything
from precise_insert.learning.replay import ReplayBuffer
from precise_insert.learning.td3 import DDPG, TD3, DDPGConfig, TD3Config


def pendulum_run(steps=20000, seed=0, out_dir=None):
    """TD3 (64-64 nets, γ = 0.98), ``steps`` Pendulum-v1 steps; mean return of 10 eval episodes."""
    torch.set_num_threads(1)
    seeds = seed_everything(seed)
    env = gym.make("Pendulum-v1")
    learner = TD3(3, env.action_space.low, env.action_space.high,
                  TD3Config(gamma=0.98, hidden=(64, 64)))
    buf = ReplayBuffer(steps, (3,), (1,), rng=seeds.buffer_rng)
    loop = LoopConfig(learning_starts=1000, random_steps=1000, batch_size=256, eval_episodes=10)
    trainer = OffPolicyTrainer(env, learner, buf, loop, seeds=seeds, out_dir=out_dir)
    trainer.learn(steps)
    return trainer.evaluate()["mean_return"]


@pytest.mark.training
def test_td3_solves_pendulum_within_20k_steps(tmp_path):
    mean_return = pendulum_run(20000, out_dir=tmp_path)
    assert mean_return >= -250.0, f"TD3 mean return on Pendulum-v1 after 20k steps: {mean_return}"


def _batch(gamma=0.99):
    buf = ReplayBuffer(64, (2,), (1,), rng=np.random.default_rng(0))
    rng = np.random.default_rng(1)
    for k in range(64):
        buf.add(rng.normal(size=2), rng.uniform(-1, 1, 1), rng.normal(), rng.normal(size=2),
                k % 9 == 8, False, episode_id=k // 9, step_in_episode=k % 9)
    return buf.sample(32, gamma=gamma)  # the learner bootstraps with the batch's γ^m


def test_ddpg_is_a_td3_configuration_and_target_matches_hand_computation():
    seed_everything(0)
    cfg = DDPGConfig(gamma=0.9)
    assert (cfg.twin, cfg.policy_delay, cfg.target_noise) == (False, 1, 0.0)
    learner = DDPG(2, [-1.0], [1.0], cfg, actor=None)
    assert learner.name == "ddpg"
    assert len(learner.critics) == 1
    batch = _batch(gamma=0.9)
    with torch.no_grad():
        a = learner.actor_target(batch.next_obs)
        q = learner.critics_target[0](batch.next_obs, a)
    want = batch.reward + 0.9 * (1 - batch.terminated) * q
    torch.testing.assert_close(learner.td_target(batch), want)
    result = learner.update(batch)
    assert result.update_targets and "actor" in result.losses  # no delay


def test_td_target_bounds_hook_clips_the_target():
    seed_everything(0)
    learner = TD3(2, [-1.0], [1.0], TD3Config(target_noise=0.0))
    batch = _batch()
    free = learner.td_target(batch)
    lo = torch.full_like(free, float(free.median()))
    learner.td_target_bounds = lambda b: (lo, None)
    clipped = learner.td_target(batch)
    torch.testing.assert_close(clipped, torch.maximum(free, lo))
    learner.td_target_bounds = lambda b: (None, lo)
    torch.testing.assert_close(learner.td_target(batch), torch.minimum(free, lo))
    res = learner.update(batch)
    assert not res.update_targets and "actor" not in res.losses  # policy_delay = 2: critic only


class _LinearQ(torch.nn.Module):
    """Q(s, a) = sign · 5 a: the best action is the Box edge a = sign."""

    def __init__(self) -> None:
        super().__init__()
        self.sign = 1.0
        self.slope = torch.nn.Parameter(torch.tensor(5.0), requires_grad=False)

    def forward(self, obs, action):
        return self.sign * self.slope * action.squeeze(-1) + 0.0 * obs.sum(-1)


def _follow_flipped_critic(rho: float) -> float:
    """Saturate the actor at +1 on a fixed critic, flip the critic; the action 500 steps later."""
    torch.manual_seed(0)
    learner = TD3(2, [-1.0], [1.0], TD3Config(hidden=(16,), twin=False, actor_lr=1e-2,
                                             preactivation_penalty=rho),
                  critics=[_LinearQ()])
    obs = torch.zeros(8, 2)
    for _ in range(1500):
        loss = learner._actor_loss(obs)
        learner.actor_opt.zero_grad()
        loss.backward()
        learner.actor_opt.step()
    learner.critics[0].sign = -1.0
    for _ in range(500):
        loss = learner._actor_loss(obs)
        learner.actor_opt.zero_grad()
        loss.backward()
        learner.actor_opt.step()
    with torch.no_grad():
        return float(learner.actor(obs[:1])[0, 0])


def test_preactivation_penalty_keeps_the_actor_able_to_follow_the_critic():
    """Ground truth: after the flip Q's best action is −1; only the unsaturated actor gets there."""
    plain, penalised = _follow_flipped_critic(0.0), _follow_flipped_critic(0.01)
    assert plain > 0.9, f"without the penalty the saturated actor should stay near +1, got {plain}"
    assert penalised < -0.9, f"with the penalty the actor should follow to -1, got {penalised}"
    with pytest.raises(ValueError, match="preactivation_penalty"):
        TD3Config(preactivation_penalty=-1.0)
    with pytest.raises(TypeError, match="preactivation"):
        TD3(2, [-1.0], [1.0], TD3Config(preactivation_penalty=0.01),
            actor=torch.nn.Linear(2, 1))


def _reference_update(learner, batch):
    """TD3's update as written before issue 26: the actor's loss backpropagates into the
    critics too (their weight gradients computed, then discarded by the next critic step)."""
    y = learner.td_target(batch)
    qs = [c(batch.obs, batch.action) for c in learner.critics]
    loss = sum((batch.weights * (q - y) ** 2).mean() for q in qs)
    learner.critic_opt.zero_grad(set_to_none=True)
    loss.backward()
    learner.critic_opt.step()
    critic_grads = [p.grad.clone() for p in learner.critics.parameters()]
    actor_loss = learner._actor_loss(batch.obs)
    learner.actor_opt.zero_grad(set_to_none=True)
    actor_loss.backward()
    actor_grads = [p.grad.clone() for p in learner.actor.parameters()]
    learner.actor_opt.step()
    return critic_grads, actor_grads


@pytest.mark.parametrize("recurrent", [False, True], ids=["mlp", "lstm"])
def test_the_frozen_critic_actor_step_equals_the_full_backward_bit_for_bit(recurrent):
    import copy

    from precise_insert.learning.recurrent_td3 import RecurrentTD3, RecurrentTD3Config, Windows

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(400, (3,), (1,), rng=np.random.default_rng(1))
    step = np.arange(400) % 25
    buf.add_batch(rng.normal(size=(400, 3)).astype(np.float32),
                  rng.uniform(-1, 1, (400, 1)).astype(np.float32), rng.normal(size=400),
                  rng.normal(size=(400, 3)).astype(np.float32), step == 24, np.zeros(400, bool),
                  episode_id=np.arange(400) // 25, step_in_episode=step)
    cfg = RecurrentTD3Config(recurrent=recurrent, window=5, input_fc=(16,), lstm=8,
                             output_fc=(16,), hidden=(16, 16), policy_delay=1)
    ours = RecurrentTD3(3, [-1.0], [1.0], cfg)
    ref = copy.deepcopy(ours)
    for k in range(3):
        batch = buf.sample(16, seq_len=ours.seq_len)
        torch.manual_seed(k)  # the target smoothing noise
        ours.update(batch)
        if recurrent:
            s = batch.sequences
            batch = batch._replace(obs=Windows.of(s.obs, s.mask),
                                   nstep_next_obs=Windows.of(s.next_obs, s.next_mask))
        torch.manual_seed(k)
        critic_grads, actor_grads = _reference_update(ref, batch)
        for got, want in zip(ours.actor.parameters(), ref.actor.parameters(), strict=True):
            assert torch.equal(got.grad, want.grad) and torch.equal(got, want), (
                f"update {k}: the actor's gradient or weights differ from the full backward")
        for got, want in zip(ours.critics.parameters(), critic_grads, strict=True):
            assert got.requires_grad, "a critic weight stayed frozen after the actor step"
            assert torch.equal(got.grad, want), f"update {k}: the actor step changed a critic grad"
