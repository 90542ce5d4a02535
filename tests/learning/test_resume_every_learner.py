"""Every registered core learner: a run cut after a checkpoint and resumed equals the whole run.

The cut is an exception raised from a callback (the process state it leaves
behind is what a kill -9 leaves: the checkpoint folders on disk and a
progress.csv that goes past them; ``test_train_cli`` does the real SIGKILL
for td3). Resume builds everything afresh from ``run.json`` as ``precise-insert
train --resume`` does, and must give bitwise-equal weights and the same
deterministic progress columns.
"""

import pytest
import torch

from precise_insert.learning.checkpoint import load_checkpoint
from precise_insert.learning.progress import TIMING_COLUMNS, read_progress
from precise_insert.learning.registry import core_names
from precise_insert.learning.runs import RunSpec, build_run, read_spec, write_spec

STEPS, CUT_AFTER = 120, 70
TINY = {
    "dqfd": ("CartPole-v1", {"torso": "mlp", "mlp_hidden": [8]}, {"learning_starts_episodes": 0}),
    "naf": ("Pendulum-v1", {"hidden": [8, 8]}, {}),
    "td3": ("Pendulum-v1", {"hidden": [8, 8]}, {"random_steps": 10}),
    "td3-recurrent": ("Pendulum-v1", {"input_fc": [8], "lstm": 4, "output_fc": [8],
                                      "hidden": [8, 8, 8, 8], "window": 4},
                      {"random_steps": 10, "train_freq": 5}),
    "ddpg": ("Pendulum-v1", {"hidden": [8, 8]}, {"train_freq": 5, "gradient_steps": 2}),
    # Pendulum's rewards lie in [−16.3, 0]: the Qgraph's a-priori bounds must hold them
    "qg-ddpg": ("Pendulum-v1", {"hidden": [8, 8], "reward_range": [-17.0, 0.0]},
                {"train_freq": 5, "gradient_steps": 2}),
}


class Cut(Exception):
    """The simulated crash."""


def _spec(name: str) -> RunSpec:
    env_id, learner, loop = TINY[name]
    return RunSpec(algorithm=name, env_id=env_id, seed=3, max_episode_steps=20, buffer_size=500,
                   learner=learner, loop={"learning_starts": 20, "batch_size": 8,
                                          "checkpoint_every": 30, **loop})


def _weights(learner) -> dict:
    return {f"{m}.{k}": v.clone() for m, mod in learner.modules().items()
            if isinstance(mod, torch.nn.Module) for k, v in mod.state_dict().items()}


def _rows(out):
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS}
            for r in read_progress(out / "progress.csv")]


def test_every_core_learner_is_covered():
    assert set(TINY) == set(core_names()), "a registered learner lacks a resume test"


@pytest.mark.parametrize("name", sorted(TINY))
def test_cut_and_resume_equals_the_whole_run(tmp_path, name):
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    spec = _spec(name)
    whole.mkdir()
    cut.mkdir()
    write_spec(spec, whole)
    ref = build_run(spec)
    ref.trainer(whole, overwrite=True).learn(STEPS)

    def crash(trainer, event, data):
        if event == "episode" and trainer.counters.steps >= CUT_AFTER:
            raise Cut

    write_spec(spec, cut)
    with pytest.raises(Cut):
        build_run(spec).trainer(cut, overwrite=True, callbacks=[crash]).learn(STEPS)
    assert not (cut / "final").exists()
    again = build_run(read_spec(cut))
    trainer = again.trainer(cut, overwrite=True)
    rows = load_checkpoint(trainer, cut)
    assert 0 < trainer.counters.steps < STEPS, "resumed from a checkpoint inside the run"
    trainer.learn(STEPS, resumed_rows=rows)
    a, b = _weights(ref.learner), _weights(again.learner)
    assert a.keys() == b.keys() and a
    for key in a:
        assert torch.equal(a[key], b[key]), f"{name}: {key} differs after resume"
    assert _rows(whole) == _rows(cut), f"{name}: progress.csv differs after resume"
