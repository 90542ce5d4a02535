"""``precise-insert train/evaluate``: SIGKILL + resume equals an uninterrupted run; errors exit 2.

The run-based tests are ``training`` (several CLI processes, each importing torch and pydrake).
"""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from precise_insert.learning.progress import TIMING_COLUMNS, read_progress

ROOT = Path(__file__).resolve().parents[2]
TINY = ["train", "td3", "--env", "Pendulum-v1", "--learner-set", "hidden=[16,16]",
        "--batch-size", "16", "--learning-starts", "50", "--max-episode-steps", "50",
        "--checkpoint-every", "100", "--seed", "7"]
STEPS = ["--steps", "500"]


def _env():
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    env.pop("PRECISE_INSERT_DEBUG", None)
    return env


def _cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "precise_insert.cli", *args], cwd=ROOT,
                          env=_env(), capture_output=True, text=True, timeout=timeout)


def _weights(run_dir):
    tensors = torch.load(Path(run_dir) / "final" / "learner.pt", weights_only=False)
    return {f"{m}.{k}": v for m, sd in tensors.items() if m in ("actor", "critics")
            for k, v in sd.items()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("train_cli")
    killed, ref = base / "killed", base / "ref"
    proc = subprocess.Popen([sys.executable, "-m", "precise_insert.cli", *TINY, *STEPS,
                             "--out", str(killed)], cwd=ROOT, env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    latest = killed / "checkpoints" / "latest"
    deadline = time.monotonic() + 240
    while not latest.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL, (
        f"training ended before the kill (rc {proc.returncode}): {proc.stderr.read()!r}"
    )
    assert not (killed / "final").exists()
    resumed = _cli(*TINY, *STEPS, "--out", str(killed), "--resume", "--json")
    assert resumed.returncode == 0, resumed.stderr
    reference = _cli(*TINY, *STEPS, "--out", str(ref), "--json")
    assert reference.returncode == 0, reference.stderr
    return killed, ref


@pytest.mark.training
def test_sigkill_then_resume_gives_the_uninterrupted_weights_and_log(runs):
    killed, ref = runs
    wk, wr = _weights(killed), _weights(ref)
    assert wk.keys() == wr.keys() and wk
    for k in wk:
        assert torch.equal(wk[k], wr[k]), f"{k} differs after SIGKILL + resume"
    drop = lambda rows: [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]  # noqa: E731
    rows_k, rows_r = drop(read_progress(killed / "progress.csv")), drop(
        read_progress(ref / "progress.csv"))
    assert len(rows_r) == 10 and rows_k == rows_r, "progress.csv differs after resume"


@pytest.mark.training
def test_evaluate_prints_the_per_episode_table(runs):
    import json

    _, ref = runs
    out = _cli("evaluate", str(ref), "--episodes", "2", "--json")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert len(result["episodes"]) == 2 and result["mean_steps"] == 50.0, result
    assert result["algorithm"] == "td3" and result["weights"].endswith("final")


@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "sac", "--steps", "5", "--out", "{new}"], "unknown algorithm 'sac'"),
        (["evaluate", "{new}"], "holds no training run"),
    ],
)
def test_cli_errors_without_a_run(tmp_path, args, message):
    args = [a.format(new=tmp_path / "new") for a in args]
    out = _cli(*args)
    assert out.returncode == 2, (out.returncode, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr


@pytest.mark.training
@pytest.mark.parametrize(
    "args, message",
    [
        (["train", "td3", "--env", "Pendulum-v1", "--steps", "5", "--out", "{ref}"],
         "exists; pass --resume"),
        (["train", "naf", "--steps", "5", "--out", "{ref}", "--resume"],
         "is of algorithm 'td3', not 'naf'"),
        (["train", "td3", "--env", "MountainCarContinuous-v0", "--steps", "600", "--out",
          "{ref}", "--resume"], "checkpoint observation size (3,) differs from the env's (2,)"),
    ],
)
def test_cli_errors_are_one_line_with_exit_code_2(runs, tmp_path, args, message):
    _, ref = runs
    args = [a.format(ref=ref, new=tmp_path / "new") for a in args]
    out = _cli(*args)
    assert out.returncode == 2, (out.returncode, out.stderr)
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], out.stderr
