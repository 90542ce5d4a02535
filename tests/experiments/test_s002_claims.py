"""s002's table and claims from stored trials (issue 30): best seed, intervals, partial sweeps."""

import json
import math

import pytest
from scipy.stats import fisher_exact

from precise_insert.experiments import s002
from precise_insert.experiments.report import success_interval


def _episodes(wins: int, n: int, steps_won: int = 40) -> list[dict]:
    return [{"seed": j % 7, "success": j < wins, "steps": steps_won if j < wins else 100,
             "end_reason": "inserted" if j < wins else "time_limit"} for j in range(n)]


def _learner(out, key, seed, wins, n=100, train_rate=0.5):
    d = out / "runs" / key / f"seed{seed}"
    d.mkdir(parents=True)
    eps = _episodes(wins, n)
    (d / "eval_episodes.json").write_text(json.dumps(eps))
    (d / "result.json").write_text(json.dumps({"success_rate": wins / n, "torch_threads": 1,
                                               "cpu": "test cpu"}))
    rows = ["steps,episodes,success_rate,episode_length"]
    rows += [f"{100 * (e + 1)},{e + 1},{train_rate if e == 29 else 0.0},100" for e in range(30)]
    (d / "progress.csv").write_text("\n".join(rows) + "\n")


def _ic(out, name, wins, n=100):
    d = out / "runs" / name / "seed0"
    d.mkdir(parents=True)
    eps = [dict(e, error=[0.02 * (j % 2), 0.0, 0.0]) for j, e in enumerate(_episodes(wins, n))]
    (d / "episodes.json").write_text(json.dumps(eps))
    (d / "result.json").write_text(json.dumps({
        "success_rate": wins / n, "successes": wins, "episodes": n, "mean_steps": 70.0,
        "end_reasons": {"inserted": wins, "time_limit": n - wins}, "r": 0.0135,
        "z_margin": 0.03, "k": 2, "capture_model_agreement": 0.9, "analytic": 0.39}))


def _by_claim(report, needle):
    (c,) = [c for c in report.claims if needle in c["claim"]]
    return c


def test_best_seed_is_chosen_by_training_curve_not_by_its_evaluation(tmp_path):
    _learner(tmp_path, "rrtd3_decay", 0, wins=95, train_rate=0.2)  # best evaluation
    _learner(tmp_path, "rrtd3_decay", 1, wins=85, train_rate=0.9)  # best training curve
    _ic(tmp_path, "ic", 40)
    report = s002.partial_report(tmp_path, paper_scale=True)
    row = next(r for r in report.rows if r.method.startswith("Residual recurrent TD3 with decay")
               and "best seed" in r.metric)
    assert row.ours == 85.0 and "best seed 1" in row.note, row
    c = _by_claim(report, ">= 80 %")
    assert c["holds"] is True and "85/100" in c["ours"], c
    c = _by_claim(report, "than impedance control alone")
    want = fisher_exact([[85, 15], [40, 60]], alternative="greater")[1]
    assert c["p_value"] == pytest.approx(want) and c["holds"] is True, c
    c = _by_claim(report, "Mean episode length")
    assert c["ours"].startswith("40.0 steps") and c["holds"] is None, c


def test_order_holds_only_where_the_intervals_separate(tmp_path):
    for s in range(2):
        _learner(tmp_path, "rrtd3_decay", s, wins=80)
        _learner(tmp_path, "rtd3_decay", s, wins=40)
        _learner(tmp_path, "rrtd3", s, wins=36)
        _learner(tmp_path, "rtd3", s, wins=45)
    report = s002.partial_report(tmp_path, paper_scale=True)
    order = {c["claim"]: c["holds"] for c in report.claims if "inserts more often than Residual"
             in c["claim"]}
    assert len(order) == 3, order
    assert order["Residual recurrent TD3 with decay + IC inserts more often than Residual TD3 "
                 "with decay + IC"] is True  # 160/200 vs 80/200
    assert order["Residual TD3 with decay + IC inserts more often than Residual recurrent TD3 "
                 "+ IC"] is False  # 80/200 vs 72/200 overlap
    assert order["Residual recurrent TD3 + IC inserts more often than Residual TD3 + IC"] is False
    hi, lo = success_interval(160, 200), success_interval(80, 200)
    assert hi[0] > lo[1]


def test_a_partial_sweep_says_how_far_it_got(tmp_path):
    _ic(tmp_path, "ic", 35)
    _learner(tmp_path, "rrtd3_decay", 0, wins=30)
    report = s002.partial_report(tmp_path, paper_scale=True)
    assert report.progress["trials_finished"] == 2
    assert report.progress["trials"] == len(s002.IC_TRIALS) + 5 * len(s002.METHODS)
    assert report.progress["seeds_finished"]["rrtd3_decay"] == [0]
    assert report.progress["seeds_finished"]["rtd3"] == []
    missing = [r for r in report.rows if r.ours is None]
    assert {r.method for r in missing} >= {"Residual TD3 + IC", "Residual recurrent TD3 + IC"}
    c = _by_claim(report, "30–50 %")
    assert c["holds"] is True and not math.isnan(c["p_value"]), c
    assert report.machine["trial_cpus"] == ["test cpu"]
    assert json.loads(json.dumps(report.to_json()))["claims"] == report.claims


def test_ic_outside_the_calibration_band_fails_the_claim(tmp_path):
    _ic(tmp_path, "ic", 7)
    report = s002.partial_report(tmp_path, paper_scale=True)
    assert _by_claim(report, "30–50 %")["holds"] is False


def test_goal_errors_recover_the_stored_episodes_goal_errors(tmp_path):
    """Ground truth: the goal error an IC episode recorded while it ran."""
    s002.ic_trial(out_dir=tmp_path, seed=3, episodes=2, overrides=list(s002.PAPER_TASK))
    episodes = json.loads((tmp_path / "episodes.json").read_text())
    errors = s002.goal_errors([e["reset_seed"] for e in episodes])
    for e in episodes:
        assert errors[e["reset_seed"]] == pytest.approx(e["error"], abs=1e-12), e


def test_funnel_split_of_ic_episodes(tmp_path):
    _ic(tmp_path, "ic", 10, n=20)  # even episodes inside (error 0), odd 20 mm outside
    report = s002.partial_report(tmp_path, paper_scale=True)
    rows = {r.metric.split(" the funnel")[0].rsplit(" ", 1)[1]: r for r in report.rows
            if "funnel" in r.metric}
    assert rows["inside"].note.startswith("5/10") and rows["outside"].note.startswith("5/10")


def test_fig4_episode_length_is_the_mean_of_the_last_20_episodes():
    rows = [{"episode_length": float(v)} for v in range(1, 31)]
    got = s002._running(rows, "episode_length", True)
    assert got[0] == 1.0 and got[1] == 1.5 and got[19] == 10.5  # mean of 1..20
    assert got[29] == pytest.approx(sum(range(11, 31)) / 20)  # mean of 11..30


def test_robustness_trials_wait_for_every_seed_then_take_the_best_one(tmp_path):
    cfg = dict(s002._PAPER, seeds=2)
    ic_only = [t.name for t in s002.robustness_trials(tmp_path, cfg, 2)]
    assert ic_only == ["ic_foam/seed0", "ic_hanging/seed0"], ic_only
    _learner(tmp_path, "rrtd3_decay", 0, wins=95, train_rate=0.2)
    assert [t.name for t in s002.robustness_trials(tmp_path, cfg, 2)] == ic_only  # seed 1 runs
    _learner(tmp_path, "rrtd3_decay", 1, wins=60, train_rate=0.9)  # the best training curve
    trials = {t.name: t for t in s002.robustness_trials(tmp_path, cfg, 2)}
    assert set(trials) == {*ic_only, "robust_foam/seed1", "robust_hanging/seed1"}, trials
    hang = trials["robust_hanging/seed1"]
    assert hang.seed == 1 and hang.params["overrides"] == list(s002.HANGING), hang
    assert hang.params["run_dir"].endswith("runs/rrtd3_decay/seed1"), hang
    assert hang.params["episodes"] == 100
    assert trials["ic_hanging/seed0"].params["overrides"] == [*s002.HANGING_TASK, s002.NO_DECAY]


def test_robustness_row_pairs_the_variant_with_the_best_seeds_own_evaluation(tmp_path):
    cfg = dict(s002._PAPER, seeds=1)
    _learner(tmp_path, "rrtd3_decay", 0, wins=80)  # successes on j < 80 (reset seeds j % 7)
    d = tmp_path / "runs" / "robust_foam" / "seed0"
    d.mkdir(parents=True)
    eps = _episodes(50, 100, steps_won=69)
    (d / "eval_episodes.json").write_text(json.dumps(eps))
    (d / "result.json").write_text(json.dumps({"successes": 50}))
    report = s002.tabulate(tmp_path, cfg, 1, quick=False)
    (row,) = [r for r in report.rows if r.method.endswith("foam, no retraining")]
    assert row.ours == 50.0 and row.paper == 85.0, row
    assert "mean steps of the successes 69.0" in row.note, row.note
    (hang,) = [r for r in report.rows if r.method.endswith("hanging, no retraining")]
    assert hang.ours is None and "not run yet" in hang.note, hang
