"""The precise-insert CLI: JSON keys, one-line errors and exit codes."""

import json
import subprocess
import sys

import pytest

from precise_insert.cli import main


def _cli(*args):
    proc = subprocess.run(
        [sys.executable, "-m", "precise_insert.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
    )
    return proc.returncode, proc.stdout, proc.stderr


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["demo", "--scenario", "nope"], "unknown scenario preset 'nope'"),
        (["demo", "--set", "hole.bogus=1"], "unknown scenario key 'hole.bogus'"),
        (["demo", "--set", "hole.clearance=-1"], "hole.clearance"),
        (["demo", "--set", "peg.radius=abc"], "peg.radius"),
        (["demo", "--scenario-file", "/no/such/file.yaml"], "/no/such/file.yaml"),
        (["demo", "--seed", "-3"], "--seed"),
        (["demo", "--seed", "x"], "--seed"),
        (["bench", "nosuch"], "nosuch"),
    ],
)
def test_errors_are_one_line_with_exit_2(args, needle, capsys):
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2, f"{args}: exit code {code}"
    assert needle in err, f"{args}: message {err!r} does not name {needle!r}"
    assert len(err.strip().splitlines()) == 1, f"{args}: not one line: {err!r}"
    assert "Traceback" not in err


def test_unknown_key_in_yaml_file(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("peg: {radius: 1.0e-3, colour: red}\n")
    assert main(["demo", "--scenario-file", str(path)]) == 2
    err = capsys.readouterr().err
    assert "colour" in err and "bad.yaml" in err


def test_list_presets_json():
    code, out, _ = _cli("list", "--json")
    assert code == 0
    assert {"micro_peg", "pin_header", "frame_insert", "peg_skill", "shaft_bearing"} <= set(
        json.loads(out)
    )


def test_demo_json_keys_and_insertion():
    code, out, err = _cli(
        "demo",
        "--scenario",
        "round_peg_20um",
        "--set",
        "pose_error.tilt=0",
        "--set",
        "pose_error.position_xy=0",
        "--json",
    )
    assert code == 0, err
    result = json.loads(out)
    for key in (
        "scenario",
        "inserted",
        "depth_m",
        "max_contact_force_N",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
    ):
        assert key in result, f"demo --json lacks {key}"
    assert result["scenario"] == "round_peg_20um"
    assert result["inserted"] is True, f"zero pose error must insert: {result}"
    assert result["depth_m"] >= 3e-3
