"""Seed 004's claims on synthetic results whose answers are known."""

import math

import pytest

from precise_insert.experiments import s004, s004_claims

CFG = {"grid": [(1e-3, 10), (1e-2, 50)], "random": s004.RANDOM_QUICK, "test_max_steps": 200}


def _bar(name, times):
    return {"label": name, "test_times": list(times), "end_reasons": {"x": len(times)}}


def _learner(times, q_final=-50.0):
    return {"test_time": sum(times) / len(times), "test_times": list(times),
            "mean_q": [-1.0, q_final]}


def _results(qg, ddpg, *, seeds=1, q=(-50.0, -50.0)):
    """Bars: prior 200, uniform ~50, normal / ou 200; learners' times per setting."""
    out = {}
    for s in range(seeds):
        out[f"random/{s004.PRIOR}/seed{s}"] = _bar("prior", [200] * 8)
        for p in CFG["random"]:
            times = [45, 50, 55, 48, 52, 50, 47, 53] if p.kind == "uniform" else [200] * 8
            out[f"random/{p.name}/seed{s}"] = _bar(p.label, times)
        for algo, times, qf in (("qg-ddpg", qg, q[1]), ("ddpg", ddpg, q[0])):
            for g, t in zip(CFG["grid"], times, strict=True):
                out[f"{s004._name(algo, *g)}/seed{s}"] = _learner(t, qf)
    return out


def test_mann_whitney_one_sided_exact_value():
    # complete separation of 3 vs 3: exact one-sided p = 1 / C(6, 3) = 0.05
    assert s004_claims.faster_than([1, 2, 3], [4, 5, 6]) == pytest.approx(0.05)
    assert s004_claims.faster_than([4, 5, 6], [1, 2, 3]) == pytest.approx(1.0)
    assert s004_claims.faster_than([200] * 4, [200] * 4) == 1.0, "all tied: no evidence"
    with pytest.raises(ValueError, match="episodes"):
        s004_claims.faster_than([], [1.0])


def test_divergence_is_leaving_the_a_priori_bounds_by_the_margin():
    assert not s004_claims.diverged(-100.0, gamma=0.99), "on the lower bound"
    assert not s004_claims.diverged(-109.0, gamma=0.99), "inside the 10 % margin"
    assert s004_claims.diverged(-111.0, gamma=0.99)
    assert s004_claims.diverged(11.0, gamma=0.99)
    assert s004_claims.diverged(math.nan, gamma=0.99), "a NaN critic has diverged"
    with pytest.raises(ValueError, match="gamma"):
        s004_claims.diverged(0.0, gamma=1.0)


def test_the_papers_pattern_makes_every_claim_hold():
    fast, slow = [10] * 8, [200] * 8
    results = _results(qg=[fast, fast], ddpg=[slow, fast[:7] + [60]], q=(-500.0, -60.0))
    grid = s004_claims.grid_summary(results, CFG, 1)
    assert grid["best_bar"] == "uniform" and grid["bars"]["uniform"]["mean"] == 50.0
    assert grid["algos"]["qg-ddpg"]["wins_significant"] == 2
    assert grid["algos"]["ddpg"]["wins_significant"] == 1
    assert grid["algos"]["ddpg"]["worst"] == (1e-3, 10)
    for variant in s004.VARIANTS:  # QG fast, DDPG slow under both variants
        for algo, times in (("qg-ddpg", fast), ("ddpg", slow)):
            best = grid["algos"][algo]["best"]
            results[f"{algo}/{variant}_{s004._setting(*best)}/seed0"] = _learner(times)
    grid = s004_claims.grid_summary(results, CFG, 1)
    claims = {c["claim"]: c for c in s004_claims.claims(results, CFG, 1, grid)}
    assert all(c["holds"] is True for c in claims.values()), claims
    grid_claim = claims["QG-DDPG beats every random bar in more grid settings than DDPG"]
    assert grid_claim["p_value"] == pytest.approx(0.25), "sign test: 2 of 2 settings, p = 1/4"


def test_no_difference_makes_the_claims_fail_and_missing_trials_say_so():
    same = [[200] * 8, [200] * 8]
    results = _results(qg=same, ddpg=same)
    grid = s004_claims.grid_summary(results, CFG, 1)
    claims = s004_claims.claims(results, CFG, 1, grid)
    assert [c["holds"] for c in claims[:2]] == [False, False]
    assert claims[2]["holds"] is None and claims[2]["ours"].startswith("not measured yet")
    assert claims[4]["holds"] is False, "no divergence anywhere"
    partial = {k: v for k, v in results.items() if "qg-ddpg" not in k}
    grid = s004_claims.grid_summary(partial, CFG, 1)
    assert grid["seeds_finished"] == 0
    assert all(c["holds"] is None for c in s004_claims.claims(partial, CFG, 1, grid))


def test_a_setting_below_the_bar_by_chance_does_not_count():
    # mean 49.5 < 50 (the paper's rule counts it) but the episodes overlap the bar's
    near = [44, 51, 54, 47, 53, 49, 46, 52]
    results = _results(qg=[near, near], ddpg=[[200] * 8] * 2)
    grid = s004_claims.grid_summary(results, CFG, 1)
    assert grid["algos"]["qg-ddpg"]["wins_paper_rule"] == 2
    assert grid["algos"]["qg-ddpg"]["wins_significant"] == 0


def test_a_sweep_with_only_the_baselines_tabulates_and_claims_nothing(tmp_path):
    import json

    results = {k: v for k, v in _results(qg=[[10] * 8] * 2, ddpg=[[10] * 8] * 2).items()
               if k.startswith("random/")}
    for name, r in results.items():
        folder = tmp_path / "runs" / name
        folder.mkdir(parents=True)
        (folder / "result.json").write_text(json.dumps({**r, "test_time": 50.0}))
    report = s004.tabulate(tmp_path, {**s004._QUICK, **CFG}, 1, quick=True)
    assert report.progress["trials_finished"] == len(results)
    rows = {(r.method, r.metric): r for r in report.rows}
    assert rows[("DDPG", "settings beating every random baseline (of 2)")].ours is None
    assert all(c["holds"] is None for c in report.claims), report.claims


def test_transfer_pools_every_trial_tested_on_both_tiers_and_reports_the_drop():
    results = _results(qg=[[10] * 8] * 2, ddpg=[[10] * 8] * 2)
    tiers = iter([(1.0, 0.5, 20.0, 110.0), (0.75, 0.75, 60.0, 60.0)])
    for g in CFG["grid"]:
        faithful, tier, t_f, t_t = next(tiers)
        r = results[f"{s004._name('qg-ddpg', *g)}/seed0"]
        r.update(success_rate=faithful, test_time=t_f,
                 train_tier_test={"success_rate": tier, "test_time": t_t})
    summary = s004_claims.transfer_summary(results)
    assert set(summary) == {"qg-ddpg"}, "DDPG's trials have no tier test and must not appear"
    t = summary["qg-ddpg"]
    assert t["trials"] == 2
    assert t["faithful_success"] == pytest.approx(0.875)
    assert t["tier_success"] == pytest.approx(0.625)
    assert t["drop_points"] == pytest.approx(-25.0), "the tier did worse: a negative drop"
    assert (t["faithful_time"], t["tier_time"]) == (pytest.approx(40.0), pytest.approx(85.0))
