"""bench transfer: a run trained on micro_peg's train tier, evaluated on both tiers."""

import json

import pytest

from precise_insert.cli import main


@pytest.fixture(scope="module")
def train_tier_run(tmp_path_factory):
    from precise_insert.experiments import s000, trials

    out = tmp_path_factory.mktemp("dqfd_train_tier")
    trials.train_dqfd(out_dir=out, seed=0, demos="", overrides=list(s000.FAST), steps=2,
                      pretrain_updates=0, max_steps=2, eval_episodes=1,
                      train_overrides=["fidelity=train"], e_threshold=0)
    return out


@pytest.mark.slow
def test_transfer_evaluates_the_same_policy_on_its_tier_and_on_the_faithful_preset(
        train_tier_run, capsys):
    from precise_insert.experiments import s000

    assert main(["bench", "transfer", "--run", str(train_tier_run), "--episodes", "2",
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["train_tier"]["overrides"] == [*s000.FAST, "fidelity=train"]
    assert result["faithful"]["overrides"] == list(s000.FAST), "faithful = without the tier"
    for tier in ("train_tier", "faithful"):
        t = result[tier]
        assert sum(t["end_reasons"].values()) == 2 and 0 <= t["successes"] <= 2, t
        assert t["mean_max_radial_force_N"] >= 0.0, "the stage env reports its radial force"
    drop = 100 * (result["train_tier"]["success_rate"] - result["faithful"]["success_rate"])
    assert result["drop_points"] == pytest.approx(drop)
    assert result["target_met"] == (drop <= 10.0)


@pytest.mark.slow
def test_transfer_refuses_a_run_not_trained_on_a_train_tier(train_tier_run, tmp_path, capsys):
    spec = json.loads((train_tier_run / "run.json").read_text())
    spec["overrides"] = [o for o in spec["overrides"] if o != "fidelity=train"]
    faithful = tmp_path / "faithful_run"
    faithful.mkdir()
    (faithful / "run.json").write_text(json.dumps(spec))
    import shutil

    shutil.copytree(train_tier_run / "final", faithful / "final")
    assert main(["bench", "transfer", "--run", str(faithful)]) == 2
    err = capsys.readouterr().err.strip()
    assert "was not trained on a train tier" in err and len(err.splitlines()) == 1, err


def test_transfer_refuses_scenario_options_and_bad_episodes(tmp_path, capsys):
    assert main(["bench", "transfer", "--run", str(tmp_path), "--set", "seed=1"]) == 2
    assert "do not apply" in capsys.readouterr().err
    assert main(["bench", "transfer", "--run", str(tmp_path), "--episodes", "0"]) == 2
    assert "--episodes must be >= 1" in capsys.readouterr().err
    assert main(["bench", "transfer", "--run", str(tmp_path / "none")]) == 2
    assert "no run.json" in capsys.readouterr().err
