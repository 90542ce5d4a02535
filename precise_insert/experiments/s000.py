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

Against the paper (issue 29): the paper's 16 demonstrations, k = 8000
pretraining updates, N = 10000, B = 64, γ = 0.5, τ = 500, LSTM h = 20 and
clearances 10 / 8 / 15 µm (diametral); ε from 1.0 to 0.1 over the first 80 %
of each run (:func:`learner_settings`). Scaled down: the fast scenario variant
(50 µm standoff, 0.3 mm insertion instead of the 3 mm hole, as in
tests/learning/test_seed_tasks.py; the insertion ends at that depth, the
shipped hole being a through hole, not on F_z > 800 mN at a bottom), 1500 env
steps per run (~370 episodes of ~4 steps; the paper's E_m = 200), the paper's E_threshold of 20
episodes, 3 seeds x 10 evaluation trials (the paper's 50
trials); the absolute steps per insertion are therefore ~4x below the
paper's. ``table.json`` adds ``claims`` (computed by
:mod:`precise_insert.experiments.s000_claims` from the stored episodes) and
``machine``.
Fig. 6 plots the training episodes' return ("score") over env
steps; Fig. 7 the return and the peak radial force per episode with the mean
and 90 % band over a trailing window of 10 episodes, and the action
correctness rate (Fig. 7(b)): the running share of the greedy training
actions that got a positive reward (``actions.csv`` of each DQfD run, see
:mod:`precise_insert.experiments.action_log`).
"""

from __future__ import annotations

import os
import platform
from collections import Counter
from pathlib import Path

from precise_insert.experiments.report import ClaimsReport, ExperimentReport, Row, save_figure
from precise_insert.experiments.sweep import Trial, finished_trials, run_sweep

TASK = "micro_peg"
# The stage executes each action's step (issue 29; s001.STAGE): with the default spring
# reference the admittance follows a target at D/K = 0.65 s and the classic strategy on the
# fast variant needed 14.0 steps at 0.36 N peak radial force; fed forward 7.25 steps at 0.10 N
# (4 trials of learner seed 0, 2026-12-23; the 2026-12-16 table before issue 24: 7.3).
STAGE = ["controller.admittance.reference=feedforward"]
FAST = ["robot.standoff=5e-5", "insertion_depth=3e-4", *STAGE]
# The paper's task: the 4 mm peg through the whole 3 mm hole from micro_peg's 0.2 mm standoff
# (the classic strategy with the spring reference: 61.5 steps, 2 seeds, 2026-12-22; the paper's
# 54).
FAITHFUL = ["insertion_depth=3e-3", *STAGE]
#: --paper-scale trains on micro_peg's train tier (3.5x CPU RTF, scenarios.TRAIN_TIERS) and
#: evaluates every method on the faithful preset (issue 26's contract, issue 29's rule).
TRAIN_TIER = ["fidelity=train"]
PAPER_SCALE = True
# micro_peg's hole.clearance is radial: 8 and 15 µm diametral are 4 and 7.5 µm radial.
VARIANTS = {"clearance_8um": ["hole.clearance=4e-6"], "clearance_15um": ["hole.clearance=7.5e-6"]}
PAPER_STEPS = {"modulated": 28.0, "fixed_step": 33.0, "classic": 54.0}  # Table II, setting A
PAPER_STEPS_B = {"modulated": 30.0, "fixed_step": 36.0, "classic": 65.0}  # Table II, setting B
PAPER_DEMOS, PAPER_PRETRAIN, PAPER_TRIALS = 16, 8000, 50

BUDGET = {
    True: dict(demos=2, pretrain=50, steps=10, eval_episodes=2, max_steps=30, variants={},
               e_threshold=0, seeds=1, overrides=FAST, depth="0.3 mm insertion (paper 3 mm)"),
    # Issue 29: the paper's 16 demonstrations and k = 8000 pretraining updates; 3 seeds x 10
    # evaluation trials = 30 trials per method for the Mann-Whitney claims; 1500 env steps per
    # run, at least the paper's E_m = 200 episodes (2026-12-24, seed 0: 374 and 367 episodes,
    # ~4 steps each with K on and the fed-forward stage; the 2026-12-22 run's 500 steps gave
    # ~57 of ~9 steps), so the paper's E_threshold of 20 episodes applies as it is; ε reaches
    # 0.1 at step 1200.
    False: dict(demos=16, pretrain=8000, steps=1500, eval_episodes=10, max_steps=40,
                variants=VARIANTS, e_threshold=20, seeds=3, overrides=FAST,
                depth="0.3 mm insertion (paper 3 mm)"),
    # --paper-scale: the faithful depth, E_m = 200 episodes of ~60 steps, E_threshold 20,
    # 3 seeds x 17 = 51 trials per method (the paper's 50). Not run: at the 0.67 s per
    # step measured on this 2-core machine, ~8-9 h.
    # Hours per DQfD run: it checkpoints every 500 steps and resumes mid-run.
    "paper": dict(demos=16, pretrain=8000, steps=12000, eval_episodes=17, max_steps=120,
                  variants=VARIANTS, e_threshold=20, seeds=3, overrides=FAITHFUL,
                  train_overrides=TRAIN_TIER, depth="3 mm insertion, the paper's",
                  checkpoint_every=500),
}
FN = "precise_insert.experiments.trials:"
TRIALS_PER_SEED = 3  # DQfD pretrained, DQfD without pretraining, the classic strategy


def learner_settings(b: dict) -> dict:
    """DQfDConfig overrides of the experiment's runs: ε from 1.0 to 0.1 within the run.

    Seed 000 decays ε from 1.0 to 0.1 over its E_m = 200 training episodes; here ε
    falls over the first :data:`~precise_insert.learning.dqfd.EPSILON_FRACTION` of the
    run's ``steps`` and stays at 0.1 for the rest (the library default of 2000 steps
    would leave a 500-step run at ε ≈ 0.8).
    """
    from precise_insert.learning.dqfd import epsilon_steps_for

    return {"epsilon_start": 1.0, "epsilon_end": 0.1,
            "epsilon_steps": epsilon_steps_for(b["steps"])}


def _trials(seeds: list[int], b: dict, demos: str) -> list[Trial]:
    common = dict(overrides=list(b["overrides"]), max_steps=b["max_steps"])
    out = []
    for s in seeds:
        dq = dict(common, demos=demos, steps=b["steps"], eval_episodes=b["eval_episodes"],
                  e_threshold=b["e_threshold"], learner=learner_settings(b),
                  train_overrides=list(b.get("train_overrides", [])),
                  checkpoint_every=b.get("checkpoint_every", 0))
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
    scale = (f"budget: {b['depth']}, {b['demos']} demos (paper "
             f"{PAPER_DEMOS}), {b['pretrain']} pretraining updates (paper {PAPER_PRETRAIN}, "
             f"1/{PAPER_PRETRAIN / b['pretrain']:g}), {b['steps']} training steps, {n} "
             f"evaluation trials per seed (paper {PAPER_TRIALS})")
    pre, cls = results.get("dqfd_pretrained", []), results.get("classic", [])
    settings = [("DQfD, K = e^r", "modulated", pre, "eval_modulated"),
                ("DQfD, fixed step (no K)", "fixed_step", pre, "eval_fixed_step"),
                ("classic force-guided [17]", "classic", cls, "base")]
    rows = []
    for method, key, res, field in settings:
        if not res:  # a partial report: no finished trial of this kind yet
            continue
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
            if not res:
                continue
            ev = [r[field] for r in res]
            paper = PAPER_STEPS_B[key] if var == "clearance_8um" else None
            note = ("Table II setting B (8 um but also 100 um, 1.0 deg pose error)"
                    if paper is not None else "no paper figure for 15 um")
            rows += [Row(method, f"{TASK} {var}", "steps per insertion",
                         _mean([e["steps_per_insertion"] for e in ev]), paper, note),
                     Row(method, f"{TASK} {var}", "success rate",
                         _mean([e["success_rate"] for e in ev]), None, "")]
    if pre and "eval_modulated_train_tier" in pre[0]:
        ev = [r["eval_modulated_train_tier"] for r in pre]
        note = ("the same trained policy on the train tier it trained on (fidelity=train), "
                "beside the faithful row 'DQfD, K = e^r': the transfer (issue 26)")
        rows += [Row("DQfD, K = e^r, on its train tier", TASK, "steps per insertion",
                     _mean([e["steps_per_insertion"] for e in ev]), None, note),
                 Row("DQfD, K = e^r, on its train tier", TASK, "success rate",
                     _mean([e["success_rate"] for e in ev]), None, note)]
    for name in ("dqfd_pretrained", "dqfd_no_pretraining"):
        label = f"DQfD {name.removeprefix('dqfd_').replace('_', ' ')}"
        res = results.get(name, [])
        if not res:
            continue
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
    kinds = (("pretrained", "with pretraining"), ("no_pretraining", "without pretraining"))
    every = {f"{label}, seed {s}": progress_columns(
        out_dir / "runs" / f"dqfd_{name}" / f"seed{s}" / "progress.csv", cols)
        for name, label in kinds for s in seeds}
    runs = {label: every[f"{label}, seed {seeds[0]}"] for _, label in kinds}
    fig6 = curves_figure([("env steps", "score (episode return)",
                           {k: (v["steps"], v["return"]) for k, v in every.items()})],
                         title=f"s000 Fig. 6: DQfD score over training steps (seeds {seeds})")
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


S000Report = ClaimsReport  # claims, machine (issue 29); a partial report's progress


def machine() -> dict:
    """CPU model, ``nproc``, torch version and the trials' torch threads (one each)."""
    import torch

    from precise_insert.experiments.report import cpu_model

    return {"cpu": cpu_model(), "nproc": os.cpu_count(), "torch": torch.__version__,
            "torch_threads_per_trial": 1, "python": platform.python_version()}


def claims(out_dir: Path, seeds: list[int], b: dict) -> list[dict]:
    """Seed 000's headline claims from the stored episodes (see :mod:`.s000_claims`)."""
    from precise_insert.experiments.plots import progress_columns
    from precise_insert.experiments.s000_claims import (
        episodes_of,
        pretraining_claim,
        steps_claim,
        steps_until_score_positive,
    )

    runs = Path(out_dir) / "runs"

    def ev(kind: str, name: str) -> list[dict]:
        return episodes_of([runs / kind / f"seed{s}" / f"eval_{name}.json" for s in seeds])

    m = b["max_steps"]
    out = [
        steps_claim("DQfD with K = e^r needs fewer steps per insertion than the classic "
                    "strategy [17] (10 um clearance)", "28 vs 54 steps (Table II, setting A)",
                    ev("dqfd_pretrained", "modulated"), ev("classic", "classic_base"),
                    name_a="DQfD K", name_b="classic", max_steps=m),
        steps_claim("DQfD with the fixed step (the learned policy, no K) needs fewer steps "
                    "than the classic strategy [17]", "33 vs 54 steps (Table II, setting A)",
                    ev("dqfd_pretrained", "fixed_step"), ev("classic", "classic_base"),
                    name_a="DQfD fixed step", name_b="classic", max_steps=m),
    ]
    paper_var = {"clearance_8um": "30 vs 65 steps (Table II, setting B: 8 um, but 100 um / "
                                  "1.0 deg pose error)",
                 "clearance_15um": "no Table II figure for 15 um"}
    for var in b["variants"]:
        out.append(steps_claim(
            f"DQfD with K = e^r needs fewer steps than the classic strategy, {var}",
            paper_var.get(var, ""), ev("dqfd_pretrained", f"modulated_{var}"),
            ev("classic", f"classic_{var}"), name_a="DQfD K", name_b="classic", max_steps=m))
    positive = {}
    for name in ("dqfd_pretrained", "dqfd_no_pretraining"):
        positive[name] = []
        for s in seeds:
            cols = progress_columns(runs / name / f"seed{s}" / "progress.csv",
                                    ("steps", "return"))
            positive[name].append(steps_until_score_positive(cols["steps"], cols["return"]))
    out.append(pretraining_claim(positive["dqfd_pretrained"], positive["dqfd_no_pretraining"],
                                 budget=b["steps"]))
    return out


def run(*, quick: bool, seeds: int | None, out_dir: Path, backend: str,
        ray_address: str | None, paper_scale: bool = False) -> ExperimentReport:
    """Run s000 into ``out_dir`` (resumable); see the module docstring.

    ``paper_scale``: the paper's depth, episodes and trial count (``BUDGET["paper"]``,
    hours).
    """
    if quick and paper_scale:
        raise ValueError("quick and paper_scale exclude each other")
    b = BUDGET["paper" if paper_scale else bool(quick)]
    seed_list = list(range(seeds if seeds is not None else b["seeds"]))
    out_dir = Path(out_dir)
    demo = run_sweep([Trial("demos", FN + "record_demos", 100,
                            dict(kind="discrete", scenario=TASK, overrides=list(b["overrides"]),
                                 episodes=b["demos"], max_steps=b["max_steps"]))],
                     out_dir=out_dir, backend="local", workers=1)[0]
    trials = _trials(seed_list, b, demo["path"])
    results = run_sweep(trials, out_dir=out_dir / "runs", backend=backend,
                        ray_address=ray_address)
    return _report(out_dir, list(zip(trials, results, strict=True)), b, seed_list, quick)


def _report(out_dir: Path, finished: list[tuple[Trial, dict]], b: dict, seed_list: list[int],
            quick: bool) -> S000Report:
    """Rows from every finished trial; claims and figures over the seeds with all three."""
    by_kind: dict[str, list[dict]] = {}
    for t, r in finished:
        by_kind.setdefault(t.name.split("/")[0], []).append(r)
    done = Counter(t.seed for t, _ in finished)
    complete = [s for s in seed_list if done[s] == TRIALS_PER_SEED]
    report = S000Report("s000", bool(quick), seed_list, rows=_rows(by_kind, b),
                        claims=claims(out_dir, complete, b) if complete else [],
                        machine=machine())
    report.figures = _figures(out_dir, complete) if complete else []
    return report


def partial_report(out_dir: Path, *, paper_scale: bool = True, quick: bool = False,
                   seeds: int | None = None) -> S000Report:
    """The report of a sweep cut short: the trials with a ``result.json`` only (runs nothing).

    Rows pool every finished trial; the claims and figures take the seeds whose three
    trials have all finished (none until one has); ``progress`` counts the trials.
    """
    if quick and paper_scale:
        raise ValueError("quick and paper_scale exclude each other")
    b = BUDGET["paper" if paper_scale else bool(quick)]
    seed_list = list(range(seeds if seeds is not None else b["seeds"]))
    out_dir = Path(out_dir)
    trials = _trials(seed_list, b, "")
    finished = finished_trials(trials, out_dir / "runs")
    report = _report(out_dir, finished, b, seed_list, quick)
    report.progress = {"trials_finished": len(finished), "trials": len(trials)}
    return report
