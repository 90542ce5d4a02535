"""``precise-insert train``: the issue-10 algorithms are listed and their settings validated."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from precise_insert.learning.runs import ALGORITHMS, RunSpec, build_run

ROOT = Path(__file__).resolve().parents[2]


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "precise_insert.cli", *args], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300)


def test_help_lists_every_algorithm():
    out = _cli("train", "--help")
    assert out.returncode == 0, out.stderr
    for name in ALGORITHMS:
        assert name in out.stdout, f"{name!r} missing from train --help"
    assert {"td3-recurrent", "ddpg", "qg-ddpg"} <= set(ALGORITHMS)


@pytest.mark.parametrize("args, message", [
    (["qg-ddpg", "--set", "learner.nope=1"], "unknown QGDDPGConfig settings ['nope']"),
    (["ddpg", "--set", "learner.twin=true"], "ddpg fixes ['twin']"),
    (["td3-recurrent", "--set", "learner.window=0"], "window must be an integer >= 1"),
])
def test_bad_learner_settings_are_one_line_errors(tmp_path, args, message):
    out = _cli("train", *args, "--steps", "5", "--out", str(tmp_path / "run"))
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1 and message in lines[0], out.stderr


def test_seed_defaults_reach_the_learner_and_the_replay():
    run = build_run(RunSpec(algorithm="qg-ddpg", learner={"critic_lr": 1e-2}), with_buffer=True)
    cfg = run.learner.cfg
    assert (cfg.hidden, cfg.critic_lr, cfg.actor_lr, cfg.tau, cfg.twin) == (
        (100, 100), 1e-2, 1e-4, 1.0, False)
    assert run.buffer.capacity == 300 and "graph_edge" in run.buffer.extra_names
    assert (run.loop.train_freq, run.loop.gradient_steps) == (20, 10)
    env = run.env.unwrapped
    assert env.config.base_policy == "hybrid" and env.config.success_reward == 0.0
    assert run.env.action_space.shape == (2,)
