"""s001 --paper-scale trains the header's learners on pin_header's train tier, evaluates them on
the faithful header, and resumes a cut trial from its checkpoint to the uninterrupted result."""

import json

import pytest

from precise_insert.experiments import s001


def test_paper_trials_train_only_the_headers_learners_on_the_tier_and_checkpoint():
    trials = s001._trials([0], s001.BUDGET["paper"], {"pin_header": "d", "triode": "t"})
    learners = [t for t in trials if t.fn.endswith("train_residual")]
    header = [t for t in learners if t.name.startswith("pin_header/")]
    assert header and all(t.params["train_overrides"] == ["fidelity=train"] for t in header)
    assert all(t.params["overrides"] == s001.HEADER for t in header), "evaluated faithfully"
    triode = [t for t in learners if t.name.startswith("triode/")]
    assert triode and all("train_overrides" not in t.params for t in triode), "no triode tier"
    assert all(t.params["checkpoint_every"] == 1000 for t in learners)
    full = s001._trials([0], s001.BUDGET[False], {"pin_header": "d", "triode": "t"})
    assert not any("train_overrides" in t.params or "checkpoint_every" in t.params
                   for t in full), "the default budget is unchanged"


class _Killed(RuntimeError):
    pass


@pytest.mark.slow
def test_a_tier_trained_residual_is_evaluated_faithfully_and_resumes_to_the_whole_run(
        tmp_path, monkeypatch):
    from precise_insert.experiments import trials
    from precise_insert.learning import checkpoint, runs

    demos = trials.record_demos(out_dir=tmp_path, seed=100, kind="continuous",
                                scenario="pin_header", overrides=s001.FAST_PIN, episodes=2,
                                max_steps=50)["path"]
    params = dict(seed=0, algorithm="naf", base="gmr", demos=demos, scenario="pin_header",
                  overrides=s001.FAST_PIN, steps=16, max_steps=6, eval_episodes=1,
                  loop={"learning_starts": 2, "batch_size": 2},
                  train_overrides=["fidelity=train"], checkpoint_every=4)
    built, real_build = [], runs.build_run

    def recording_build(spec, **kwargs):
        built.append(list(spec.overrides))
        return real_build(spec, **kwargs)

    monkeypatch.setattr(runs, "build_run", recording_build)
    for name in ("whole", "cut"):
        (tmp_path / name).mkdir()
    whole = trials.train_residual(out_dir=tmp_path / "whole", **params)
    assert built == [[*s001.FAST_PIN, "fidelity=train"], list(s001.FAST_PIN)], \
        "trained on the tier, then a faithful env for the evaluation"
    assert json.loads((tmp_path / "whole" / "run.json").read_text())["overrides"][-1] == \
        "fidelity=train"
    assert {"eval", "eval_train_tier"} <= set(whole)
    assert (tmp_path / "whole" / "eval_train_tier.json").exists()

    real_save, saves = checkpoint.save_checkpoint, []

    def save_then_die(trainer, out_dir, *, final=False):
        if not final:
            saves.append(trainer.counters.steps)
            if len(saves) == 2:  # the first checkpoint is written, the second is not
                raise _Killed(f"killed at step {trainer.counters.steps}")
        return real_save(trainer, out_dir, final=final)

    with monkeypatch.context() as m:
        m.setattr(checkpoint, "save_checkpoint", save_then_die)
        with pytest.raises(_Killed):
            trials.train_residual(out_dir=tmp_path / "cut", **params)
    assert checkpoint.checkpoints(tmp_path / "cut"), "nothing to resume from: a weak check"
    resumed = trials.train_residual(out_dir=tmp_path / "cut", **params)
    assert resumed == whole, "the resumed trial differs from the uninterrupted one"
