"""DQfD on a small chain MDP: pretraining imitates the demonstrator, DQN then solves it."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from precise_insert.learning.core import LoopConfig, OffPolicyTrainer, seed_everything
from precise_insert.learning.dqfd import DQfD, DQfDConfig
from precise_insert.learning.replay import PrioritySpec, ReplayBuffer

N_STATES, N_ACTIONS = 6, 3


class KeyChain(gym.Env):
    """Chain of N states; in state i only action i % 3 moves on, others go back to 0.

    Reward 1 and termination on reaching the last state; truncation after 3N steps.
    Observation: one-hot state, float32.
    """

    observation_space = gym.spaces.Box(0.0, 1.0, (N_STATES,), np.float32)
    action_space = gym.spaces.Discrete(N_ACTIONS)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.i, self.t = 0, 0
        return self._obs(), {}

    def _obs(self):
        o = np.zeros(N_STATES, np.float32)
        o[self.i] = 1.0
        return o

    def step(self, action):
        self.t += 1
        self.i = self.i + 1 if int(action) == self.i % N_ACTIONS else 0
        done = self.i == N_STATES - 1
        return self._obs(), float(done), done, (not done) and self.t >= 3 * N_STATES, {
            "is_success": done
        }


def _demos(buffer, episodes=3):
    env = KeyChain()
    for e in range(episodes):
        obs, _ = env.reset(seed=e)
        rows = []
        for t in range(N_STATES):
            a = env.i % N_ACTIONS
            nxt, r, term, trunc, _ = env.step(a)
            rows.append((obs, a, r, nxt, term, trunc, t))
            obs = nxt
            if term:
                break
        o, a, r, n, te, tr, t = map(np.array, zip(*rows, strict=True))
        buffer.add_demonstrations(o, a, r, n, te, tr, episode_id=np.full(len(t), -1 - e),
                                  step_in_episode=t)


def _setup(torso, seed=0):
    torch.set_num_threads(1)
    seeds = seed_everything(seed)
    cfg = DQfDConfig(gamma=0.9, n_step=3, torso=torso, seq_len=3, mlp_hidden=(32,),
                     target_period=50, epsilon_start=0.3, epsilon_end=0.0, epsilon_steps=150)
    learner = DQfD(N_STATES, N_ACTIONS, cfg)
    buf = ReplayBuffer(2000, (N_STATES,), (), rng=seeds.buffer_rng, action_dtype=np.int64,
                       demo_capacity=64, priority=PrioritySpec(alpha=0.4, demo_bonus=1.0))
    _demos(buf)
    loop = LoopConfig(learning_starts=1, batch_size=32, pretrain_updates=400, eval_episodes=1)
    return learner, OffPolicyTrainer(KeyChain(), learner, buf, loop, seeds=seeds)


def _agreement(learner):
    env = KeyChain()
    obs, _ = env.reset(seed=0)
    history, agree = [obs], 0
    for i in range(N_STATES - 1):  # walk the demonstrator's path, query the greedy action
        window = np.stack(history[-3:]) if learner.recurrent else obs
        agree += int(np.argmax(learner.q_values(window)) == i % N_ACTIONS)
        obs, *_ = env.step(i % N_ACTIONS)
        history.append(obs)
    return agree / (N_STATES - 1)


@pytest.mark.parametrize("torso", ["mlp", "lstm"])
def test_pretraining_reproduces_demonstrator_then_dqn_solves_chain(torso):
    learner, trainer = _setup(torso)
    assert _agreement(learner) < 0.95 or torso == "mlp", "untrained net already agrees"
    trainer.pretrain()
    agree = _agreement(learner)
    assert agree >= 0.95, f"{torso}: greedy actions agree with the demonstrator on {agree:.0%}"
    trainer.learn(150)
    result = trainer.evaluate(1)
    assert result["success_rate"] == 1.0 and result["mean_steps"] == N_STATES - 1, (
        f"{torso}: greedy policy after interaction did not solve the chain: {result}"
    )


def test_margin_loss_equals_the_margin_when_q_is_flat():
    torch.set_num_threads(1)
    seed_everything(0)
    learner = DQfD(N_STATES, N_ACTIONS, DQfDConfig(torso="mlp", n_step=1, lambda_l2=0.0))
    buf = ReplayBuffer(10, (N_STATES,), (), rng=np.random.default_rng(0), action_dtype=np.int64,
                       demo_capacity=16)
    _demos(buf, episodes=1)
    batch = buf.sample(8, n_step=1)
    with torch.no_grad():  # zero the last layers: Q(s, a) = 0 for every s, a
        head = learner.q.head[1]
        for lin in (head.value[-1], head.advantage[-1]):
            lin.weight.zero_()
            lin.bias.zero_()
    q = learner.q(batch.obs).detach()
    assert torch.all(q == 0)
    margins = torch.full_like(q, 0.8).scatter_(1, batch.action[:, None].long(), 0.0)
    j_e = ((q + margins).max(1).values - q.gather(1, batch.action[:, None].long()).squeeze(1))
    np.testing.assert_allclose(j_e.numpy(), 0.8, err_msg="J_E must equal the margin at Q = 0")
    result = learner.update(batch)
    assert result.losses["j_e"] == pytest.approx(0.8, rel=1e-5), result.losses


# ---------------------------------------------------------------- E_threshold (Algorithm 3)
E_THRESHOLD = 3


def _gated_run(out_dir, steps, *, resume=False):
    """DQfD on the toy DiscreteChainEnv, 4 pretraining updates, updates gated by E_threshold."""
    from precise_insert.testing import DiscreteChainEnv

    torch.set_num_threads(1)
    seeds = seed_everything(5)
    env = DiscreteChainEnv(n_states=8, goal=5, max_episode_steps=6)
    learner = DQfD(8, 2, DQfDConfig(torso="mlp", n_step=2, mlp_hidden=(16,), epsilon_steps=50))
    buf = ReplayBuffer(500, (8,), (), rng=seeds.buffer_rng, action_dtype=np.int64,
                       demo_capacity=8, priority=PrioritySpec(alpha=0.4, demo_bonus=1.0))
    eye = np.eye(8, dtype=np.float32)
    states = np.array([0, 1, 2, 3, 4])  # the demonstrator walks right into the goal at 5
    buf.add_demonstrations(eye[states], np.ones(5, np.int64), -(states < 4).astype(float),
                           eye[states + 1], states == 4, np.zeros(5, bool),
                           episode_id=np.full(5, -1), step_in_episode=states)
    loop = LoopConfig(learning_starts=1, learning_starts_episodes=E_THRESHOLD, batch_size=4,
                      pretrain_updates=4, checkpoint_every=1)
    trainer = OffPolicyTrainer(env, learner, buf, loop, seeds=seeds, out_dir=out_dir)
    rows = None
    if resume:
        from precise_insert.learning.checkpoint import load_checkpoint

        rows = load_checkpoint(trainer, out_dir)
    trainer.learn(steps, resumed_rows=rows)
    return trainer


def test_no_update_before_episode_e_threshold_plus_one_and_resume_keeps_the_gate(tmp_path):
    from precise_insert.learning.progress import read_progress

    full = _gated_run(tmp_path / "full", 40)
    rows = read_progress(tmp_path / "full/progress.csv")
    updates = [int(r["updates"]) for r in rows]
    assert len(rows) > E_THRESHOLD + 1, f"need more than {E_THRESHOLD + 1} episodes, got {rows}"
    # pretraining is not gated: its 4 updates come first; episodes 1..E_threshold add none
    assert updates[:E_THRESHOLD] == [4] * E_THRESHOLD, (
        f"updates at the ends of episodes 1..{E_THRESHOLD}: {updates[:E_THRESHOLD]} "
        f"(only the 4 pretraining updates may have happened)")
    # from episode E_threshold + 1 on: one update per env step (train_freq 1, learning_starts 1)
    lengths = [int(r["episode_length"]) for r in rows]
    for k in range(E_THRESHOLD, len(rows)):
        assert updates[k] - updates[k - 1] == lengths[k], (
            f"episode {k + 1}: {updates[k] - updates[k - 1]} updates in {lengths[k]} steps")
    # resume from the checkpoint after episode 2 (inside the gate): the same run follows
    ends = np.cumsum(lengths)
    _gated_run(tmp_path / "cut", int(ends[1]) + 1)  # stops in episode 3, latest = after ep. 2
    resumed = _gated_run(tmp_path / "cut", 40, resume=True)
    assert resumed.counters.updates == full.counters.updates, (
        f"{resumed.counters.updates} updates after resuming vs {full.counters.updates}")
    for name, p in full.learner.q.state_dict().items():
        assert torch.equal(p, resumed.learner.q.state_dict()[name]), f"weights {name} differ"
    with pytest.raises(ValueError, match="learning_starts_episodes"):
        LoopConfig(learning_starts_episodes=-1)


def test_train_dqfd_defaults_to_seed_000_e_threshold_and_takes_an_override():
    from precise_insert.learning.runs import RunSpec, build_run

    run = build_run(RunSpec(algorithm="dqfd", max_episode_steps=3), with_buffer=False)
    assert run.loop.learning_starts_episodes == 20, "seed 000: E_threshold = 20"
    run.env.close()
    run = build_run(RunSpec(algorithm="dqfd", max_episode_steps=3,
                            loop={"learning_starts_episodes": 0}), with_buffer=False)
    assert run.loop.learning_starts_episodes == 0
    run.env.close()


@pytest.mark.parametrize("total", [1, 2, 10, 400, 500, 2001])
@pytest.mark.parametrize("fraction", [0.5, 0.8, 1.0])
def test_epsilon_steps_for_reaches_the_final_epsilon_by_the_runs_last_step(total, fraction):
    from precise_insert.learning.dqfd import epsilon_steps_for

    n = epsilon_steps_for(total, fraction)
    learner = DQfD(3, 5, DQfDConfig(torso="mlp", mlp_hidden=(8,), epsilon_steps=n))
    if total > 1:
        assert learner.epsilon(0) == pytest.approx(1.0)
    assert learner.epsilon(total - 1) == pytest.approx(0.1)  # the learner sees steps 0..T-1
    assert 0 <= n <= total - 1


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_epsilon_steps_for_refuses_a_bad_budget(bad):
    from precise_insert.learning.dqfd import epsilon_steps_for

    with pytest.raises(ValueError, match="total_steps"):
        epsilon_steps_for(bad)
    with pytest.raises(ValueError, match="fraction"):
        epsilon_steps_for(100, 0.0)


@pytest.mark.parametrize("double_q", [True, False])
def test_bootstrap_is_double_dqn_or_dqn_max_as_configured(double_q):
    """y1 = r + γ(1 − d)·V(s'), V by its formula, on a target net unlike the online one."""
    torch.set_num_threads(1)
    seed_everything(3)
    cfg = DQfDConfig(torso="mlp", n_step=1, lambda_e=0.0, lambda_l2=0.0, gamma=0.7,
                     mlp_hidden=(8,), double_q=double_q, lr=1e-12)
    learner = DQfD(N_STATES, N_ACTIONS, cfg)
    with torch.no_grad():  # a target net unlike the online one: the two rules then differ
        for p in learner.q_target.parameters():
            p.add_(torch.randn_like(p))
    buf = ReplayBuffer(10, (N_STATES,), (), rng=np.random.default_rng(0), action_dtype=np.int64,
                       demo_capacity=16)
    _demos(buf, episodes=1)
    batch = buf.sample(8, n_step=1)
    with torch.no_grad():
        q_next, q_next_target = learner.q(batch.next_obs), learner.q_target(batch.next_obs)
        double = q_next_target.gather(1, q_next.argmax(1, keepdim=True)).squeeze(1)
        plain = q_next_target.max(1).values
        q_sa = learner.q(batch.obs).gather(1, batch.action[:, None].long()).squeeze(1)
    assert not torch.allclose(double, plain), "test net too tame: both rules agree"
    value = double if double_q else plain
    y1 = batch.reward + 0.7 * (1.0 - batch.terminated) * value
    td = learner.update(batch).td_errors
    np.testing.assert_allclose(td, (q_sa - y1).numpy(), rtol=1e-5, atol=1e-6,
                               err_msg=f"double_q={double_q}: TD error not against its target")


def test_double_q_must_be_a_bool():
    with pytest.raises(TypeError, match="double_q"):
        DQfDConfig(double_q="no")
