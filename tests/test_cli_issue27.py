"""Issue 27: help shows defaults, budgets are honoured or refused, progress on
stderr (off with --json/--quiet), outputs say what they mean, no debris."""

import json
import subprocess
import sys

import pytest

from precise_insert.cli import build_parser, main

TINY_TD3 = ["train", "td3", "--env", "Pendulum-v1", "--steps", "210",
            "--set", "learner.hidden=[8,8]", "--learning-starts", "200"]


def _cli(*args, cwd=None):
    proc = subprocess.run([sys.executable, "-m", "precise_insert.cli", *args],
                          capture_output=True, text=True, timeout=300, cwd=cwd)
    return proc.returncode, proc.stdout, proc.stderr


def _help(*words) -> str:
    parser = build_parser()
    for w in words:
        action = next(a for a in parser._actions if isinstance(a.choices, dict))
        parser = action.choices[w]
    return " ".join(parser.format_help().split())  # unwrapped


@pytest.mark.parametrize(
    ("words", "needle"),
    [
        (["evaluate"], "--episodes EPISODES evaluation episodes (default: 5)"),
        (["analyze"], "(default: 40)"),
        (["train"], "(default: min(8000, --steps) with --demos, else 0)"),
        (["demos"], "episodes to record (default: 4)"),
        (["bench", "controllers"], "(default: 0.3)"),
    ],
)
def test_help_shows_defaults(words, needle):
    text = _help(*words)
    assert needle in text, f"`{' '.join(words)} --help` does not show {needle!r}: {text}"


def test_top_level_help_lists_all_nine_algorithms():
    from precise_insert.learning.runs import ALGORITHMS
    from precise_insert.learning.sb3_config import ALGORITHMS as SB3

    text = build_parser().format_help().replace("\n", "").replace(" ", "")
    missing = [a for a in (*ALGORITHMS, *SB3) if a not in text]
    assert len((*ALGORITHMS, *SB3)) == 9 and not missing, f"top-level help lacks {missing}"


@pytest.mark.parametrize("words", [["list"], ["bench", "controllers"], ["experiment"]])
def test_commands_without_scenario_options_do_not_list_them(words):
    text = _help(*words)
    assert "--scenario" not in text, f"`{' '.join(words)} --help` lists --scenario: {text}"


def test_train_help_documents_learner_settings_through_set():
    text = _help("train")
    assert "learner.KEY=VALUE" in text and "--learner-set" not in text, text


def test_experiment_refuses_scenario_options_and_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "exp"
    assert main(["experiment", "s000", "--quick", "--seed", "3", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--seed" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists(), "a refused experiment left its --out folder"


def test_failed_experiment_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "exp"
    # refused after the experiment is looked up (every experiment now has --paper-scale, so
    # the refusal is the flags' conflict; an unbuilt --paper-scale would also do)
    assert main(["experiment", "s001", "--paper-scale", "--quick", "--out", str(out)]) == 2
    assert "exclude each other" in capsys.readouterr().err
    assert not out.exists(), "a failed experiment left an empty --out folder"


def test_failed_train_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "td3", "--env", "NoSuchEnv-v0", "--steps", "5", "--out", str(out)]) == 2
    assert "NoSuchEnv" in capsys.readouterr().err
    assert not out.exists(), f"failed train left {out}: {list(out.iterdir())}"


def test_failed_train_keeps_an_existing_empty_folder_empty_and_never_touches_a_full_one(
        tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["train", "td3", "--env", "NoSuchEnv-v0", "--steps", "5", "--out",
                 str(empty)]) == 2
    assert empty.is_dir() and not any(empty.iterdir()), list(empty.iterdir())
    full = tmp_path / "full"
    full.mkdir()
    (full / "run.json").write_text("{}")
    assert main(["train", "td3", "--env", "Pendulum-v1", "--steps", "5", "--out",
                 str(full)]) == 2
    assert "exists" in capsys.readouterr().err
    assert (full / "run.json").read_text() == "{}", "a refused train touched another run"


def test_sb3_ppo_rollout_above_the_budget_is_refused_in_one_line(tmp_path, capsys):
    out = tmp_path / "ppo"
    code = main(["train", "sb3-ppo", "--steps", "10", "--set", "learner.n_steps=64",
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "learner.n_steps=64 exceeds --steps 10" in err, err
    assert len(err.strip().splitlines()) == 1 and not out.exists(), err


def test_sb3_ppo_default_rollout_is_clipped_to_the_budget():
    from precise_insert.commands.train import _ppo_rollout_within_budget

    assert _ppo_rollout_within_budget([], 4096) == []
    assert _ppo_rollout_within_budget([], 100) == ["learner.n_steps=100"]
    assert _ppo_rollout_within_budget([], 20) == ["learner.n_steps=20", "learner.batch_size=20"]
    assert _ppo_rollout_within_budget(["learner.n_steps=10"], 20) == ["learner.n_steps=10"]


def test_sb3_ppo_budget_that_is_not_whole_rollouts_is_refused(tmp_path, capsys):
    from precise_insert.commands.train import _ppo_rollout_within_budget

    with pytest.raises(ValueError, match="--steps 3000 is not a multiple.*would run 4096"):
        _ppo_rollout_within_budget([], 3000)
    with pytest.raises(ValueError, match="--steps 20 .*learner.n_steps = 8.*would run 24"):
        _ppo_rollout_within_budget(["learner.n_steps=8"], 20)
    out = tmp_path / "ppo"
    code = main(["train", "sb3-ppo", "--steps", "3000", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "pass --steps 2048 or 4096" in err, err
    assert len(err.strip().splitlines()) == 1 and not out.exists(), err


@pytest.mark.parametrize("algo", ["sb3-sac", "sb3-td3"])
def test_off_policy_sb3_budget_without_an_update_is_refused(tmp_path, capsys, algo):
    out = tmp_path / "r"
    code = main(["train", algo, "--steps", "50", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and f"{algo}'s learning_starts 100 >= --steps 50" in err, err
    assert len(err.strip().splitlines()) == 1 and not out.exists(), err
    from precise_insert.commands.train import _off_policy_updates_within_budget

    _off_policy_updates_within_budget(algo, ["learner.learning_starts=20"], 50)  # accepted


def test_dqfd_pretraining_default_follows_the_budget():
    from precise_insert.commands.train import _spec

    args = build_parser().parse_args(["train", "dqfd", "--demos", "d.npz", "--steps", "20",
                                      "--out", "x"])
    assert _spec(args).loop["pretrain_updates"] == 20
    args = build_parser().parse_args(["train", "dqfd", "--demos", "d.npz", "--steps", "20000",
                                      "--out", "x"])
    assert _spec(args).loop["pretrain_updates"] == 8000
    args = build_parser().parse_args(["train", "dqfd", "--demos", "d.npz", "--steps", "20",
                                      "--pretrain-updates", "3", "--out", "x"])
    assert _spec(args).loop["pretrain_updates"] == 3


def test_train_shows_progress_unless_quiet_or_json(tmp_path):
    code, out, err = _cli(*TINY_TD3, "--out", str(tmp_path / "a"))
    assert code == 0, err
    assert "210/210" in err, f"no tqdm bar on stderr: {err[-300:]!r}"
    assert "on Pendulum-v1 (seed 0): 210 steps, 1 episode," in out, out
    for flag in ("--quiet", "--json"):
        code, out, err = _cli(*TINY_TD3, flag, "--out", str(tmp_path / flag))
        assert code == 0 and err == "", f"{flag}: stderr not empty: {err[-300:]!r}"
    assert json.loads(out)["episodes"] == 1


def test_train_summary_with_no_finished_episode_says_so(tmp_path):
    code, out, err = _cli("train", "td3", "--env", "Pendulum-v1", "--steps", "20", "--quiet",
                          "--out", str(tmp_path / "r"))
    assert code == 0, err
    assert "0 episodes" in out and "no episode finished" in out, out
    assert "mean return (last" not in out, out


def test_evaluate_prints_a_dash_for_a_missing_force(tmp_path):
    assert _cli(*TINY_TD3, "--quiet", "--out", str(tmp_path / "r"))[0] == 0
    code, out, err = _cli("evaluate", str(tmp_path / "r"), "--episodes", "1", "--quiet")
    assert code == 0 and err == "", err
    assert "max radial force —" in out and "nan" not in out.lower(), out


def test_experiment_table_names_ours_and_paper():
    from precise_insert.commands.experiment import format_human

    text = format_human({"experiment": "s001", "quick": True, "seeds": 1, "wall_time_s": 3.0,
                         "figures": [], "rows": [
                             {"method": "NAF", "task": "pin_header", "metric": "steps",
                              "ours": 3.0, "paper": None}]})
    header = text.splitlines()[1].split()
    assert header[-2:] == ["ours", "paper"], text
    assert text.splitlines()[2].split()[-1] == "—", text


def test_demos_summary_gives_forces_in_newton():
    from precise_insert.commands.demos import format_human

    text = format_human({"action": "show", "episodes": 1, "scenario": "micro_peg",
                         "env_id": "e", "seed": 0, "out": "d.npz", "successes": 1,
                         "mean_steps": 3.0, "mean_steps_successful": 3.0,
                         "max_radial_force_N": 0.0123, "transitions": 3})
    assert "max radial force 0.0123 N" in text and "mN" not in text, text
    assert "1 episode of" in text, text


def test_a_result_note_is_printed_first():
    from precise_insert.cli import _note_first

    text = _note_first("table\nrow\nused X", {"note": "used X"})
    assert text.splitlines() == ["note: used X", "table", "row"], text


def test_bench_shows_progress_on_stderr_unless_quiet(capsys):
    from argparse import Namespace

    from precise_insert.cli import with_progress

    items = [1, 2, 3]
    assert with_progress(Namespace(json=True), items, desc="x") is items
    assert with_progress(Namespace(quiet=True), items, desc="x") is items
    assert list(with_progress(Namespace(), items, desc="bench x", unit="run")) == items
    err = capsys.readouterr().err
    assert "bench x" in err and "3/3" in err, err
