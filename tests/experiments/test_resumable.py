"""Trials cut short resume mid-run to the result of an uninterrupted run."""

import csv
import json

import numpy as np
import pytest
import torch

from precise_insert.experiments.action_log import ActionRecorder
from precise_insert.experiments.resumable import EpisodeRecord
from precise_insert.learning import checkpoint


def test_episode_record_restores_the_checkpoints_episodes_and_refuses_a_lost_one(tmp_path):
    record = EpisodeRecord(tmp_path / "r.json")
    for q in (0.5, float("nan"), -1.25):
        record.append(q)
    again = EpisodeRecord(tmp_path / "r.json")
    again.restore(2)  # the checkpoint holds 2 episodes; the third came after it
    assert again.entries[0] == 0.5 and np.isnan(again.entries[1]) and len(again.entries) == 2
    again.restore(0)
    assert again.entries == []
    with pytest.raises(ValueError, match="holds 3 episodes, the checkpoint 4"):
        again.restore(4)


class _Greedy:
    def epsilon(self, step):
        return 0.5

    def start_episode(self, info=None):
        pass

    def act(self, obs, *, explore, step, rng):
        return 0

    def observe(self, action, reward, info):
        pass


def test_action_recorder_restored_from_its_episodes_continues_the_same_log(tmp_path):
    rng = np.random.default_rng(3)
    steps = []  # per episode: (generator state, reward) of each step
    for ep in range(3):
        steps.append([])
        for k in range(4):
            steps[-1].append((rng.bit_generator.state, float(k - 1.5 + ep)))
            rng.random()

    def drive(recorder, episodes):
        for ep in episodes:
            recorder.start_episode()
            for k, (state, reward) in enumerate(steps[ep]):
                draw = np.random.default_rng()
                draw.bit_generator.state = state
                recorder.act(None, explore=True, step=k, rng=draw)
                recorder.observe(0, reward, {})

    full, stored = ActionRecorder(_Greedy()), []
    for ep in range(3):
        drive(full, [ep])
        stored.append(full.episode_steps(ep))  # at the episode's end, as the trial does
    assert [len(e) for e in stored] == [4, 4, 4]
    assert [s[1:] for s in full.steps] == [tuple(x) for e in stored for x in e]
    stored = stored[:2]  # the checkpoint held two episodes
    resumed = ActionRecorder(_Greedy())
    resumed.restore(json.loads(json.dumps(stored)))  # as EpisodeRecord stores them
    drive(resumed, [2])
    assert resumed.steps == full.steps
    assert resumed.write(tmp_path / "a.csv") == full.write(tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()


class _Killed(RuntimeError):
    pass


def _kill_at_checkpoint(monkeypatch, n: int | None):
    """Make the n-th resumable checkpoint (None: the final one) raise before it is written."""
    real, calls = checkpoint.save_checkpoint, []

    def save(trainer, out_dir, *, final=False):
        if final and n is None:
            raise _Killed("killed as training ended")
        if not final:
            calls.append(trainer.counters.steps)
            if len(calls) == n:
                raise _Killed(f"killed at step {trainer.counters.steps}")
        return real(trainer, out_dir, final=final)

    monkeypatch.setattr(checkpoint, "save_checkpoint", save)
    return calls


def _progress_without_timing(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k not in ("wall_s", "updates_per_s")}
                for row in csv.DictReader(f)]


def _final_weights(folder):
    return torch.load(folder / "final" / "learner.pt", weights_only=False)


def _assert_same_run(cut, whole):
    assert _progress_without_timing(cut / "progress.csv") == \
        _progress_without_timing(whole / "progress.csv"), "progress rows differ after resume"
    a, b = _final_weights(cut), _final_weights(whole)
    a.pop("__torch_rng__"), b.pop("__torch_rng__")
    _assert_equal_state(a, b, "final")


def _assert_equal_state(a, b, where):
    """Modules' and optimizers' state dicts: equal tensors, equal values, same keys."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), f"{where}: keys differ"
        for key in a:
            _assert_equal_state(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), f"{where}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_equal_state(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), f"{where} differs after resume"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


@pytest.mark.slow
@pytest.mark.parametrize("kill_at", [3, None], ids=["mid_run", "after_the_last_episode"])
def test_s004_learner_trial_killed_mid_run_resumes_to_the_uninterrupted_result(
        tmp_path, monkeypatch, kill_at):
    from precise_insert.experiments import s004

    cfg = dict(s004._QUICK, train_episodes=3, checkpoint_every=1)
    params = s004._learner_params(cfg, "qg-ddpg", 1e-3, 2, s004.BIG_MEMORY, s004.GRID_REWARD)
    for name in ("whole", "cut"):  # the sweep makes each trial's folder
        (tmp_path / name).mkdir()
    whole = s004.learner_trial(out_dir=tmp_path / "whole", seed=1, **params)
    calls = _kill_at_checkpoint(monkeypatch, kill_at)
    with pytest.raises(_Killed):
        s004.learner_trial(out_dir=tmp_path / "cut", seed=1, **params)
    assert len(calls) == (kill_at or 3), calls  # one checkpoint per training episode
    monkeypatch.undo()
    resumed = s004.learner_trial(out_dir=tmp_path / "cut", seed=1, **params)
    assert resumed == whole
    assert len(resumed["mean_q"]) == 3
    _assert_same_run(tmp_path / "cut", tmp_path / "whole")


@pytest.mark.slow
def test_s000_dqfd_trial_killed_mid_run_resumes_to_the_uninterrupted_result(
        tmp_path, monkeypatch):
    from precise_insert.experiments import s000, trials

    for name in ("demos", "whole", "cut"):
        (tmp_path / name).mkdir()
    demos = trials.record_demos(out_dir=tmp_path / "demos", seed=100, kind="discrete",
                                scenario=s000.TASK, overrides=list(s000.FAST), episodes=2,
                                max_steps=6)["path"]
    params = dict(demos=demos, overrides=list(s000.FAST), steps=24, pretrain_updates=10,
                  max_steps=6, eval_episodes=1, e_threshold=1, checkpoint_every=1,
                  learner={"epsilon_start": 1.0, "epsilon_end": 0.1, "epsilon_steps": 20})
    whole = trials.train_dqfd(out_dir=tmp_path / "whole", seed=2, **params)
    assert whole["updates"] > whole["pretrain_updates"], "no interaction update: a weak check"
    _kill_at_checkpoint(monkeypatch, 3)
    with pytest.raises(_Killed):
        trials.train_dqfd(out_dir=tmp_path / "cut", seed=2, **params)
    monkeypatch.undo()
    resumed = trials.train_dqfd(out_dir=tmp_path / "cut", seed=2, **params)
    assert resumed == whole
    assert (tmp_path / "cut" / "actions.csv").read_text() == \
        (tmp_path / "whole" / "actions.csv").read_text(), "action log differs after resume"
    _assert_same_run(tmp_path / "cut", tmp_path / "whole")


@pytest.mark.slow
def test_s004_learner_trial_cut_in_its_tests_resumes_from_final_without_training_again(
        tmp_path, monkeypatch):
    from precise_insert.experiments import s004
    from precise_insert.learning import core, rollout

    cfg = dict(s004._QUICK, train_episodes=2, checkpoint_every=1)
    params = s004._learner_params(cfg, "qg-ddpg", 1e-3, 2, s004.BIG_MEMORY, s004.GRID_REWARD)
    for name in ("whole", "cut"):
        (tmp_path / name).mkdir()
    whole = s004.learner_trial(out_dir=tmp_path / "whole", seed=1, **params)

    def killed_test(*args, **kwargs):
        raise _Killed("killed in the tests")

    with monkeypatch.context() as m:
        m.setattr(rollout, "evaluate", killed_test)
        with pytest.raises(_Killed):
            s004.learner_trial(out_dir=tmp_path / "cut", seed=1, **params)
    assert (tmp_path / "cut" / "final" / "state.json").exists(), "training did not finish"

    def no_training(self, *args, **kwargs):
        raise AssertionError("a trial whose training had finished trained again")

    monkeypatch.setattr(core.OffPolicyTrainer, "learn", no_training)
    resumed = s004.learner_trial(out_dir=tmp_path / "cut", seed=1, **params)
    assert resumed == whole
    _assert_same_run(tmp_path / "cut", tmp_path / "whole")
