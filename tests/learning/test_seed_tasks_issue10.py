"""Seed tasks of issue 10 on the Drake envs (training): recurrent TD3 on frame_insert, QG-DDPG on
shaft_bearing. A few hundred steps each: finite losses, finite actions, a resumable checkpoint.
"""

import math

import numpy as np
import pytest
import torch

from precise_insert.learning.checkpoint import latest_checkpoint, load_checkpoint
from precise_insert.learning.progress import read_progress
from precise_insert.learning.runs import RunSpec, build_run

pytestmark = pytest.mark.training


def _check_run(spec, out, steps):
    torch.set_num_threads(1)
    run = build_run(spec)
    counters = run.trainer(out).learn(steps)
    assert counters.steps == steps and counters.updates > 0, counters
    rows = read_progress(out / "progress.csv")
    losses = [float(v) for r in rows for v in r["losses"].split(";") if v]
    assert losses and all(math.isfinite(v) for v in losses), rows[-1]
    n = len(run.buffer)
    assert np.isfinite(run.buffer.data["action"][:n]).all(), "NaN or inf in stored actions"
    for module in run.learner.modules().values():
        if isinstance(module, torch.nn.Module):
            assert all(torch.isfinite(p).all() for p in module.parameters())
    assert latest_checkpoint(out) is not None, "no checkpoint written"
    fresh = build_run(spec)
    load_checkpoint(fresh.trainer(None), out)  # resumable: loads into a fresh build
    return run, fresh, rows


def test_recurrent_td3_runs_200_steps_on_frame_insert_blend(tmp_path):
    spec = RunSpec(algorithm="td3-recurrent", seed=0,
                   loop={"checkpoint_every": 100, "learning_starts": 64, "random_steps": 64})
    run, _, rows = _check_run(spec, tmp_path / "run", 200)
    assert run.learner.seq_len == 20
    print("td3-recurrent frame_insert episodes:", [(r["episode_length"], r["success"])
                                                   for r in rows])


def test_qg_ddpg_runs_200_steps_on_shaft_bearing_hybrid(tmp_path):
    spec = RunSpec(algorithm="qg-ddpg", seed=0, max_episode_steps=100,
                   loop={"checkpoint_every": 100})
    run, fresh, rows = _check_run(spec, tmp_path / "run", 200)
    assert run.buffer.capacity == 300 and run.learner.graph.num_edges >= 400
    ids = np.arange(fresh.learner.graph.num_edges)
    assert np.array_equal(fresh.learner.graph.bounds(ids)[0], run.learner.graph.bounds(ids)[0])
    print("qg-ddpg shaft_bearing episodes:", [(r["episode_length"], r["success"])
                                              for r in rows])
