"""The sweep runner: local pool and Ray give the same results for the same seeds."""

import importlib.util
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from precise_insert.experiments.sweep import Trial, run_sweep

sys.path.insert(0, str(Path(__file__).parent))
FN = "_trials:noisy_quadratic"


def _expected(seed, scale):
    return float(np.mean(scale * np.random.default_rng(seed).normal(size=1000) ** 2))


def _trials():
    return [Trial(f"q/seed{s}", FN, s, {"scale": 2.0}) for s in (0, 1)]


def test_local_pool_runs_each_trial_in_its_folder_with_its_seed(tmp_path):
    results = run_sweep(_trials(), out_dir=tmp_path, workers=2)
    for seed, result in zip((0, 1), results, strict=True):
        assert result["seed"] == seed and result["trial"] == f"q/seed{seed}"
        assert result["value"] == _expected(seed, 2.0), "trial did not get its own seed/params"
        stored = json.loads((tmp_path / f"q/seed{seed}" / "result.json").read_text())
        assert stored == result
        assert (tmp_path / f"q/seed{seed}" / "progress.csv").exists()


def test_finished_trials_are_not_run_again(tmp_path):
    first = run_sweep(_trials(), out_dir=tmp_path, workers=1)
    marker = tmp_path / "q/seed0" / "progress.csv"
    marker.unlink()
    again = run_sweep(_trials(), out_dir=tmp_path, workers=1)
    assert again == first and not marker.exists(), "a finished trial ran again on resume"


@pytest.mark.parametrize(
    ("trial", "match"),
    [
        (Trial("../escape", FN, 0), "trial.name"),
        (Trial("a", "no_colon", 0), "trial.fn"),
        (Trial("a", FN, -1), "trial.seed"),
        (Trial("a", "_trials:missing", 0), "no function"),
        (Trial("a", "nowhere_module:f", 0), "no module"),
    ],
)
def test_bad_trials_are_rejected_naming_the_field(tmp_path, trial, match):
    with pytest.raises(ValueError, match=match):
        run_sweep([trial], out_dir=tmp_path)


def test_duplicate_names_and_unknown_backend_are_rejected(tmp_path):
    with pytest.raises(ValueError, match="unique"):
        run_sweep([Trial("a", FN, 0), Trial("a", FN, 1)], out_dir=tmp_path)
    with pytest.raises(ValueError, match="backend"):
        run_sweep(_trials(), out_dir=tmp_path, backend="slurm")


def test_a_failing_trial_stops_the_sweep_with_its_reason(tmp_path):
    with pytest.raises(RuntimeError, match="seed 3 failed on purpose"):
        run_sweep([Trial("bad", "_trials:fails", 3)], out_dir=tmp_path, workers=1)
    assert not (tmp_path / "bad" / "result.json").exists(), "a failed trial left a result"


@pytest.mark.training
@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray extra not installed")
def test_ray_backend_gives_the_local_results(tmp_path):
    local = run_sweep(_trials(), out_dir=tmp_path / "local", workers=2)
    ray_results = run_sweep(_trials(), out_dir=tmp_path / "ray", backend="ray", workers=2)
    assert ray_results == local, f"ray {ray_results} vs local {local}"


def test_pool_workers_stop_when_the_sweep_process_is_killed(tmp_path):
    import os
    import signal
    import subprocess
    import time

    script = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
              "from precise_insert.experiments.sweep import Trial, run_sweep\n"
              f"run_sweep([Trial(f's/seed{{k}}', '_trials:sleeps', k, {{}}) for k in (0, 1)],"
              f" out_dir={str(tmp_path)!r}, workers=2)\n")
    sweep = subprocess.Popen([sys.executable, "-c", script])
    pid_files = [tmp_path / f"s/seed{k}" / "pid" for k in (0, 1)]
    deadline = time.monotonic() + 120
    while not all(p.exists() and p.read_text() for p in pid_files):
        assert sweep.poll() is None and time.monotonic() < deadline, "workers never started"
        time.sleep(0.2)
    workers = [int(p.read_text()) for p in pid_files]
    sweep.send_signal(signal.SIGKILL)
    sweep.wait()

    def alive(pid):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"  # zombies are gone

    deadline = time.monotonic() + 20
    while any(alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = [p for p in workers if alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    assert not left, f"workers {left} kept running their trials after the sweep was killed"
