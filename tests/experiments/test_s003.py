"""Seed 003 experiment: Table I binning and weighting against hand values, rows, the quick run."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from precise_insert.experiments import s003
from precise_insert.experiments.s003_table import (
    disc_in_square_area,
    stratified_offsets,
    stratum_of,
    stratum_weights,
    table_i,
)


def test_disc_in_square_area_hand_values():
    assert disc_in_square_area(0.5, 1.0) == pytest.approx(math.pi / 4)
    assert disc_in_square_area(1.0, 1.0) == pytest.approx(math.pi)
    # b = 2/√3: acos(a/b) = π/6, √(b² − a²) = 1/√3 → 4π/9 + 4/√3
    assert disc_in_square_area(2 / math.sqrt(3), 1.0) == pytest.approx(
        4 * math.pi / 9 + 4 / math.sqrt(3)
    )
    assert disc_in_square_area(math.sqrt(2), 1.0) == pytest.approx(4.0)
    assert disc_in_square_area(5.0, 1.0) == 4.0


def test_stratum_weights_of_the_paper_square():
    w = stratum_weights(10e-3)
    hand = [math.pi * 6.25 / 400, math.pi * 18.75 / 400, math.pi * 75 / 400, 1 - math.pi / 4]
    assert w == pytest.approx(hand), f"weights {w} vs hand {hand}"
    assert w.sum() == pytest.approx(1.0)


def test_stratum_of_bounds_are_inclusive():
    r = [0.0, 2.5e-3, 2.5001e-3, 5e-3, 10e-3, 10.001e-3, 14e-3]
    assert stratum_of(r).tolist() == [0, 0, 1, 1, 2, 3, 3]


def test_table_i_weights_strata_by_area():
    # strata 0..3 with rates 1, 1/2, 0, 1/2 (two episodes each)
    radius = [1e-3, 2e-3, 3e-3, 4e-3, 6e-3, 9e-3, 11e-3, 13e-3]
    success = [True, True, True, False, False, False, True, False]
    t = table_i(radius, success)
    rate = {k: v["success_rate"] for k, v in t.items()}
    assert rate["le_2.5mm"] == pytest.approx(1.0)
    assert rate["le_5mm"] == pytest.approx((6.25 + 0.5 * 18.75) / 25)  # 0.625
    assert rate["le_10mm"] == pytest.approx((6.25 + 0.5 * 18.75) / 100)  # 0.15625
    total = math.pi / 400 * (6.25 + 0.5 * 18.75) + 0.5 * (1 - math.pi / 4)
    assert rate["total"] == pytest.approx(total)
    assert [t[k]["episodes"] for k in ("le_2.5mm", "le_5mm", "le_10mm", "total")] == [2, 4, 6, 8]
    assert t["total"]["successes"] == 4


def test_table_i_empty_strata_and_bad_input():
    t = table_i([6e-3, 7e-3], [True, False])
    assert math.isnan(t["le_2.5mm"]["success_rate"]) and math.isnan(t["le_5mm"]["success_rate"])
    assert t["le_10mm"]["success_rate"] == pytest.approx(0.5)
    assert t["total"]["success_rate"] == pytest.approx(0.5)  # only one stratum observed
    with pytest.raises(ValueError, match="one entry per episode"):
        table_i([1e-3], [True, False])
    with pytest.raises(ValueError, match="radius"):
        table_i([-1e-3], [True])


def test_stratified_estimate_matches_the_uniform_draw():
    # success iff r < 6 mm: under the uniform ±10 mm draw P = 36π/400 in total, 0.36 within 10 mm
    offsets = stratified_offsets(3000, np.random.default_rng(1))
    r = np.hypot(offsets[:, 0], offsets[:, 1])
    t = table_i(r, r < 6e-3)
    assert t["le_2.5mm"]["success_rate"] == 1.0 and t["le_5mm"]["success_rate"] == 1.0
    assert t["le_10mm"]["success_rate"] == pytest.approx(0.36, abs=0.02), t
    assert t["total"]["success_rate"] == pytest.approx(36 * math.pi / 400, abs=0.02), t


def test_stratified_offsets_lie_in_their_strata_and_are_seeded():
    a = stratified_offsets(5, np.random.default_rng(4))
    b = stratified_offsets(5, np.random.default_rng(4))
    assert a.shape == (20, 2) and np.array_equal(a, b)
    assert np.all(np.abs(a) <= 10e-3)
    k = stratum_of(np.hypot(a[:, 0], a[:, 1]))
    assert k.tolist() == [0] * 5 + [1] * 5 + [2] * 5 + [3] * 5
    with pytest.raises(ValueError, match="per_stratum"):
        stratified_offsets(0, np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng"):
        stratified_offsets(1, 3)
    with pytest.raises(ValueError, match="half_width"):
        stratified_offsets(1, np.random.default_rng(0), half_width=4e-3)


def test_method_rows_carry_table_i_of_the_paper():
    bins = table_i([1e-3, 3e-3, 7e-3, 12e-3], [True, True, False, False])
    run = {"bins": bins, "mean_skills_used": 2.5, "episodes": 4}
    rows = s003.method_rows("SAC", "sac_t1", [run], s003._QUICK)
    assert [r.paper for r in rows] == [100.0, 100.0, 98.36, 92.83, None, 3.0]
    assert [r.ours for r in rows[:4]] == pytest.approx(
        [100.0, 100.0, 100 * 25 / 100, 100 * math.pi * 25 / 400]
    )
    assert rows[4].metric == "episodes inserted" and rows[4].ours == 2.0, rows[4]
    assert rows[5].ours == 2.5
    # total (19.6 %) is below every bin here: its note must say why (the corners)
    assert rows[3].ours < min(r.ours for r in rows[:3])
    assert "corners" in rows[3].note and "21.5 %" in rows[3].note, rows[3].note
    assert all("corners" not in r.note for r in rows[:3])
    assert s003.PAPER_LONG["td3_t1"][3] == 97.32 and s003.PAPER_SHORT["td3_t1"][3] == 67.62
    ppo = s003.method_rows("PPO", "ppo_t1", [run], s003._QUICK)
    assert all(r.paper is None for r in ppo)


def test_straight_policy_is_omega_zero_at_top_speed():
    from precise_insert.envs.skill import skill_parameters

    action, _ = s003.StraightPolicy(4).predict(None)
    p = skill_parameters(action)
    assert p["slide_angle"] == 0.0 and p["slide_speed"] == pytest.approx(10e-3)


def test_zero_action_is_omega_zero_at_mid_speed_and_mid_force_law():
    from precise_insert.envs.skill import skill_parameters

    _, action_set, action = s003.CONTROLS["zero_t1"]
    assert action_set == "slide2"
    p = skill_parameters(s003.FixedPolicy(action).predict(None)[0])
    assert p == pytest.approx({"slide_angle": 0.0, "slide_speed": 6.25e-3}), p
    _, action_set, action = s003.CONTROLS["zero_t2"]
    p = skill_parameters(s003.FixedPolicy(action).predict(None)[0])
    assert action_set == "slide4"
    assert p == pytest.approx({"slide_angle": 0.0, "slide_speed": 6.25e-3,
                               "pd_factor": 5.5e-4, "contact_force": 10.5}), p
    with pytest.raises(ValueError, match="control"):
        s003.control_trial(out_dir=Path("/nonexistent"), seed=0, control="zero", max_skills=1,
                           per_stratum=1)


def test_learner_overrides_fit_the_budget():
    from precise_insert.learning.sb3_config import make_learner_config

    for mode, cfg in (("full", s003._FULL), ("quick", s003._QUICK), ("paper", s003._PAPER)):
        ppo = make_learner_config("sb3-ppo", s003.learner_overrides("sb3-ppo", mode))
        assert ppo.n_steps <= cfg["steps"], (mode, ppo.n_steps)
        sac = make_learner_config("sb3-sac", s003.learner_overrides("sb3-sac", mode))
        assert sac.learning_starts < cfg["steps"], (mode, sac.learning_starts)
    with pytest.raises(ValueError, match="mode"):
        s003.learner_overrides("sb3-sac", "long")


@pytest.mark.parametrize("algorithm", ["sb3-sac", "sb3-td3", "sb3-ppo"])
def test_untrained_model_is_the_model_a_run_of_that_seed_starts_from(tmp_path, algorithm):
    import gymnasium as gym
    from stable_baselines3 import PPO, SAC, TD3

    from precise_insert.learning.sb3_runner import RunSettings, train

    cls = {"sb3-sac": SAC, "sb3-td3": TD3, "sb3-ppo": PPO}[algorithm]
    overrides = (["learner.n_steps=4", "learner.batch_size=4"] if algorithm == "sb3-ppo"
                 else ["learner.learning_starts=50"])
    env = gym.make("Pendulum-v1")
    fresh = s003.untrained_model(algorithm, overrides, env, 7)
    other = s003.untrained_model(algorithm, overrides, env, 8)
    if algorithm == "sb3-ppo":
        # PPO updates after its first rollout, so no run holds its initial weights:
        # check seeding and the config instead
        again = s003.untrained_model(algorithm, overrides, env, 7)
        for x, y in zip(fresh.policy.parameters(), again.policy.parameters(), strict=True):
            assert torch_equal(x, y), "same seed, different untrained PPO weights"
        assert fresh.n_steps == 4
    else:
        # one env step < learning_starts: the run's final weights are its initial ones
        train(algorithm, out_dir=tmp_path / "run", total_steps=1, seed=7,
              learner_overrides=overrides, env_id="Pendulum-v1",
              settings=RunSettings(checkpoint_every=1, eval_every=0))
        run = cls.load(tmp_path / "run" / "final" / "model.zip")
        pairs = zip(fresh.policy.parameters(), run.policy.parameters(), strict=True)
        assert all(torch_equal(x, y) for x, y in pairs), "untrained model != the run's start"
    differs = any(not torch_equal(x, y) for x, y in
                  zip(fresh.policy.parameters(), other.policy.parameters(), strict=True))
    assert differs, "seed 7 and seed 8 built the same weights"
    with pytest.raises(ValueError, match="algorithm"):
        s003.untrained_model("sb3-ddpg", [], env, 0)


def torch_equal(x, y) -> bool:
    import torch

    return bool(torch.equal(x.detach().cpu(), y.detach().cpu()))


@pytest.mark.training
def test_quick_experiment_writes_tables_logs_and_figures(tmp_path):
    out = tmp_path / "s003"
    res = subprocess.run([sys.executable, "-m", "precise_insert.cli", "experiment", "s003",
                          "--quick", "--out", str(out), "--json"],
                         capture_output=True, text=True, timeout=1200)
    assert res.returncode == 0, res.stderr[-2000:]
    check_quick_outputs(out, json.loads(res.stdout))


def check_quick_outputs(out, report):
    """What the quick run must leave in ``out`` and print (also run on a kept output folder)."""
    assert set(report) == {"experiment", "quick", "wall_time_s", "seeds", "rows", "figures",
                           "claims", "machine", "progress"}
    assert report["experiment"] == "s003" and report["quick"] is True
    assert (out / "table.csv").read_text().startswith("method,task,metric,ours,paper,note")
    assert json.loads((out / "table.json").read_text())["rows"] == report["rows"]
    assert report["progress"]["unfinished"] == [], report["progress"]
    n_offsets = 4 * s003._QUICK["per_stratum"]
    part = s003._QUICK["readings"][s003.MAIN_NOISE]
    keys = [*part["methods"], *(k + s003.UNTRAINED for k in part["methods"]), *part["controls"]]
    for key in keys:
        folder = out / "runs" / s003.trial_name(s003.MAIN_NOISE, key, 0)
        episodes = json.loads((folder / "final_episodes.json").read_text())
        assert len(episodes) == n_offsets, (key, len(episodes))
        if key in part["methods"]:
            assert (folder / "progress.csv").stat().st_size > 0, key
            assert (folder / "evaluations.csv").read_text().count("\n") >= 2, key
    methods = {r["method"] for r in report["rows"]}
    assert len(methods) == len(keys), methods
    for row in report["rows"]:
        assert {"method", "task", "metric", "ours", "paper"} <= set(row), row
        if row["metric"].startswith("success"):
            assert row["ours"] is None or 0.0 <= row["ours"] <= 100.0, row
        elif row["metric"] == "episodes inserted":
            assert row["ours"] is None or 0 <= row["ours"] <= n_offsets, row
        else:
            assert row["ours"] is None or 1.0 <= row["ours"] <= s003._QUICK["max_skills"], row
    for claim in report["claims"]:
        assert set(claim) == {"claim", "paper", "ours", "test", "p_value", "holds"}, claim
        assert isinstance(claim["holds"], bool)
    assert report["machine"]["trial_torch_threads"] == [1], report["machine"]
    for fig in report["figures"]:
        assert open(fig, "rb").read(8) == b"\x89PNG\r\n\x1a\n", fig


def _fake_rows(successes, per_stratum):
    """final_episodes rows on the design's offsets and reset seeds."""
    options = s003.evaluation_options(per_stratum)
    rows = []
    for i, (o, ok) in enumerate(zip(options, successes, strict=True)):
        dx, dy = o["hole_offset"]
        rows.append({"seed": s003.FINAL_SEED + i, "hole_offset_x_m": dx, "hole_offset_y_m": dy,
                     "hole_radius_m": math.hypot(dx, dy), "episode_return": -1.0,
                     "episode_length": 3 if ok else 15, "success": bool(ok),
                     "max_radial_force_N": 1.0, "end_reason": "inserted" if ok else
                     "time_limit"})
    return rows


def test_full_design_trials_and_claims_from_stored_episodes(tmp_path, monkeypatch):
    """The session design's trials in order, then tabulate on fabricated stored episodes."""
    seen = {}
    cfg = s003._FULL
    n = 4 * cfg["per_stratum"]

    def fake_sweep(trials, *, out_dir, backend, ray_address, workers):
        seen["trials"], seen["workers"] = trials, workers
        for t in trials:
            key = t.name.split("/")[1]
            # learners insert everything, untrained policies and controls the first quarter
            ok = [True] * n if key in s003.METHODS else [i < n // 4 for i in range(n)]
            folder = Path(out_dir) / t.name
            result = s003._finish(folder, _fake_rows(ok, cfg["per_stratum"]))
            (folder / "result.json").write_text(json.dumps(result))
        return []

    monkeypatch.setattr(s003, "run_sweep", fake_sweep)
    report = s003.run(quick=False, seeds=3, out_dir=tmp_path, backend="local", ray_address=None)
    names = [t.name for t in seen["trials"]]
    main, variant = s003.MAIN_NOISE, s003.VARIANT_NOISE
    methods = tuple(s003.METHODS)
    per_seed = [[f"{main}/{k}_untrained/seed{s}" for k in methods]
                + [f"{main}/{k}/seed{s}" for k in methods] for s in range(3)]
    controls = [f"{main}/{c}/seed0" for c in ("zero_t1", "zero_t2", "straight")]
    assert names == controls + [n for seed in per_seed for n in seed], names
    assert not any(n.startswith(variant) for n in names), "the session design: main only"
    paper = [t.name for t in s003.sweep_trials(s003._PAPER, 3)]
    assert len(paper) == 2 * (3 + 3 * 5 * 2) and paper[0] == f"{main}/zero_t1/seed0", paper[:3]
    assert paper[len(paper) // 2] == f"{variant}/zero_t1/seed0", "the variant after the main"
    assert seen["workers"] == 2, "two workers"
    for t in seen["trials"]:
        t.validate()
        if "learner_trial" in t.fn:
            assert t.params["steps"] == 1000 and t.params["checkpoint_every"] == 200, t
    assert report.progress["unfinished"] == []
    claims = {c["claim"]: c for c in report.claims}
    c = claims["SAC, T\u03021 inserts more often than its own untrained policy on the same "
               "offsets"]
    # 3 seeds x 80 offsets: 60 pairs both inserted, 180 only the learner
    assert "0 only untrained" in c["ours"] and "180 only SAC" in c["ours"], c["ours"]
    assert c["p_value"] == pytest.approx(0.5**180) and c["holds"] is True
    rate = claims["TD3, T\u03021 reaches >= 95 % success within r <= 5 mm"]
    assert rate["holds"] is True and "120/120" in rate["ours"], rate["ours"]
    ppo = claims["PPO T\u03021 inserts less often than SAC, T\u03021 on the same offsets"]
    assert ppo["holds"] is False and ppo["p_value"] == 1.0, ppo  # both insert everything
    assert any("T\u03022" in c for c in claims), "T̂2 is in the default design"
    assert not any("per-episode" in c for c in claims), "no variant in the session design"
    inserted = [r for r in report.rows if r.metric == "episodes inserted"]
    assert inserted[0].ours == 3 * n and "Wilson" in inserted[0].note
    assert open(report.figures[0], "rb").read(4) == b"\x89PNG"
    partial = s003.partial_report(tmp_path, paper_scale=False)
    assert partial.claims == report.claims


def test_the_env_carries_seed_003s_randomisations():
    cfg = s003._env_config("slide4", 15).validate()
    assert cfg.force_noise_std == 0.2, "seed 003 §IV-A: N(0 N, 0.2² N²) force noise"
    assert cfg.joint_noise_std == 0.02, "seed 003 §III-B: N(0 rad, 0.02² rad²) per sample"
    assert (cfg.joint_offset_std, cfg.joint_noise_loop) == (0.0, "skills"), "main reading"
    var = s003._env_config("slide2", 15, s003.VARIANT_NOISE).validate()
    assert (var.joint_offset_std, var.joint_noise_std) == (0.02, 0.0), "per-episode variant"
    assert cfg.hole_offset == 10e-3 and cfg.start_jitter == 5e-3, "§III-B: ±10 mm hole, ±5 mm start"
    assert (cfg.action_set, cfg.max_skills) == ("slide4", 15)
    with pytest.raises(ValueError, match="noise"):
        s003._env_config("slide2", 15, "per_step")
