"""Checkpoints: the two newest kept, a damaged one named in the error, resume falls back.

A tiny TD3 on Pendulum (16-unit networks, 50-step episodes) writes the checkpoints; the
tests then truncate or corrupt files of the run folder as a crash or a full disk would.
"""

import json

import gymnasium as gym
import pytest
import torch

from precise_insert.cli import main
from precise_insert.learning.checkpoint import (
    KEEP_CHECKPOINTS,
    CheckpointError,
    checkpoints,
    latest_checkpoint,
    load_checkpoint,
    load_learner,
)
from precise_insert.learning.core import LoopConfig, OffPolicyTrainer, seed_everything
from precise_insert.learning.replay import PrioritySpec, ReplayBuffer
from precise_insert.learning.td3 import TD3, TD3Config


def _trainer(out_dir, seed=3):
    torch.set_num_threads(1)
    seeds = seed_everything(seed)
    env = gym.make("Pendulum-v1", max_episode_steps=50)
    learner = TD3(3, env.action_space.low, env.action_space.high, TD3Config(hidden=(16, 16)))
    buf = ReplayBuffer(1000, (3,), (1,), rng=seeds.buffer_rng, priority=PrioritySpec())
    loop = LoopConfig(learning_starts=40, random_steps=40, batch_size=16, checkpoint_every=50,
                      eval_every=0, eval_episodes=1)
    return OffPolicyTrainer(env, learner, buf, loop, seeds=seeds, out_dir=out_dir)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("ckpt") / "run"
    _trainer(out).learn(200)
    return out


def _copy(run, tmp_path):
    import shutil

    dst = tmp_path / "run"
    shutil.copytree(run, dst)
    return dst


def test_the_two_newest_checkpoints_are_kept(run):
    names = [p.name for p in checkpoints(run)]
    assert KEEP_CHECKPOINTS == 2 and names == ["step_000000200", "step_000000150"], names
    assert (run / "checkpoints" / "latest").read_text().strip() == names[0]
    assert not [p for p in (run / "checkpoints").iterdir() if p.name.startswith(".")]


def test_truncated_learner_pt_is_named_and_resume_falls_back(run, tmp_path):
    out = _copy(run, tmp_path)
    newest, previous = checkpoints(out)
    pt = newest / "learner.pt"
    pt.write_bytes(pt.read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="learner.pt") as err:
        load_checkpoint(_trainer(None), out, fallback=False)
    assert str(pt) in str(err.value) and "torch.load failed" in str(err.value), err.value
    with pytest.raises(CheckpointError, match="learner.pt"):  # evaluate's loader names it too
        load_learner(_trainer(None).learner, newest)
    warnings, trainer = [], _trainer(None)
    load_checkpoint(trainer, out, warn=warnings.append)
    assert trainer.counters.steps == 150, "did not resume from the previous checkpoint"
    assert len(warnings) == 1 and str(pt) in warnings[0] and str(previous) in warnings[0]


def test_half_a_state_json_is_named_and_resume_falls_back(run, tmp_path):
    out = _copy(run, tmp_path)
    newest = latest_checkpoint(out)
    state = newest / "state.json"
    text = state.read_text()
    state.write_text(text[: len(text) // 2])
    with pytest.raises(CheckpointError, match="not readable JSON") as err:
        load_checkpoint(_trainer(None), out, fallback=False)
    assert str(state) in str(err.value)
    trainer = _trainer(None)
    with pytest.warns(UserWarning, match="state.json"):
        load_checkpoint(trainer, out)
    assert trainer.counters.steps == 150


def test_a_damaged_checkpoint_leaves_the_trainer_untouched_and_all_damaged_raises(run, tmp_path):
    out = _copy(run, tmp_path)
    newest, previous = checkpoints(out)
    (newest / "replay.npz").write_bytes(b"PK\x03\x04 half")
    json_path = previous / "state.json"
    state = json.loads(json_path.read_text())
    del state["trainer"]
    json_path.write_text(json.dumps(state))
    trainer = _trainer(None)
    before = {k: v.clone() for k, v in trainer.learner.modules()["actor"].state_dict().items()}
    with pytest.raises(CheckpointError, match="replay.npz") as err:
        load_checkpoint(trainer, out)
    assert "no earlier checkpoint is readable" in str(err.value) and "'trainer'" in str(err.value)
    after = trainer.learner.modules()["actor"].state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before), "weights were half-loaded"
    assert trainer.counters.steps == 0


def test_cli_resume_warns_in_one_line_and_continues(tmp_path, capsys):
    out = tmp_path / "r"
    args = ["train", "td3", "--env", "Pendulum-v1", "--set", "learner.hidden=[8,8]",
            "--learning-starts", "40", "--batch-size", "8", "--max-episode-steps", "50",
            "--checkpoint-every", "50", "--quiet", "--out", str(out)]
    assert main([*args, "--steps", "150"]) == 0
    newest = latest_checkpoint(out)
    (newest / "learner.pt").write_bytes(b"")
    capsys.readouterr()
    assert main([*args, "--steps", "200", "--resume"]) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "warning" in line]
    assert len(lines) == 1 and str(newest / "learner.pt") in lines[0], err
    for folder in checkpoints(out):  # the damaged one was rewritten or pruned
        load_learner(TD3(3, [-2.0], [2.0], TD3Config(hidden=(8, 8))), folder)
