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


def _one_line_exit(args, code, needle, capsys):
    got = main(args)
    err = capsys.readouterr().err
    assert got == code, f"{args}: exit code {got}, want {code}; stderr {err!r}"
    assert needle in err, f"{args}: message {err!r} does not name {needle!r}"
    assert len(err.strip().splitlines()) == 1, f"{args}: not exactly one line: {err!r}"
    assert "Traceback" not in err, f"{args}: traceback on stderr"


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["demo", "--duration", "-1"], "duration"),
        (["demo", "--duration", "nan"], "duration"),
        (["demo", "--duration", "inf"], "duration"),
        (["demo", "--set", "peg.radius=nan"], "peg.radius"),
        (["demo", "--set", "seed=1.5"], "seed"),
        (["demo", "--set", "robot.kind=bogus"], "robot.kind"),
        (["demo", "--set", "hole=1"], "hole"),
        (["demo", "--set", "peg.radius"], "dotted.key=value"),
        (["demo", "--html", "/nonexistent_dir_qa/x.html"], "/nonexistent_dir_qa"),
        (["analyze", "impedance", "--k-env", "-1"], "--k-env"),
        (["analyze", "impedance", "--k-env", "nan"], "--k-env"),
        (["analyze", "design", "--k-env-max", "1"], "--k-env-max"),
        (["analyze", "impedance", "--plots", "/dev/null/plots"], "--plots"),
        (["bench", "sim", "--scenarios", "bogus"], "bogus"),
        (["bench", "sim", "--travel-factor", "nan"], "travel_factor"),
        (["bench", "controllers", "--sim-time", "inf"], "--sim-time"),
        (["bench", "controllers", "--sim-time", "nan"], "--sim-time"),
        (["bench", "controllers", "--presets", "bogus"], "bogus"),
        (["bench", "estimator", "--duration", "-1"], "--duration"),
        (["bench", "estimator", "--plot", "/nonexistent_dir_qa/f.png"], "--plot"),
        (["bench", "env", "--steps", "0"], "--steps"),
        (["bench", "env", "--variants", "bogus"], "bogus"),
        (["bench", "env", "--scenario", "micro_peg"], "do not apply"),
        (["bench", "env", "--vector-envs", "1"], "--vector-envs"),
        (["bench", "controllers", "--set", "seed=2"], "do not apply"),
        (["bench", "gmr_policy", "--episodes", "0"], "--episodes"),
        (["bench", "gmr_policy", "--scenario", "frame_insert"], "'stage'"),
        (["list", "--bogus"], "--bogus"),
        (["analyze", "bogus"], "bogus"),
    ],
)
def test_bad_options_are_one_line_with_exit_2(args, needle, capsys):
    _one_line_exit(args, 2, needle, capsys)


def test_output_path_that_is_a_directory_is_rejected_before_the_run(tmp_path, capsys):
    _one_line_exit(["demo", "--html", str(tmp_path)], 2, "is a directory", capsys)
    _one_line_exit(["bench", "estimator", "--plot", str(tmp_path)], 2, "is a directory", capsys)
    plain = tmp_path / "file.txt"
    plain.write_text("x")
    _one_line_exit(["analyze", "impedance", "--plots", str(plain)], 2, "--plots", capsys)
    assert list(tmp_path.iterdir()) == [plain], "a rejected output left files behind"


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("peg: [1, 2]\n", "mapping"),
        ("peg: 3\n", "mapping"),
        ("- 1\n- 2\n", "bad.yaml"),
        ("peg: {radius: abc}\n", "bad.yaml"),
        ("peg: [1, 2\n", "malformed at line 2"),
        ("peg:\n\tradius: 1\n", "malformed"),
        ("", "empty"),
    ],
)
def test_malformed_yaml_is_one_line(tmp_path, text, needle, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    _one_line_exit(["demo", "--scenario-file", str(path)], 2, needle, capsys)


def test_scenario_file_that_is_a_directory(tmp_path, capsys):
    _one_line_exit(["demo", "--scenario-file", str(tmp_path)], 2, "is not a file", capsys)


def test_simulator_failure_is_one_line_with_exit_1(monkeypatch, capsys):
    import precise_insert.strategies as strategies

    def failing(*_args, **_kwargs):
        raise RuntimeError("SAP solver failed to converge\nat t = 0.012 s")

    monkeypatch.setattr(strategies, "run_insertion", failing)
    _one_line_exit(["demo"], 1, "SAP solver failed to converge", capsys)


def test_non_finite_run_exits_1_with_reason(monkeypatch, capsys):
    import numpy as np

    import precise_insert.strategies as strategies

    def blown_up(scenario, **_kwargs):
        return strategies.InsertionRun(
            scenario=scenario.name,
            inserted=False,
            depth_m=0.0,
            max_contact_force_N=float("nan"),
            sim_time_s=0.01,
            wall_time_s=0.01,
            real_time_factor=1.0,
            termination="non_finite",
            t=np.zeros(0),
            X_HE=np.zeros((0, 4, 4)),
            F_E_W=np.zeros((0, 6)),
        )

    monkeypatch.setattr(strategies, "run_insertion", blown_up)
    code = main(["demo", "--json"])
    out, err = capsys.readouterr()
    assert code == 1, f"a non-finite run must exit 1, got {code}"
    assert "non-finite" in err and len(err.strip().splitlines()) == 1, err
    result = json.loads(out)  # strict JSON: NaN became null
    assert result["termination"] == "non_finite" and result["max_contact_force_N"] is None


def test_unexpected_exception_is_one_line_with_exit_1(monkeypatch, capsys):
    import precise_insert.strategies as strategies

    def buggy(*_args, **_kwargs):
        raise KeyError("internal slip")

    monkeypatch.setattr(strategies, "run_insertion", buggy)
    _one_line_exit(["demo"], 1, "internal error: KeyError", capsys)


def test_gmr_benchmark_checks_output_paths_before_running(capsys, tmp_path):
    code = main(["bench", "gmr_policy", "--save-policy", str(tmp_path / "no" / "p.npz")])
    assert code == 2
    assert "--save-policy" in capsys.readouterr().err
    assert not (tmp_path / "no").exists(), "the benchmark created the missing folder"


def test_analyze_arm_target_without_scenario_picks_an_arm_preset_and_says_so(capsys):
    assert main(["analyze", "impedance", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scenario"] == "shaft_bearing", out["scenario"]
    assert "no --scenario given" in out["note"] and "frame_insert" in out["note"], out["note"]
    # An explicit stage scenario is still refused with the reason.
    _one_line_exit(["analyze", "impedance", "--scenario", "micro_peg"], 2, "does not drive", capsys)
