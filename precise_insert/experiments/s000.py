"""Experiment s000: seed 000's DQfD on micro_peg — Table II, Fig. 6 and Fig. 7.

1. Record scripted force-guided demonstrations (DiscreteDemonstrator on
   DiscreteInsertion-v0, micro_peg; the paper used 16).
2. Per learner seed, in parallel through the sweep runner: DQfD with
   demonstration pretraining, DQfD without pretraining (both trained with the
   step modulation K = e^r on), and the classic force-guided strategy (the
   scripted demonstrator, fixed step) — seed 000's comparison method [17].
3. The pretrained network is evaluated with K = e^r and with the fixed step
   (Table II's two "proposed method" rows), and with K on the 8 µm and 15 µm
   (diametral) clearance variants; the classic strategy on the same seeds.

Scaled down against the paper: the fast scenario variant (50 µm standoff,
0.3 mm insertion instead of 3 mm, as in tests/learning/test_seed_tasks.py),
so absolute step counts are ~10× smaller than the paper's; fewer
demonstrations, pretraining updates and evaluation trials (factors in each
row's note). Fig. 6 plots the training episodes' return ("score") over env
steps; Fig. 7 the return and the peak radial force per episode with the mean
and 90 % band over a trailing window of 10 episodes, and the action
correctness rate (Fig. 7(b)): the running share of the greedy training
actions that got a positive reward (``actions.csv`` of each DQfD run, see
:mod:`precise_insert.experiments.action_log`).
"""

from __future__ import annotations

from pathlib import Path

from precise_insert.experiments.report import ExperimentReport, Row, save_figure
from precise_insert.experiments.sweep import Trial, run_sweep

TASK = "micro_peg"
FAST = ["robot.standoff=5e-5", "insertion_depth=3e-4"]
# micro_peg's hole.clearance is radial: 8 and 15 µm diametral are 4 and 7.5 µm radial.
VARIANTS = {"clearance_8um": ["hole.clearance=4e-6"], "clearance_15um": ["hole.clearance=7.5e-6"]}
PAPER_STEPS = {"modulated": 28.0, "fixed_step": 33.0, "classic": 54.0}  # Table II, setting A
PAPER_STEPS_B = {"modulated": 30.0, "fixed_step": 36.0, "classic": 65.0}  # Table II, setting B
PAPER_DEMOS, PAPER_PRETRAIN, PAPER_TRIALS = 16, 8000, 50

BUDGET = {
    True: dict(demos=2, pretrain=50, steps=10, eval_episodes=2, max_steps=30, variants={},
               e_threshold=0),
    # E_threshold scaled with the episode budget: the paper's 20 of E_m = 200 episodes;
    # 400 steps here are a few tens of episodes
    False: dict(demos=8, pretrain=2000, steps=400, eval_episodes=10, max_steps=40,
                variants=VARIANTS, e_threshold=2),
}
FN = "precise_insert.experiments.trials:"


def _trials(seeds: list[int], b: dict, demos: str) -> list[Trial]:
    common = dict(overrides=FAST, max_steps=b["max_steps"])
    out = []
    for s in seeds:
        dq = dict(common, demos=demos, steps=b["steps"], eval_episodes=b["eval_episodes"],
                  e_threshold=b["e_threshold"])
        out.append(Trial(f"dqfd_pretrained/seed{s}", FN + "train_dqfd", s,
                         dict(dq, pretrain_updates=b["pretrain"], variants=b["variants"])))
        out.append(Trial(f"dqfd_no_pretraining/seed{s}", FN + "train_dqfd", s,
                         dict(dq, pretrain_updates=0, variants={})))
        out.append(Trial(f"classic/seed{s}", FN + "eval_classic_discrete", s,
                         dict(common, episodes=b["eval_episodes"], variants=b["variants"])))
    return out


def _mean(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return float(sum(vals) / len(vals)) if vals else None


def _rows(results: dict[str, list[dict]], b: dict) -> list[Row]:
    n = b["eval_episodes"]
    scale = (f"scaled: 0.3 mm insertion (paper 3 mm), {b['demos']} demos (paper "
             f"{PAPER_DEMOS}), {b['pretrain']} pretraining updates (paper {PAPER_PRETRAIN}, "
             f"1/{PAPER_PRETRAIN / b['pretrain']:g}), {b['steps']} training steps, {n} "
             f"evaluation trials per seed (paper {PAPER_TRIALS})")
    pre, cls = results["dqfd_pretrained"], results["classic"]
    settings = [("DQfD, K = e^r", "modulated", pre, "eval_modulated"),
                ("DQfD, fixed step (no K)", "fixed_step", pre, "eval_fixed_step"),
                ("classic force-guided [17]", "classic", cls, "base")]
    rows = []
    for method, key, res, field in settings:
        ev = [r[field] for r in res]
        note = (f"paper: Table II setting A (150 um, 0.5 deg, 10 um clearance); ours: pose "
                f"error <= 50 um, <= 1 deg, 10 um; {scale}")
        rows += [Row(method, TASK, "steps per insertion", _mean([e["steps_per_insertion"]
                                                                 for e in ev]),
                     PAPER_STEPS[key], note),
                 Row(method, TASK, "success rate", _mean([e["success_rate"] for e in ev]),
                     None, "paper: all 50 trials inserted (Table II)"),
                 Row(method, TASK, "max radial force (N)",
                     _mean([e["max_radial_force_N"] for e in ev]), None, "")]
    for var in b["variants"]:
        for method, key, res, field in (
                ("DQfD, K = e^r", "modulated", pre, f"eval_modulated_{var}"),
                ("classic force-guided [17]", "classic", cls, var)):
            ev = [r[field] for r in res]
            paper = PAPER_STEPS_B[key] if var == "clearance_8um" else None
            note = ("Table II setting B (8 um but also 100 um, 1.0 deg pose error)"
                    if paper is not None else "no paper figure for 15 um")
            rows += [Row(method, f"{TASK} {var}", "steps per insertion",
                         _mean([e["steps_per_insertion"] for e in ev]), paper, note),
                     Row(method, f"{TASK} {var}", "success rate",
                         _mean([e["success_rate"] for e in ev]), None, "")]
    for name in ("dqfd_pretrained", "dqfd_no_pretraining"):
        label = f"DQfD {name.removeprefix('dqfd_').replace('_', ' ')}"
        res = results[name]
        rows.append(Row(label, TASK, "training episodes", _mean([r["episodes"] for r in res]),
                        None, f"{b['steps']} env steps per seed"))
        greedy = [r["greedy_actions"] for r in res]
        rows.append(Row(label, TASK, "action correctness rate (final)",
                        _mean([r["action_correctness_rate"] for r in res]), None,
                        "paper Fig. 7(b) gives a curve, no number; share of greedy (non-"
                        "exploratory) training actions with reward > 0 over all "
                        f"{b['steps']} steps; greedy actions per seed {greedy} (epsilon-greedy)"))
    return rows


def _figures(out_dir: Path, seeds: list[int]) -> list[str]:
    from precise_insert.experiments.action_log import read_action_log
    from precise_insert.experiments.plots import curves_figure, progress_columns

    cols = ("steps", "return", "max_radial_force")
    runs = {label: progress_columns(out_dir / "runs" / f"dqfd_{name}" / f"seed{s}" /
                                    "progress.csv", cols)
            for name, label in (("pretrained", "with pretraining"),
                                ("no_pretraining", "without pretraining"))
            for s in seeds[:1]}
    fig6 = curves_figure([("env steps", "score (episode return)",
                           {k: (v["steps"], v["return"]) for k, v in runs.items()})],
                         title=f"s000 Fig. 6: DQfD score over training steps (seed {seeds[0]})")
    rates = {}
    for name, label in (("pretrained", "with pretraining"),
                        ("no_pretraining", "without pretraining")):
        log = read_action_log(out_dir / "runs" / f"dqfd_{name}" / f"seed{seeds[0]}" /
                              "actions.csv")
        rates[label] = (log["step"], log["correctness_rate"])
    fig7 = curves_figure(
        [("episode", "reward (episode return)",
          {k: (range(1, v["return"].size + 1), v["return"]) for k, v in runs.items()}),
         ("env step", "action correctness rate", rates),
         ("episode", "peak radial force (N)",
          {k: (range(1, v["return"].size + 1), v["max_radial_force"]) for k, v in runs.items()})],
        title="s000 Fig. 7: (a) reward and (c) peak radial force, mean and 90 % band over 10 "
              "episodes;\n(b) running share of greedy (non-exploratory) actions with reward > 0",
        band_window=[10, 0, 10])
    return [save_figure(fig6, out_dir / "fig6_score.png"),
            save_figure(fig7, out_dir / "fig7_reward_force.png")]


def run(*, quick: bool, seeds: int | None, out_dir: Path, backend: str,
        ray_address: str | None) -> ExperimentReport:
    """Run s000 into ``out_dir`` (resumable); see the module docstring."""
    b = BUDGET[bool(quick)]
    seed_list = list(range(seeds if seeds is not None else 1))
    out_dir = Path(out_dir)
    demo = run_sweep([Trial("demos", FN + "record_demos", 100,
                            dict(kind="discrete", scenario=TASK, overrides=FAST,
                                 episodes=b["demos"], max_steps=b["max_steps"]))],
                     out_dir=out_dir, backend="local", workers=1)[0]
    trials = _trials(seed_list, b, demo["path"])
    results = run_sweep(trials, out_dir=out_dir / "runs", backend=backend,
                        ray_address=ray_address)
    by_kind: dict[str, list[dict]] = {}
    for t, r in zip(trials, results, strict=True):
        by_kind.setdefault(t.name.split("/")[0], []).append(r)
    report = ExperimentReport("s000", bool(quick), seed_list, rows=_rows(by_kind, b))
    report.figures = _figures(out_dir, seed_list)
    return report
