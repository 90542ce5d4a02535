"""Seed 001's claims on stored episodes whose answers are known; the 30 mN stop reaches the env."""

import json
import math

import pytest

from precise_insert.experiments import s001, s001_claims
from precise_insert.experiments.trials import residual_spec


def _write(runs, task, kind, seed, name, episodes):
    folder = runs / task / kind / f"seed{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"eval_{name}.json").write_text(json.dumps({"episodes": episodes}))


def _ep(steps, success, force):
    return {"steps": steps, "success": success, "max_radial_force": force,
            "end_reason": "inserted" if success else "radial_force"}


def test_stable_interval_censors_runs_that_never_got_there():
    mean, low, high = s001_claims.stable_interval([10, 12, 14], [50, 50, 50])
    assert mean == 12.0
    assert high - mean == pytest.approx(mean - low) == pytest.approx(4.303 * 2 / math.sqrt(3),
                                                                     rel=1e-3)
    mean, low, high = s001_claims.stable_interval([10, None, 14], [50, 40, 50])
    assert mean == pytest.approx(64 / 3) and high == math.inf, "censored at 40 episodes"
    with pytest.raises(ValueError, match="equal-length"):
        s001_claims.stable_interval([1], [])


def test_claims_hold_on_the_papers_pattern_and_fail_without_it(tmp_path):
    b = dict(s001.BUDGET[False], seeds=2)
    for s in range(2):
        _write(tmp_path, "pin_header", "gmr_alone", s, "gmr_alone",
               [_ep(40 + k, True, 0.020) for k in range(12)])
        _write(tmp_path, "pin_header", "naf_gmr", s, "final",
               [_ep(25 + k, True, 0.012) for k in range(12)])
    _write(tmp_path, "triode", "naf_gmr", 0, "final", [_ep(42, True, 0.01)] * 10)

    def res(values):
        return [{"episodes_until_reward_stable": v, "episodes": 300} for v in values]

    grouped = {("pin_header", "naf_gmr"): res([150, 160, 170]),
               ("pin_header", "ddpg_gmr"): res([195, 200, 205]),
               ("pin_header", "naf_no_initial"): res([245, 250, 255])}
    claims = s001_claims.claims(tmp_path, grouped, b)
    assert [c["holds"] for c in claims] == [True, True, True, True], claims
    assert claims[0]["p_value"] < 1e-6
    grouped[("pin_header", "ddpg_gmr")] = res([150, None, 205])  # one DDPG seed never stable
    _write(tmp_path, "pin_header", "naf_gmr", 1, "final",
           [_ep(50, False, 0.031)] * 12)  # seed 1 fails at the stop every trial
    claims = s001_claims.claims(tmp_path, grouped, b)
    assert [c["holds"] for c in claims[1:3]] == [False, False], claims


def test_a_residual_that_never_touches_the_part_does_not_keep_f_m_low(tmp_path):
    b = dict(s001.BUDGET[False], seeds=2)
    for s in range(2):
        _write(tmp_path, "pin_header", "gmr_alone", s, "gmr_alone",
               [_ep(20, True, 0.017) for _ in range(12)])
        _write(tmp_path, "pin_header", "naf_gmr", s, "final",
               [_ep(50, False, 0.0) for _ in range(12)])  # hovers: time limit, no contact
    force = s001_claims.claims(tmp_path, {}, b)[1]
    assert force["holds"] is False, force
    assert "inserted 0/24 vs 24/24" in force["ours"], force["ours"]


def test_the_stop_reaches_the_env_config():
    spec = residual_spec("naf", "gmr", seed=0, demos="d.npz", scenario="pin_header",
                         overrides=[], max_steps=s001.K_MAX, radial_force_limit=s001.RADIAL_STOP)
    assert spec.env["termination"] == {"radial_force_limit": 0.03}
    from precise_insert.learning.runs import env_config

    config = env_config(spec)
    assert config.termination.radial_force_limit == 0.03 and config.max_episode_steps == 50
    assert "termination" not in residual_spec("naf", "gmr", seed=0, demos="d", scenario="x",
                                              overrides=[], max_steps=50).env, "0 = off"


def test_the_failure_price_reaches_the_learners_env_and_comes_back_out_of_the_returns():
    trials = [t for t in s001._trials([0], s001.BUDGET[False], {"pin_header": "d",
                                                                "triode": "t"})]
    learners = [t for t in trials if t.fn.endswith("train_residual")]
    assert learners and all(t.params["failure_remaining_step_reward"] == s001.FAILURE_PRICE
                            for t in learners)
    spec = residual_spec("naf", "gmr", seed=0, demos="d.npz", scenario="pin_header",
                         overrides=[], max_steps=50, failure_remaining_step_reward=-1.0)
    from precise_insert.learning.runs import env_config

    assert env_config(spec).failure_remaining_step_reward == -1.0
    from precise_insert.experiments.trials import unpriced_returns

    rows = [{"return": "-3.5", "episode_length": "12", "success": "1"},   # inserted: as paid
            {"return": "-44.0", "episode_length": "10", "success": "0"},  # failed at 10: +40
            {"return": "-20.0", "episode_length": "50", "success": "0"}]  # ran out: as paid
    assert unpriced_returns(rows, 50, -1.0) == [-3.5, -4.0, -20.0]
    assert unpriced_returns(rows, 50, None) == [-3.5, -44.0, -20.0]


def test_the_residual_bound_reaches_the_env_over_gmr_and_not_the_whole_step_learner():
    trials = s001._trials([0], s001.BUDGET[False], {"pin_header": "d", "triode": "t"})
    learners = [t for t in trials if t.fn.endswith("train_residual")]
    assert all(t.params["residual_limit"] == list(s001.RESIDUAL_LIMIT) for t in learners)
    naf = [t for t in learners if t.params["algorithm"] == "naf"]
    assert naf and all(t.params["learner"] == s001.NAF_EXPLORATION for t in naf)
    assert all(t.params["learner"] is None for t in learners if t not in naf)
    from precise_insert.learning.naf import NAFConfig

    NAFConfig(**s001.NAF_EXPLORATION)  # the overrides are NAF's fields and valid
    from precise_insert.configs.envs import InsertionEnvConfig
    from precise_insert.learning.runs import env_config

    on_gmr = residual_spec("naf", "gmr", seed=0, demos="d.npz", scenario="pin_header",
                           overrides=[], max_steps=50, residual_limit=[5e-6, 5e-6, 2e-5])
    assert env_config(on_gmr).residual_limit == [5e-6, 5e-6, 2e-5]
    whole = residual_spec("naf", "none", seed=0, demos="d.npz", scenario="pin_header",
                          overrides=[], max_steps=50, residual_limit=[5e-6, 5e-6, 2e-5])
    assert env_config(whole).residual_limit == list(InsertionEnvConfig().gmr_step_limit), (
        "ANAF's action is the whole stage step: its bound is the GMR's step limit")
    assert "residual_limit" not in residual_spec("naf", "gmr", seed=0, demos="d", scenario="x",
                                                 overrides=[], max_steps=50).env
    stopped = residual_spec("naf", "gmr", seed=0, demos="d.npz", scenario="pin_header",
                            overrides=[], max_steps=50, radial_force_limit=0.03,
                            step_limit_failure=True)
    term = env_config(stopped).termination
    assert (term.radial_force_limit, term.step_limit_failure) == (0.03, True)
    assert env_config(on_gmr).termination.step_limit_failure is False, "off unless asked"


def test_full_runs_put_the_header_at_the_presets_depth_and_the_triode_on_twelve_trials():
    from precise_insert.scenarios import apply_overrides, make_scenario

    preset = make_scenario("pin_header")
    for budget in (s001.BUDGET[False], s001.BUDGET["paper"]):
        trials = s001._trials([0, 1], budget, {"pin_header": "d", "triode": "t"})
        header = [t for t in trials if t.name.startswith("pin_header/")]
        assert header and all(t.params["overrides"] == s001.HEADER for t in header)
        task = apply_overrides(preset, s001.HEADER)
        assert (task.insertion_depth, task.robot.standoff) == (
            preset.insertion_depth, preset.robot.standoff) == (1e-3, 2e-4), "the preset's depth"
        assert task.peg.pin_offsets == list(s001.PITCH_ERRORS)
        triode = [t for t in trials if t.name.startswith("triode/naf_gmr/")]
        assert [t.params["eval_episodes"] for t in triode] == [s001.TRIODE_TRIALS], triode
        assert all(t.params["overrides"] == s001.FAST for t in trials
                   if t.name.startswith("triode/")), "the triode stays on the fast variant"
    quick = s001._trials([0], s001.BUDGET[True], {"pin_header": "d"})
    assert all(t.params["overrides"] == s001.FAST_PIN for t in quick)
