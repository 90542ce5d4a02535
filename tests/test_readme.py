"""The README's Python example runs and does what its comments say."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_starts_with_two_setup_commands():
    text = README.read_text()
    block = re.search(r"```bash\n(.*?)```", text, re.S).group(1).strip().splitlines()
    assert len(block) == 2, f"README must open with exactly two commands, got {block}"
    assert "precise-insert demo" in block[0] and "pytest" in block[1]


def test_readme_python_example_runs():
    code = re.search(r"```python\n(.*?)```", README.read_text(), re.S).group(1)
    assert len(code.strip().splitlines()) <= 16
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    depth = float(re.search(r"top face \[m\]: ([-0-9.e]+)", out.stdout).group(1))
    assert abs(depth - 0.8e-3) < 20e-6, f"example peg should sit 0.8 mm deep, got {depth} m"


def test_readme_env_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) >= 2, "README lost its environment example"
    out = subprocess.run(
        [sys.executable, "-c", blocks[1]], capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr
    base = [float(v) for v in re.findall(r"[-0-9.e]+", out.stdout.strip().strip("[]"))]
    assert len(base) == 3, f"base action should be a 3-vector, got {out.stdout!r}"


@pytest.mark.training
def test_readme_learner_example_trains_and_writes_its_run_folder(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) >= 3, "README lost its learner example"
    out = subprocess.run(
        [sys.executable, "-c", blocks[2]], capture_output=True, text=True, timeout=900,
        cwd=tmp_path,
    )
    assert out.returncode == 0, out.stderr
    mean_return = float(re.search(r"mean return: ([-0-9.e]+)", out.stdout).group(1))
    # Pendulum's return per 200-step episode lies in [-16.3·200, 0].
    assert -3300 < mean_return <= 0, f"implausible Pendulum return {mean_return}"
    run_dir = tmp_path / "runs" / "td3_pendulum"
    assert (run_dir / "progress.csv").exists() and (run_dir / "final").is_dir()
