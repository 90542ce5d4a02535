"""`precise-insert train sb3-*` drives the stable-baselines3 runner (seed 003) through the CLI."""

import json

from precise_insert.cli import main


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
