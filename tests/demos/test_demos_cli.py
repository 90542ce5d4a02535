"""``precise-insert demos record|show`` and ``bench gmr_policy`` on a fast pin_header."""

import json

import numpy as np
import pytest

from precise_insert.cli import main
from precise_insert.demos import load_demonstrations

FAST = ["--set", "peg.num_pins=1", "--set", "robot.standoff=5e-5", "--set", "insertion_depth=3e-4"]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "demos.npz"
    args = ["demos", "record", "--scenario", "pin_header", *FAST, "--episodes", "2"]
    return out, args + ["--out", str(out), "--seed", "7", "--json"]


def test_record_json_summary_matches_the_file(recorded, capsys):
    out, args = recorded
    assert main(args) == 0
    result = json.loads(capsys.readouterr().out)
    demos = load_demonstrations(out)
    assert result["episodes"] == 2 and result["seed"] == 7
    assert result["env_id"] == "precise_insert/Insertion-v0"
    assert result["successes"] == int(demos.episode_success.sum()) == 2, result
    assert result["mean_steps"] == pytest.approx(float(demos.episode_lengths.mean()))
    f_r = np.hypot(demos.next_forces[:, 0], demos.next_forces[:, 1]).max()
    assert result["max_radial_force_N"] >= f_r, "summary misses the largest radial force"
    assert list(demos.episode_seeds) == [7, 8]
    assert main(["demos", "show", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "successes 2/2" in text and " N, " in text and "mN" not in text, (
        f"forces print in N (issue 27): {text}")


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        (["--episodes", "0"], "--episodes"),
        (["--env", "Skill-v0"], "--env"),
        (["--scenario", "frame_insert"], "stage"),
        (["--out", "/no/such/dir/x.npz"], "/no/such/dir"),
        (["--out", "x.txt"], ".npz"),
    ],
)
def test_bad_input_is_one_line_exit_2(extra, needle, capsys):
    args = ["demos", "record", "--scenario", "pin_header", "--out", "/tmp/unused.npz", *extra]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1, err


def test_show_of_a_corrupt_file_names_it(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    np.savez(bad, rewards=np.zeros(3))
    assert main(["demos", "show", "--out", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "missing field" in err, err


def test_bench_gmr_policy_json(recorded, capsys, tmp_path):
    out, args = recorded
    if not out.exists():
        assert main(args) == 0
        capsys.readouterr()
    policy = tmp_path / "policy.npz"
    bench = ["bench", "gmr_policy", *FAST, "--demos", str(out), "--episodes", "1"]
    assert main([*bench, "--k-max", "3", "--save-policy", str(policy), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    for key in ("scenario", "episodes", "success_rate", "mean_steps", "max_radial_force_N"):
        assert key in result, f"missing {key}"
    assert result["paper_initial_policy_steps"] == 41
    assert result["demo_episodes"] == 2 and result["episodes"] == 1
    assert 1 <= result["gmm_components"] <= 3 and len(result["bic"]) == 3
    assert result["scenario"] == "pin_header"
    assert 0.0 <= result["success_rate"] <= 1.0
    row = result["rows"][0]
    assert row["seed"] == 1000 and row["steps"] >= 1 and row["max_radial_force_N"] >= 0.0
    from precise_insert.policies.gmr import GmrPolicy

    assert GmrPolicy.load(policy).n_components == result["gmm_components"]
    assert main([*bench, "--episodes", "0"]) == 2
