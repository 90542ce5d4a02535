"""`precise-insert train sb3-*` drives the stable-baselines3 runner (seed 003) through the CLI."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch
from stable_baselines3 import SAC

from precise_insert.cli import main
from precise_insert.learning.progress import TIMING_COLUMNS, read_progress

ROOT = Path(__file__).resolve().parents[2]


def test_train_sb3_td3_writes_a_run_folder_and_resumes_to_the_new_step_count(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "sb3-td3", "--env", "Pendulum-v1", "--out", str(out), "--json",
            "--set", "learner.learning_starts=50"]
    assert main([*args, "--steps", "210"]) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["steps"] == 210 and first["algorithm"] == "sb3-td3"
    assert json.loads((out / "run.json").read_text())["algorithm"] == "sb3-td3"
    rows = (out / "progress.csv").read_text().count("\n")
    assert rows >= 2, "no episode row after a 200-step episode"
    assert main([*args, "--steps", "420", "--resume"]) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["steps"] == 420 and second["resumed"], second


def test_sb3_algorithm_rejects_options_of_the_core_learners(tmp_path, capsys):
    code = main(["train", "sb3-sac", "--steps", "5", "--out", str(tmp_path / "r"),
                 "--demos", "x.npz"])
    assert code == 2
    assert "sb3-sac takes --scenario, --set and learner.KEY=VALUE only" in capsys.readouterr().err


@pytest.mark.training
def test_sb3_sac_sigkill_then_resume_gives_the_uninterrupted_weights_and_logs(tmp_path):
    """A real SIGKILL after the first checkpoint (an episode end on Pendulum-v1), then
    ``--resume``: same final weights and the same progress and evaluation rows."""
    args = ["train", "sb3-sac", "--env", "Pendulum-v1", "--steps", "600", "--seed", "3",
            "--checkpoint-every", "100", "--eval-every", "200",
            "--set", "learner.net_arch=[16,16]", "--set", "learner.learning_starts=50",
            "--set", "learner.batch_size=16"]
    killed, ref = tmp_path / "killed", tmp_path / "ref"
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    cli = [sys.executable, "-m", "precise_insert.cli"]
    proc = subprocess.Popen([*cli, *args, "--out", str(killed)], cwd=ROOT, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240
    while (not list((killed / "checkpoints").glob("step_*")) and proc.poll() is None
           and time.monotonic() < deadline):
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, (
        f"training ended before the kill (rc {proc.returncode}): {proc.stderr.read()!r}")
    assert not (killed / "final").exists(), "killed after the end"
    for out, more in ((killed, ["--resume"]), (ref, [])):
        done = subprocess.run([*cli, *args, "--out", str(out), *more], cwd=ROOT, env=env,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
    a, b = (SAC.load(d / "final" / "model.zip", device="cpu").policy.state_dict()
            for d in (killed, ref))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), "weights differ"
    drop = lambda rows: [{k: v for k, v in r.items() if k not in TIMING_COLUMNS}  # noqa: E731
                         for r in rows]
    for name in ("progress.csv", "evaluations.csv", "evaluation_episodes.csv"):
        rows_k, rows_r = (drop(read_progress(d / name)) for d in (killed, ref))
        assert rows_r and rows_k == rows_r, f"{name} differs after SIGKILL + resume"
