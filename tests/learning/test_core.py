"""The off-policy core: seeding (bitwise), NaN stop, residual actions, targets, callbacks."""

import gymnasium as gym
import numpy as np
import pytest
import torch

from precise_insert.learning.checkpoint import latest_checkpoint, load_checkpoint, read_state
from precise_insert.learning.core import (
    LoopConfig,
    NonFiniteLossError,
    OffPolicyTrainer,
    TargetSpec,
    UpdateResult,
    seed_everything,
    update_targets,
)
from precise_insert.learning.progress import TIMING_COLUMNS, read_progress
from precise_insert.learning.replay import PrioritySpec, ReplayBuffer
from precise_insert.learning.td3 import TD3, TD3Config


def _tiny_run(out_dir, steps=160, seed=3, learner_cls=TD3, checkpoint_every=0):
    torch.set_num_threads(1)
    seeds = seed_everything(seed)
    env = gym.make("Pendulum-v1", max_episode_steps=50)
    learner = learner_cls(3, env.action_space.low, env.action_space.high,
                          TD3Config(hidden=(16, 16)))
    buf = ReplayBuffer(1000, (3,), (1,), rng=seeds.buffer_rng, priority=PrioritySpec())
    loop = LoopConfig(learning_starts=40, random_steps=40, batch_size=16,
                      checkpoint_every=checkpoint_every, eval_every=100, eval_episodes=1)
    trainer = OffPolicyTrainer(env, learner, buf, loop, seeds=seeds, out_dir=out_dir)
    trainer.learn(steps)
    return trainer


def _weights(learner):
    return {f"{m}.{k}": v.clone() for m, mod in learner.modules().items()
            if isinstance(mod, torch.nn.Module) for k, v in mod.state_dict().items()}


def _deterministic_rows(path):
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in read_progress(path)]


def test_same_seed_gives_bitwise_identical_weights_and_logs(tmp_path):
    a = _tiny_run(tmp_path / "a")
    b = _tiny_run(tmp_path / "b")
    wa, wb = _weights(a.learner), _weights(b.learner)
    assert wa.keys() == wb.keys()
    for k in wa:
        assert torch.equal(wa[k], wb[k]), f"weights {k} differ between two runs of one seed"
    rows_a, rows_b = _deterministic_rows(tmp_path / "a/progress.csv"), _deterministic_rows(
        tmp_path / "b/progress.csv")
    assert len(rows_a) >= 3 and rows_a == rows_b, "progress.csv differs between two runs"
    assert rows_a[-1]["eval_return"] != "", "evaluation did not run"
    c = _tiny_run(tmp_path / "c", steps=60, seed=4)
    wb2 = _weights(_tiny_run(tmp_path / "d", steps=60, seed=3).learner)
    wc = _weights(c.learner)
    assert not all(torch.equal(wb2[k], wc[k]) for k in wc), "another seed gave the same weights"


class _NanAfter(TD3):
    """TD3 whose critic loss reads NaN from its 150th update on (a diverging run)."""

    def update(self, batch):
        result = super().update(batch)
        if self._critic_updates >= 150:
            result.losses["critic"] = float("nan")
        return result


def test_nan_loss_stops_training_and_keeps_the_last_checkpoint(tmp_path):
    with pytest.raises(NonFiniteLossError, match="loss 'critic' of td3 is nan at update 150"):
        _tiny_run(tmp_path, steps=400, learner_cls=_NanAfter, checkpoint_every=50)
    folder = latest_checkpoint(tmp_path)
    assert folder is not None and folder.name == "step_000000150", folder
    state = read_state(folder)
    assert state["trainer"]["counters"]["steps"] == 150
    # the checkpoint loads into a fresh trainer of the same shape
    seeds = seed_everything(0)
    env = gym.make("Pendulum-v1", max_episode_steps=50)
    learner = TD3(3, env.action_space.low, env.action_space.high, TD3Config(hidden=(16, 16)))
    buf = ReplayBuffer(1000, (3,), (1,), rng=seeds.buffer_rng, priority=PrioritySpec())
    trainer = OffPolicyTrainer(env, learner, buf, LoopConfig(), seeds=seeds)
    load_checkpoint(trainer, tmp_path)
    assert trainer.counters.steps == 150 and len(buf) == 150
    assert not (tmp_path / "final").exists(), "a failed run must not write final/"


class _BaseEnv(gym.Env):
    """1-D env with an absolute action; info carries a base action; logs what it received."""

    observation_space = gym.spaces.Box(-1, 1, (1,), np.float32)
    action_space = gym.spaces.Box(-1, 1, (1,), np.float32)

    def __init__(self):
        self.received = []

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, np.float32), {"base_action": np.array([0.25], np.float32)}

    def step(self, action):
        self.received.append(np.asarray(action, np.float32).copy())
        self.t += 1
        base = np.array([0.25 - 0.01 * self.t], np.float32)
        return np.zeros(1, np.float32), 0.0, False, self.t >= 5, {"base_action": base}


def test_residual_learner_stores_the_residual_and_sends_base_plus_residual():
    seeds = seed_everything(0)
    env = _BaseEnv()
    learner = TD3(2, [-0.5], [0.5], TD3Config(hidden=(8,)))
    buf = ReplayBuffer(100, (2,), (1,), rng=seeds.buffer_rng)
    loop = LoopConfig(learning_starts=1000, residual_add=True, base_in_obs=True)
    OffPolicyTrainer(env, learner, buf, loop, seeds=seeds).learn(10)
    stored = buf.data["action"][:10, 0]
    bases = buf.data["obs"][:10, 1]  # the base action appended to the observation
    sent = np.array(env.received)[:, 0]
    np.testing.assert_allclose(sent, stored + bases, rtol=1e-6)
    np.testing.assert_allclose(bases[:5], [0.25, 0.24, 0.23, 0.22, 0.21], rtol=1e-6)


def test_hard_and_polyak_target_updates():
    online, target = torch.nn.Linear(2, 2), torch.nn.Linear(2, 2)
    t0 = {k: v.clone() for k, v in target.state_dict().items()}
    update_targets([(online, target)], TargetSpec("hard", period=3), 2)
    assert all(torch.equal(target.state_dict()[k], t0[k]) for k in t0), "copied before τ updates"
    update_targets([(online, target)], TargetSpec("hard", period=3), 3)
    assert all(torch.equal(target.state_dict()[k], v) for k, v in online.state_dict().items())
    target2 = torch.nn.Linear(2, 2)
    before = target2.weight.detach().clone()
    update_targets([(online, target2)], TargetSpec("polyak", tau=0.1), 1)
    torch.testing.assert_close(target2.weight, 0.9 * before + 0.1 * online.weight)
    with pytest.raises(ValueError, match="tau"):
        TargetSpec("polyak", tau=0.0)


def test_callback_stops_training_early_and_bad_loop_config_is_rejected():
    seeds = seed_everything(0)
    env = _BaseEnv()
    learner = TD3(1, [-1.0], [1.0], TD3Config(hidden=(8,)))
    buf = ReplayBuffer(100, (1,), (1,), rng=seeds.buffer_rng)
    seen = []

    def stop_after_two(trainer, event, row):
        seen.append(event)
        return trainer.counters.episodes < 2

    loop = LoopConfig(learning_starts=1000)
    trainer = OffPolicyTrainer(env, learner, buf, loop, seeds=seeds, callbacks=[stop_after_two])
    trainer.learn(100)
    assert trainer.counters.episodes == 2 and trainer.counters.steps == 10, trainer.counters
    with pytest.raises(ValueError, match="train_freq"):
        LoopConfig(train_freq=0)
    with pytest.raises(ValueError, match="beta0"):
        LoopConfig(beta0=1.5)


class _Recorder(TD3):
    def update(self, batch):
        self.seen = getattr(self, "seen", []) + [batch.indices.copy()]
        return UpdateResult({"x": 0.0}, td_errors=np.zeros(batch.indices.shape[0]))


def test_learning_starts_train_freq_and_gradient_steps():
    seeds = seed_everything(0)
    env = _BaseEnv()
    learner = _Recorder(1, [-1.0], [1.0], TD3Config(hidden=(8,)))
    buf = ReplayBuffer(100, (1,), (1,), rng=seeds.buffer_rng)
    loop = LoopConfig(learning_starts=6, train_freq=3, gradient_steps=2, batch_size=4)
    trainer = OffPolicyTrainer(env, learner, buf, loop, seeds=seeds)
    trainer.learn(20)
    # updates at steps 6, 9, 12, 15, 18: two each
    assert trainer.counters.updates == 10 and len(learner.seen) == 10
