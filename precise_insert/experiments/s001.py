"""Experiment s001: seed 001's GMR initial policy and NAF residual on pin_header (and triode).

1. Record scripted force-guided demonstrations (StageStepDemonstrator on
   Insertion-v0; the paper used 4) and fit the GMR initial policy to them.
2. Per learner seed, in parallel through the sweep runner: the GMR policy
   alone (zero residual), NAF residual on GMR (the paper's method), DDPG
   residual on GMR (the core's DDPG, ``learning.td3.DDPG``, with seed 001's
   settings ``trials.S001_DDPG``: the paper gives none, ours are TD3's
   widths, learning rates and Polyak τ), and NAF without the initial policy
   (the paper's ANAF: the learner's action is the whole stage step).
3. Each trained policy is evaluated on the same fixed seeds: steps per
   insertion and the mean over trials of the maximum radial force f_m.

"Episodes until stable", two criteria, each its own row: the paper's (the
reward "is considered to convergence if its variation is less than 1"; ours:
the first episode after which max − min of the seed-mean episode return over
every trailing window of 10 episodes stays < 1,
``trials.episodes_until_reward_stable``) and a success criterion (the first
episode after which every trailing 10-episode success rate stays >= 0.9,
``trials.episodes_until_stable``), which saturates at its first window when
the GMR base already inserts every episode. None when a run never gets there.
Paper figures: § IV-B-3 / Fig. 9 (episodes: NAF ~160, DDPG ~200, ANAF ~250),
§ IV-C-1 / Fig. 10 (41 steps initial policy, 25 learned) and Table II
(proposed 25 steps, f_m 12.24 mN; the 31 steps / 19.50 mN there are the paper's
"Method [13]", not DDPG: the paper reports no DDPG steps or f_m).

Seed 001's end conditions are on (issue 29): an episode fails (r₂ = −1, the
env's failure "radial_force") when the radial force f_r leaves [0, 30] mN
(:data:`RADIAL_STOP`, ``termination.radial_force_limit``), and ends after
k_max = 50 steps. Our one departure from the paper's reward: the learners train
with a failure also costing each step it cuts off at the worst r₂ (−1,
:data:`FAILURE_PRICE`), since the paper's single −1 pays failing early; the
reward criterion and Fig. 9's reward curve are on the paper's reward (the
price taken back out). The residual over the GMR step is bounded by
:data:`RESIDUAL_LIMIT` (seed 001's a_m^μ, eq 29, no value given; ours [1, 1, 20] µm) and
NAF's adaptive exploration runs in our action units (:data:`NAF_EXPLORATION`): at the GMR's
own step limit the exploration alone broke GMR's insertions and the learners learned to
hover (both measured, the comments there). ``table.json`` carries the computed ``claims``
(:mod:`precise_insert.experiments.s001_claims`) and the ``machine``.

The task: pin_header at its own depth (0.2 mm standoff, 1.0 mm insertion) with the
paper's four pins, each off the nominal pitch by :data:`PITCH_ERRORS` (:data:`HEADER`);
``--quick`` runs one pin on the fast variant (:data:`FAST_PIN`, 50 µm standoff, 0.3 mm
insertion, a smoke run). The full run: the paper's 5 seeds and ≥ 20 evaluation trials per
method, 1600 training steps per run (≈ 55 episodes at this depth, the paper's 160–250; 93 min
on two workers, 2026-12-24);
``--paper-scale`` 8000 steps (≈ 5× the episodes). Both add the triode (3 pins, fast variant)
for GMR alone (6 trials per seed) and NAF (one seed, :data:`TRIODE_TRIALS` trials).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from precise_insert.experiments.report import ClaimsReport, ExperimentReport, Row, save_figure
from precise_insert.experiments.sweep import Trial, finished_trials, run_sweep

# The stage executes each GMR step (seed 001's position-controlled stage): the admittance
# feeds the target forward and only the contact offset yields (issue 29). With the default
# spring reference the target is followed at D/K = 0.65 s, the steps pile up, and the
# demonstrations peak at 54-80 mN, GMR alone at 0.2-0.9 N inserting 2 of 6 (2026-12-23);
# fed forward: demonstrations 3-19 mN, GMR alone 6/6 in 20.5 steps at 17-35 mN.
STAGE = ["controller.admittance.reference=feedforward"]
FAST = ["robot.standoff=5e-5", "insertion_depth=3e-4", *STAGE]
FAST_PIN = ["peg.num_pins=1", *FAST]
# Seed 001's four-pin header "with slight interference from pitch errors" (issue 29): each
# pin off the nominal 2.54 mm pitch by these offsets (m, ours: the paper gives none), the
# holes on it. The largest pin-to-pin error, 8 µm, lies inside the 10 µm radial clearance:
# the built-in strategy inserts with ±6 µm untouched and jams with ±15 µm
# (tests/test_strategies.py), so the errors load the pins without locking them.
PITCH_ERRORS = (4e-6, -3e-6, 5e-6, -2e-6)
PIN_OFFSETS = f"peg.pin_offsets=[{','.join(f'{e:g}' for e in PITCH_ERRORS)}]"
# The header at pin_header's own depth (0.2 mm standoff, 1.0 mm insertion), the full and
# paper runs' task: there the demonstrations take 40.25 steps and GMR alone 44.5 (seed 001's
# GMR: 41), leaving the residual the room the paper's 41 -> 25 needs; on the fast variant
# (HEADER_FAST, the 2026-12-24 runs) GMR alone took 17.8 steps, fewer than the paper's learned
# policy (docs/experiments/s001_depth).
HEADER = [PIN_OFFSETS, *STAGE]
HEADER_FAST = [PIN_OFFSETS, *FAST]
METHODS = {  # trial kind -> (label, algorithm, base)
    "naf_gmr": ("NAF residual on GMR", "naf", "gmr"),
    "ddpg_gmr": ("DDPG residual on GMR", "ddpg", "gmr"),
    "naf_no_initial": ("NAF without initial policy (ANAF)", "naf", "none"),
}
PAPER_EPISODES = {"naf_gmr": 160.0, "ddpg_gmr": 200.0, "naf_no_initial": 250.0}  # Fig. 9
PAPER_STEPS = {"gmr_alone": 41.0, "naf_gmr": 25.0}  # Fig. 10, Table II
PAPER_FM_MN = {"naf_gmr": 12.24}  # Table II (mean of 4 trials)
PAPER_TRIODE_STEPS = 42.0  # Fig. 12, the learned policy on the triode
PAPER_SEEDS, PAPER_TRIALS = 5, 20
STABLE_WINDOW, REWARD_TOLERANCE = 10, 1.0  # episodes; seed 001: "variation less than 1"

RADIAL_STOP = 0.03  # N: seed 001 §IV-A, failure when f_r leaves [0, 30] mN
K_MAX = 50  # seed 001 §IV-A: k_max = 50 steps per episode
# Our departure from seed 001's reward: a failure stop also costs each step it cuts off at
# the worst r2 (-1). With the paper's -1 once at the stop, failing early paid: the
# 2026-12-23 run (EXPERIMENTS.md "Issue 29 full run") had DDPG's failed training episodes
# return -3.67 against -4.36 for its insertions. Learners train on the priced reward; the
# reward criterion and the curves stay on seed 001's (trials.unpriced_returns). NAF's
# adaptive exploration sees the priced r on the failing step (one per episode): its
# Δr = r − r^in enters through tanh, so that step widens σ by at most (1 + ξ) instead of
# about (1 + 0.3 ξ).
FAILURE_PRICE = -1.0
# Seed 001's a_m^mu (eq 29, "the designed threshold to limit action exploration"; no value
# given): the bound of the residual over the GMR step [dx, dy, dz], m (ours). At the GMR's own
# step limit [20, 20, 40] um NAF's initial noise alone (sigma0 = 0.3 action units, no
# learning) cut GMR's header insertions from 13/20 to 2/10 and the learners hovered (header
# run 2026-12-24: NAF, DDPG 0/30); [5, 5, 20] um kept the noise at 13/20, but a learned
# lateral bias integrates step after step: DDPG there trained 13/52 insertions and evaluated
# 0/6 (radial_force). At [1, 1, 20] um, seed 0: DDPG inserted in 57 of its first 99 training
# episodes and evaluated 5/6 in 20 steps at 19 mN (docs/experiments/s001_residual_limit).
RESIDUAL_LIMIT = (1e-6, 1e-6, 2e-5)
# NAF's adaptive exploration (eqs 27-28) in our action units (fractions of a_m^mu): the
# paper's kappa = 0.8 reads as um against its um-resolution stage, i.e. 0.04 of the 20 um
# axial bound; the bounds are ours (safety, like eq 29). With kappa 0.8, |delta| <= 0.5 and
# sigma <= 1 both ran to their bounds within 10 episodes (delta_r < 0 on most steps) and
# NAF evaluated 0/6; with these: 3/6 (seed 0, docs/experiments/s001_residual_limit).
NAF_EXPLORATION = {"kappa": 0.04, "delta_max": 0.1, "sigma_max": 0.3}

# The learned policy's evaluation trials on the triode (one seed): at 5/6 inserted (the
# 2026-12-24 run) the Wilson interval reached down to 44 %, and >= 12 trials put its lower end
# above 50 % at that rate.
TRIODE_TRIALS = 12
BUDGET = {
    # quick: one pin (a smoke run of the code path, 4x cheaper); full and paper: the header
    True: dict(demos=2, steps=40, eval_episodes=2, max_steps=K_MAX, seeds=1, triode=False,
               four_pins=False, triode_eval_episodes=2),
    False: dict(demos=4, steps=1600, eval_episodes=6, max_steps=K_MAX, seeds=5, triode=True,
                four_pins=True, triode_eval_episodes=TRIODE_TRIALS),
    # paper: the header's learners train on pin_header's train tier (the pins' modulus
    # keeps the force; transfer drop 5 points, BENCHMARKS.md) and are evaluated on the
    # faithful header; 8000-step trials checkpoint, so a cut sweep resumes mid-trial.
    "paper": dict(demos=4, steps=8000, eval_episodes=6, max_steps=K_MAX, seeds=5,
                  triode=True, four_pins=True, triode_eval_episodes=TRIODE_TRIALS,
                  train_tier=True, checkpoint_every=1000),
}
TRAIN_TIER = ["fidelity=train"]  # pin_header's (scenarios.TRAIN_TIERS); the triode has none
HEADER_NOTE = "four-pin header with pitch errors at the preset's depth (1.0 mm insertion)"
PAPER_SCALE = True  # `experiment s001 --paper-scale` runs BUDGET["paper"]
LOOP = {"learning_starts": 32, "batch_size": 32}
# seed 001's hierarchical reward (r1 = 1 - k/k_max, fuzzy r2): it also gives NAF's adaptive
# exploration its r^in (learning/naf_exploration.py)
REWARD = "hierarchical"
FN = "precise_insert.experiments.trials:"


def _tasks(b: dict) -> dict[str, list[str]]:
    """Task name -> scenario overrides for budget ``b``."""
    header = HEADER if b["four_pins"] else FAST_PIN
    return {"pin_header": list(header), **({"triode": FAST} if b["triode"] else {})}


def _trials(seeds: list[int], b: dict, demos: dict[str, str]) -> list[Trial]:
    out = []
    for task, overrides in _tasks(b).items():
        common = dict(demos=demos[task], scenario=task, overrides=overrides,
                      max_steps=b["max_steps"], radial_force_limit=RADIAL_STOP)
        for s in seeds:
            out.append(Trial(f"{task}/gmr_alone/seed{s}", FN + "eval_gmr_alone", s,
                             dict(common, episodes=b["eval_episodes"])))
            kinds = METHODS if task == "pin_header" else {"naf_gmr": METHODS["naf_gmr"]}
            for kind, (_, algorithm, base) in kinds.items():
                if task == "triode" and s != seeds[0]:
                    continue  # the triode runs once: it is the slowest task
                out.append(Trial(f"{task}/{kind}/seed{s}", FN + "train_residual", s,
                                 dict(common, algorithm=algorithm, base=base, steps=b["steps"],
                                      eval_episodes=b["triode_eval_episodes"]
                                      if task == "triode" else b["eval_episodes"], loop=LOOP,
                                      reward=REWARD, residual_limit=list(RESIDUAL_LIMIT),
                                      learner=dict(NAF_EXPLORATION) if algorithm == "naf"
                                      else None,
                                      failure_remaining_step_reward=FAILURE_PRICE,
                                      **_tier_params(task, b))))
    return out


def _tier_params(task: str, b: dict) -> dict:
    """Training on the header's train tier and checkpoints, where the budget asks for them."""
    out = {}
    if b.get("train_tier") and task == "pin_header":
        out["train_overrides"] = list(TRAIN_TIER)
    if b.get("checkpoint_every"):
        out["checkpoint_every"] = b["checkpoint_every"]
    return out


def _mean(values) -> float | None:
    vals = [float(v) for v in values if v is not None]
    return sum(vals) / len(vals) if vals else None


def _mn(value: float | None) -> float | None:
    return None if value is None else 1e3 * value


def _n(value_mn: float | None) -> float | None:
    return None if value_mn is None else 1e-3 * value_mn


def _rows(results: dict[tuple[str, str], list[dict]], b: dict) -> list[Row]:
    scale = ("scaled: pin_header = "
             f"{HEADER_NOTE if b['four_pins'] else 'one pin, fast variant (quick)'}, "
             "triode = fast variant (0.3 mm insertion), "
             f"{b['steps']} training steps per run, "
             f"{b['eval_episodes']} evaluation trials per seed (paper {PAPER_TRIALS}), "
             f"failure stop at f_r > {RADIAL_STOP * 1e3:g} mN, k_max = {b['max_steps']}, "
             f"learners trained with a failure priced {FAILURE_PRICE:g} per step cut off "
             "(ours)"
             + ("; the header's learners trained on pin_header's train tier (fidelity=train), "
                "evaluated on the faithful header" if b.get("train_tier") else ""))
    rows = []
    for (task, kind), res in results.items():
        label = "GMR initial policy alone" if kind == "gmr_alone" else METHODS[kind][0]
        ev = [r if kind == "gmr_alone" else r["eval"] for r in res]
        steps_paper = PAPER_STEPS.get(kind) if task == "pin_header" else (
            PAPER_TRIODE_STEPS if kind == "naf_gmr" else None)
        note = scale + (f", {len(res)} seeds (paper {PAPER_SEEDS})" if kind != "gmr_alone"
                        else "")
        if task == "pin_header" and kind == "ddpg_gmr":
            note += "; the paper's 31 steps / 19.50 mN (Table II) are Method [13], not DDPG"
        rows += [
            Row(label, task, "steps per insertion",
                _mean(e["steps_per_insertion"] for e in ev), steps_paper, note),
            Row(label, task, "success rate", _mean(e["success_rate"] for e in ev), None, ""),
            Row(label, task, "f_m mean max radial force (mN)",
                _mn(_mean(e["mean_max_radial_force_N"] for e in ev)),
                PAPER_FM_MN.get(kind) if task == "pin_header" else None,
                "paper: Table II (in mN); the same figure in N is the next row"
                if kind in PAPER_FM_MN and task == "pin_header" else ""),
            Row(label, task, "f_m mean max radial force (N)",
                _mean(e["mean_max_radial_force_N"] for e in ev),
                _n(PAPER_FM_MN.get(kind)) if task == "pin_header" else None, ""),
        ]
        if kind != "gmr_alone":
            rows += _stability_rows(label, task, kind, res)
            rows.append(Row(label, task, "training episodes", _mean(r["episodes"] for r in res),
                            None, f"{b['steps']} env steps per run"))
    return rows


def _stability_rows(label: str, task: str, kind: str, res: list[dict]) -> list[Row]:
    """Both "episodes until stable" criteria: the paper's (reward) and ours (success)."""
    from precise_insert.experiments.trials import episodes_until_reward_stable

    stable = [r["episodes_until_stable"] for r in res]
    reached = [s for s in stable if s is not None]
    per_seed = [r["episodes_until_reward_stable"] for r in res]
    n = min(len(r["returns"]) for r in res)
    mean_curve = [sum(r["returns"][i] for r in res) / len(res) for i in range(n)]
    paper = PAPER_EPISODES.get(kind) if task == "pin_header" else None
    return [
        Row(label, task, "episodes until stable, reward criterion (seed-mean return varies "
            f"< {REWARD_TOLERANCE:g} over {STABLE_WINDOW})",
            episodes_until_reward_stable(mean_curve, window=STABLE_WINDOW,
                                         tolerance=REWARD_TOLERANCE), paper,
            f"paper's criterion (Sec. IV-B-3: reward variation < 1; window ours) on the mean "
            f"of {len(res)} seed(s) over their first {n} episodes; per seed {per_seed} "
            "(None = not reached)"),
        Row(label, task, f"episodes until stable, success criterion (rate >= 0.9 over "
            f"{STABLE_WINDOW})", _mean(reached), None,
            f"ours, not the paper's: {len(reached)}/{len(stable)} seeds reached it (mean over "
            "those); saturates when the base policy already inserts every episode"),
    ]


def _figures(out_dir: Path, seeds: list[int]) -> list[str]:
    from precise_insert.experiments.plots import curves_figure, progress_columns

    paths = {kind: out_dir / "runs" / "pin_header" / kind / f"seed{seeds[0]}" / "progress.csv"
             for kind in METHODS}
    if not all(p.exists() for p in paths.values()):
        return []  # a partial report: a header method's first seed has no log yet
    runs = {}
    for kind, (label, _, _) in METHODS.items():
        path = paths[kind]
        runs[label] = progress_columns(path, ("return", "episode_length", "max_radial_force",
                                              "success"))
        failed = (runs[label]["success"] == 0) & (runs[label]["episode_length"] < K_MAX)
        # seed 001's reward: the failure price taken back out (trials.unpriced_returns)
        runs[label]["return"] = runs[label]["return"] - np.where(
            failed, FAILURE_PRICE * (K_MAX - runs[label]["episode_length"]), 0.0)

    def by_episode(name):
        return {k: (range(1, v[name].size + 1), v[name]) for k, v in runs.items()}

    fig = curves_figure(
        [("episode", "reward (episode return)", by_episode("return")),
         ("episode", "steps per episode", by_episode("episode_length")),
         ("episode", "peak radial force (N)", by_episode("max_radial_force"))],
        title=f"s001 Fig. 9: learning curves on pin_header (seed {seeds[0]}), "
              "mean and 90 % band over 10 episodes",
        band_window=10)
    return [save_figure(fig, out_dir / "fig9_learning_curves.png")]


S001Report = ClaimsReport  # claims, machine; a partial report's progress


def run(*, quick: bool, seeds: int | None, out_dir: Path, backend: str,
        ray_address: str | None, paper_scale: bool = False) -> ExperimentReport:
    """Run s001 into ``out_dir`` (resumable); see the module docstring."""
    if quick and paper_scale:
        raise ValueError("quick and paper_scale exclude each other")
    b = BUDGET["paper" if paper_scale else bool(quick)]
    seed_list = list(range(seeds if seeds is not None else b["seeds"]))
    out_dir = Path(out_dir)
    tasks = _tasks(b)
    demo_trials = [Trial(f"demos/{task}", FN + "record_demos", 100,
                         dict(kind="continuous", scenario=task, overrides=ov,
                              episodes=b["demos"], max_steps=b["max_steps"]))
                   for task, ov in tasks.items()]
    recorded = run_sweep(demo_trials, out_dir=out_dir, backend="local")
    demos = {task: r["path"] for task, r in zip(tasks, recorded, strict=True)}
    trials = _trials(seed_list, b, demos)
    results = run_sweep(trials, out_dir=out_dir / "runs", backend=backend,
                        ray_address=ray_address)
    return _report(out_dir, list(zip(trials, results, strict=True)), b, seed_list, quick)


def _report(out_dir: Path, finished: list[tuple[Trial, dict]], b: dict, seed_list: list[int],
            quick: bool) -> S001Report:
    """Rows, claims and the Fig. 9 curves from the (trial, result) pairs in ``finished``."""
    from precise_insert.experiments import s001_claims
    from precise_insert.experiments.s000 import machine

    grouped: dict[tuple[str, str], list[dict]] = {}
    for t, r in finished:
        task, kind, _ = t.name.split("/")
        grouped.setdefault((task, kind), []).append(r)
    report = S001Report("s001", bool(quick), seed_list, rows=_rows(grouped, b))
    report.claims = s001_claims.claims(out_dir / "runs", grouped, b)
    report.machine = machine()
    report.figures = _figures(out_dir, seed_list)
    return report


def partial_report(out_dir: Path, *, paper_scale: bool = True, quick: bool = False,
                   seeds: int | None = None) -> S001Report:
    """The report of a sweep cut short: the trials with a ``result.json`` only (runs nothing).

    ``progress`` in the JSON counts them against the sweep's trials; the Fig. 9
    curves are drawn once the first seed of each header method has its log.
    """
    if quick and paper_scale:
        raise ValueError("quick and paper_scale exclude each other")
    b = BUDGET["paper" if paper_scale else bool(quick)]
    seed_list = list(range(seeds if seeds is not None else b["seeds"]))
    out_dir = Path(out_dir)
    trials = _trials(seed_list, b, {task: "" for task in _tasks(b)})
    finished = finished_trials(trials, out_dir / "runs")
    report = _report(out_dir, finished, b, seed_list, quick)
    report.progress = {"trials_finished": len(finished), "trials": len(trials)}
    return report
