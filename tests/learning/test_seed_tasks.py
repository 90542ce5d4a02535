"""Seed tasks on the Drake envs (training): DQfD on micro_peg demos, NAF residual on pin_header.

Fast scenario variants (50 µm standoff, 0.3 mm insertion) keep the env steps few.
"""

import math

import numpy as np
import pytest
import torch

from precise_insert.demos import (
    CONTINUOUS_ENV_ID,
    DISCRETE_ENV_ID,
    DiscreteDemonstrator,
    StageStepDemonstrator,
    make_demo_env,
    record_demonstrations,
    save_demonstrations,
)
from precise_insert.learning.checkpoint import latest_checkpoint, load_checkpoint
from precise_insert.learning.progress import read_progress
from precise_insert.learning.runs import RunSpec, build_run

FAST_PEG = ["robot.standoff=5e-5", "insertion_depth=3e-4"]
FAST_PIN = ["peg.num_pins=1", "robot.standoff=5e-5", "insertion_depth=3e-4"]

pytestmark = pytest.mark.training


def _record(env_id, scenario, overrides, demonstrator, episodes, path):
    env = make_demo_env(env_id, scenario=scenario, scenario_overrides=overrides,
                        max_episode_steps=40)
    demos = record_demonstrations(env, demonstrator, episodes=episodes, seed=3)
    env.close()
    save_demonstrations(demos, path)
    return demos


def _check_run(run, out, steps):
    torch.set_num_threads(1)
    trainer = run.trainer(out)
    counters = trainer.learn(steps)
    assert counters.steps == steps
    rows = read_progress(out / "progress.csv")
    losses = [float(v) for r in rows for v in r["losses"].split(";") if v]
    assert losses and all(math.isfinite(v) for v in losses), rows[-1]
    for module in run.learner.modules().values():
        if isinstance(module, torch.nn.Module):
            assert all(torch.isfinite(p).all() for p in module.parameters())
    assert latest_checkpoint(out) is not None, "no checkpoint written"
    fresh = build_run(run.spec)
    load_checkpoint(fresh.trainer(None), out)  # resumable: loads into a fresh build
    return rows, counters


def test_dqfd_pretrains_on_micro_peg_demonstrations_and_runs_200_steps(tmp_path):
    demos = _record(DISCRETE_ENV_ID, "micro_peg", FAST_PEG, DiscreteDemonstrator(), 4,
                    tmp_path / "peg.npz")
    spec = RunSpec(algorithm="dqfd", scenario="micro_peg", overrides=FAST_PEG, seed=0,
                   demos=str(tmp_path / "peg.npz"), max_episode_steps=40,
                   loop={"pretrain_updates": 300, "checkpoint_every": 50,
                         "learning_starts_episodes": 2})  # E_threshold 20 > this run's episodes
    run = build_run(spec)
    assert run.buffer.num_demos == demos.num_transitions
    trainer = run.trainer(None)
    trainer.pretrain()
    agree = np.mean([
        run.learner.act(demos.observations[i][None], explore=False, step=0,
                        rng=np.random.default_rng(0)) == demos.actions[i]
        for i in range(demos.num_transitions)
    ])
    print(f"DQfD greedy agreement with the micro_peg demonstrator after pretraining: {agree:.2f}")
    run = build_run(spec)
    rows, counters = _check_run(run, tmp_path / "run", 200)
    assert counters.pretrain_done == 300
    print("DQfD micro_peg episodes:", [(r["episode_length"], r["success"]) for r in rows])


def test_naf_residual_over_gmr_runs_200_steps_on_pin_header(tmp_path):
    _record(CONTINUOUS_ENV_ID, "pin_header", FAST_PIN, StageStepDemonstrator(), 2,
            tmp_path / "pin.npz")
    spec = RunSpec(algorithm="naf", scenario="pin_header", overrides=FAST_PIN, seed=0,
                   demos=str(tmp_path / "pin.npz"), max_episode_steps=40,
                   loop={"checkpoint_every": 50, "learning_starts": 32, "batch_size": 32})
    run = build_run(spec)
    rows, _ = _check_run(run, tmp_path / "run", 200)
    print("NAF pin_header episodes:", [(r["episode_length"], r["success"],
                                        r["max_radial_force"]) for r in rows])
