"""Seed 002 §4.2.2 robustness row: the foam variant and the stored-policy evaluation."""

import json

import pytest

from precise_insert.experiments import s002
from precise_insert.experiments.s002_robustness import load_run, robustness_trial


def test_foam_task_is_the_paper_task_plus_the_foam_part():
    from precise_insert.envs import load_env_scenario

    assert s002.FOAM_TASK[:len(s002.PAPER_TASK)] == s002.PAPER_TASK
    base = load_env_scenario(s002.TASK, list(s002.PAPER_TASK))
    foam = load_env_scenario(s002.TASK, list(s002.FOAM_TASK))
    assert foam.peg.shape == "square"
    assert foam.peg.radius == pytest.approx(base.peg.radius + 5e-3)  # 5 mm foam per side
    # the frame's opening is unchanged: half width 10 + 1.5 mm, 3.5 mm interference
    assert foam.peg.radius + foam.hole.clearance == pytest.approx(11.5e-3)
    assert base.peg.radius + base.hole.clearance == pytest.approx(11.5e-3)
    assert foam.hole.interference
    assert foam.contact.peg_hydroelastic_modulus == s002.FOAM_MODULUS == 1.5e5
    assert base.contact.peg_hydroelastic_modulus == 1e8
    for field in ("chamfer", "depth", "outer_half_width"):
        assert getattr(foam.hole, field) == getattr(base.hole, field)
    assert foam.peg.chamfer == base.peg.chamfer
    assert foam.insertion_depth == base.insertion_depth


def test_bad_run_dir_is_named(tmp_path):
    missing = tmp_path / "nowhere"
    with pytest.raises(ValueError, match="nowhere"):
        robustness_trial(out_dir=tmp_path, seed=0, run_dir=missing, overrides=[], episodes=1)
    spec_only = tmp_path / "spec_only"
    spec_only.mkdir()
    (spec_only / "run.json").write_text("{}")
    with pytest.raises(ValueError, match="spec_only.*final"):
        robustness_trial(out_dir=tmp_path, seed=0, run_dir=spec_only, overrides=[], episodes=1)


def _networks(learner) -> dict:
    """The learner's torch networks (its modules() also holds the optimisers)."""
    import torch

    return {k: m for k, m in learner.modules().items() if isinstance(m, torch.nn.Module)}


def _stored_run(folder, seed):
    """A td3-recurrent run on seed 002's task (4-step episodes), its actor moved off its
    initialisation, saved as ``final/``; returns the in-process trainer."""
    import torch

    from precise_insert.learning.checkpoint import save_checkpoint
    from precise_insert.learning.runs import RunSpec, build_run, write_spec

    spec = RunSpec(algorithm="td3-recurrent", scenario=s002.TASK, seed=seed,
                   overrides=list(s002.PAPER_TASK), env=dict(s002.PAPER_ENV),
                   max_episode_steps=4)
    write_spec(spec, folder)
    run = build_run(spec)
    gen = torch.Generator().manual_seed(7)
    with torch.no_grad():
        for module in _networks(run.learner).values():
            for p in module.parameters():
                p.add_(0.3 * torch.randn(p.shape, generator=gen))
    trainer = run.trainer(folder, overwrite=True)
    save_checkpoint(trainer, folder, final=True)
    return spec, run, trainer


@pytest.mark.slow
def test_robustness_trial_evaluates_the_stored_weights_on_the_learner_seeds(tmp_path):
    import torch

    from precise_insert.learning.core import eval_seeds
    from precise_insert.learning.runs import build_run

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    spec, run, trainer = _stored_run(run_dir, seed=5)
    expected = trainer.evaluate(2)["episodes"]  # the learner trials' evaluation, in process
    run.env.close()

    result = robustness_trial(out_dir=tmp_path / "out", seed=5, run_dir=run_dir,
                              overrides=[], episodes=2)
    rows = json.loads((tmp_path / "out" / "eval_episodes.json").read_text())
    assert json.dumps(rows) == json.dumps(expected)
    assert [r["seed"] for r in rows] == eval_seeds(5, 2)
    assert result["episodes"] == 2 and result["successes"] == sum(r["success"] for r in rows)
    low, high = result["wilson95"]
    assert 0.0 <= low <= 100.0 * result["success_rate"] <= high <= 100.0

    loaded, _ = load_run(run_dir=run_dir)
    fresh = build_run(spec, with_buffer=False)
    networks = _networks(loaded.learner)
    assert networks
    for name, module in networks.items():
        saved = run.learner.modules()[name].state_dict()
        for key, value in module.state_dict().items():
            assert torch.equal(value, saved[key]), (name, key)
        assert any(not torch.equal(v, fresh.learner.modules()[name].state_dict()[k])
                   for k, v in module.state_dict().items()), name
    loaded.env.close()
    fresh.env.close()

    foam, _ = load_run(run_dir=run_dir, overrides=list(s002.FOAM))
    assert foam.env.unwrapped.scenario.peg.radius == pytest.approx(0.015)
    foam.env.close()
    with pytest.raises(ValueError, match="run's seed 5"):
        robustness_trial(out_dir=tmp_path / "out", seed=4, run_dir=run_dir, overrides=[],
                         episodes=1)
