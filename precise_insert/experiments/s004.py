"""Seed 004: Qgraph-bounded DDPG vs DDPG on shaft_bearing over the paper's hyperparameter grid.

Paper: critic learning rate in {1e-5, 1e-4, 1e-3, 1e-2} (actor one tenth)
× {10, 50} training iterations per 20-step cycle = 8 settings, 3 seeds, 40
training episodes (≤ 1000 steps) and 8 test episodes (≤ 200 steps); the
figure of merit is the mean test time (steps to insert, 200 when it fails).
QG beats every random baseline in 6 of 8 settings, DDPG in 1 of 8 (Fig. 4);
Fig. 5 the best and worst test-time curves; Fig. 7 the sparse-reward and
300-transition-memory variants; Fig. 2 the 100-state chain toy.

Our env (runs.py's seed-004 defaults): Insertion-v0 with the hybrid base on
shaft_bearing and the sparse −1/0 reward. Test time is :func:`test_time`
(an unsolved episode, also one ended early by a force limit or a jam, counts
``max_steps``); tests run after every ``eval_every`` training steps
(``test_curve.json`` in each run folder; the full run tests once, at the
end), and Fig. 5 draws them beside each training episode's time
(:func:`train_times`), as the paper's Fig. 5 shows train and test.

Random baselines (§ VI-A): the actor replaced by random residual torques in
the same ±3 N·m range, uniform, Gaussian ("normal") and Ornstein-Uhlenbeck
(θ = 1, dt = 0.01) with several σ (the paper gives no σ; ours are in
:data:`RANDOM_FULL` / :data:`RANDOM_QUICK`), see
:mod:`precise_insert.experiments.random_residuals`. A setting "beats random"
when its mean test time is below every random baseline's (Fig. 4: "entries
beating all random baselines").

Variants (Fig. 7) at each algorithm's best grid setting (lowest mean test
time, found by the grid first): the other reward (the grid runs the sparse
−1/0 reward of :data:`GRID_REWARD`; the variant the dense pose reward,
``RunSpec.reward = "pose"``, which puts QG-DDPG's Qgraph in dense mode) and
the 300-transition memory. The paper's grid used its dense reward and ran
sparse as the variant; ours is the other way round (the grid's sparse reward
is what the test time measures), so the dense row sits beside the grid's
sparse one at the same setting.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from precise_insert.experiments.random_residuals import RandomResidual
from precise_insert.experiments.report import ExperimentReport, Row, end_reason_counts, save_figure
from precise_insert.experiments.sweep import Trial, run_sweep

TASK = "shaft_bearing"
GRID = [(lr, it) for lr in (1e-5, 1e-4, 1e-3, 1e-2) for it in (10, 50)]
ALGOS = {"ddpg": ("DDPG", 1.0), "qg-ddpg": ("QG-DDPG", 6.0)}  # paper settings beating random
PAPER_BEST_RANDOM = 32.0  # § VI-A: uniform, the best random baseline, 32 steps on average
GRID_REWARD, VARIANT_REWARD = "sparse", "pose"
RANDOM_FULL = [RandomResidual("uniform"), RandomResidual("normal", 1.0),
               RandomResidual("normal", 3.0), RandomResidual("ou", 1.0),
               RandomResidual("ou", 3.0)]  # σ in N·m: 1/3 and 1 of the ±3 N·m range
RANDOM_QUICK = [RandomResidual("uniform"), RandomResidual("normal", 1.0),
                RandomResidual("ou", 3.0)]
# Full: <= 30 min on two idle cores (measured, EXPERIMENTS.md). The deterministic tests of a
# policy that does not insert run their whole 200 steps, so the test is the dearest part: one
# test episode at the end (the random baselines run it and the next seed); Fig. 5 takes the
# training episodes' times for its curve.
_FULL = dict(seeds=1, steps=200, max_steps=200, eval_every=200, test_episodes=1, grid=GRID,
             variant_steps=200, random=RANDOM_FULL, random_episodes=2, loop={},
             fig2=dict(seeds=(0, 1, 2), updates=2000))
# --paper-scale: the paper's 3 seeds and 8 test episodes (also per random baseline), and its
# 40 training episodes at our 200-step episodes (8000 steps), tests every 2000 (~20 h idle).
_PAPER = dict(_FULL, seeds=3, steps=8000, eval_every=2000, test_episodes=8,
              variant_steps=8000, random_episodes=8, fig2=dict(seeds=(0, 1, 2), updates=6000))
PAPER_SCALE = True  # `experiment s004 --paper-scale` runs _PAPER
# --quick checks the outputs only (<= 3 min on two idle cores): 40 training steps with
# updates from step 20 on batches of 16, episodes and tests <= 20 steps.
_QUICK = dict(seeds=1, steps=40, max_steps=20, eval_every=20, test_episodes=1,
              grid=[(1e-3, 10)], variant_steps=20, random=RANDOM_QUICK, random_episodes=1,
              loop=dict(learning_starts=20, batch_size=16),
              fig2=dict(seeds=(0,), updates=400, snapshot_every=50))
BIG_MEMORY = 100_000
_FN = "precise_insert.experiments.s004:"


def _name(algo: str, lr: float, it: int) -> str:
    return f"{algo}/lr{lr:.0e}_it{it}"


def test_time(episodes: list[dict], max_steps: int) -> float:
    """Mean test time, steps: an episode's steps when it inserts, ``max_steps`` otherwise.

    As in the paper (200 = not solved), an episode that ends early without
    inserting (force limit, jam, workspace) counts as unsolved.
    """
    if not episodes:
        raise ValueError("episodes must not be empty")
    return float(np.mean(_episode_times(episodes, max_steps)))


def test_time_sem(episodes: list[dict], max_steps: int) -> float:
    """Standard error of :func:`test_time`'s mean, steps (0 for a single episode)."""
    t = _episode_times(episodes, max_steps)
    return float(np.std(t, ddof=1) / np.sqrt(len(t))) if len(t) > 1 else 0.0


def _episode_times(episodes: list[dict], max_steps: int) -> list[float]:
    """Each episode's time, steps: its steps when it inserted, ``max_steps`` otherwise."""
    return [float(e["steps"]) if e["success"] else float(max_steps) for e in episodes]


def learner_trial(*, out_dir: Path, seed: int, algorithm: str, critic_lr: float,
                  gradient_steps: int, steps: int, max_steps: int, eval_every: int,
                  test_episodes: int, buffer_size: int, reward: str = "",
                  loop: dict | None = None) -> dict:
    """Train DDPG or QG-DDPG with one grid setting, testing every ``eval_every`` steps.

    One training run (the core's loop): its evaluation (``LoopConfig.eval_every``,
    at the first episode end after every ``eval_every`` steps) runs
    ``test_episodes`` deterministic episodes on the fixed evaluation seeds, and a
    callback records each as one point of the test-time curve; the policy at
    the end of training is tested too when the last evaluation came earlier.

    Args:
        reward: ``RunSpec.reward`` ("" = the seed-004 sparse −1/0, "pose" = dense).
        loop: further LoopConfig overrides (the quick run's small batches).
    """
    from precise_insert.atomic import write_text_atomically
    from precise_insert.learning.runs import RunSpec, build_run, write_spec

    if not 1 <= eval_every <= steps:
        raise ValueError(f"eval_every must be in [1, steps={steps}], got {eval_every!r}")
    spec = RunSpec(algorithm=algorithm, seed=seed, max_episode_steps=max_steps,
                   buffer_size=buffer_size, reward=reward,
                   learner={"critic_lr": critic_lr, "actor_lr": critic_lr / 10},
                   loop={**(loop or {}), "gradient_steps": gradient_steps,
                         "eval_every": eval_every, "eval_episodes": test_episodes})
    write_spec(spec, out_dir)
    run = build_run(spec)
    curve, evaluated = [], []

    def record(trainer, event: str, result: dict) -> None:
        if event != "evaluation":
            return
        curve.append({"steps": trainer.counters.steps, "episodes": trainer.counters.episodes,
                      "test_time": test_time(result["episodes"], max_steps),
                      "test_time_sem": test_time_sem(result["episodes"], max_steps)})
        evaluated.extend(result["episodes"])
        record.last = result

    record.last = None
    trainer = run.trainer(out_dir, overwrite=True, callbacks=[record])  # a cut trial starts over
    trainer.learn(steps)
    if not curve or curve[-1]["steps"] != trainer.counters.steps:
        record(trainer, "evaluation", trainer.evaluate(test_episodes))
    run.env.close()
    write_text_atomically(Path(out_dir) / "test_curve.json", json.dumps(curve, indent=1))
    return {"test_time": curve[-1]["test_time"], "success_rate": record.last["success_rate"],
            "curve": curve, "end_reasons": end_reason_counts(evaluated),
            "train_times": train_times(Path(out_dir) / "progress.csv", max_steps)}


def train_times(progress_csv: Path, max_steps: int) -> list[float]:
    """Each finished training episode's time, steps, scored as :func:`test_time` scores a test.

    The episode cut off by the step budget is left out (it neither inserted
    nor ran to its limit).
    """
    from precise_insert.experiments.plots import finished_episodes

    rows = finished_episodes(progress_csv)
    return _episode_times([{"steps": int(r["episode_length"]), "success": int(r["success"])}
                           for r in rows], max_steps)


def random_trial(*, out_dir: Path, seed: int, max_steps: int, episodes: int, kind: str,
                 sigma: float = 0.0) -> dict:
    """A random baseline's test time: random residual torques instead of the actor.

    The torques of episode j come from :meth:`RandomResidual.episode` with a
    generator seeded by (``seed``, j) on the evaluation seeds of the learners'
    tests (the one rollout, :func:`precise_insert.learning.rollout.evaluate`);
    ``episodes.json`` keeps each episode's row (steps, end, peak contact force).
    """
    from precise_insert.atomic import write_text_atomically
    from precise_insert.learning.core import eval_seeds
    from precise_insert.learning.rollout import SequencePolicy, evaluate
    from precise_insert.learning.runs import RunSpec, build_run

    process = RandomResidual(kind, sigma)
    run = build_run(RunSpec(algorithm="ddpg", seed=seed, max_episode_steps=max_steps),
                    with_buffer=False)
    env = run.env
    scale = process.limit / np.asarray(env.action_space.high, dtype=float)  # N·m per unit
    n = env.action_space.shape[0]
    policy = SequencePolicy(lambda j: (process.episode(
        max_steps, n, np.random.default_rng([seed, j])) / scale).astype(np.float32))
    rows = evaluate(env, policy, seeds=eval_seeds(seed, episodes),
                    radial_force=run.radial_force)["episodes"]
    env.close()
    write_text_atomically(Path(out_dir) / "episodes.json", json.dumps(rows, indent=1))
    return {"test_time": test_time(rows, max_steps), "label": process.label,
            "success_rate": float(np.mean([r["success"] for r in rows])),
            "end_reasons": end_reason_counts(rows)}


def fig2_trial(*, out_dir: Path, seed: int, seeds: list[int], **kwargs) -> dict:
    """Seed 004 Fig. 2 chain toy (:mod:`.s004_fig2`); returns the scalar summaries per condition."""
    from precise_insert.experiments import s004_fig2 as fig2

    result = fig2.measure(seeds=tuple(seeds), **kwargs)
    save_figure(fig2.figure(result), Path(out_dir) / "fig2_chain.png")
    keys = ("spread_k_le_10", "spread_k_gt_50", "abs_err_mean", "frac_below_lower")
    return {c: {k: float(result[c][k]) for k in keys} for c in result}


def first_sweep(cfg: dict, n_seeds: int) -> list[Trial]:
    """The first sweep's trials, in the order the pool starts them.

    The bar (random baselines) and the toy first, then each grid setting for
    both algorithms side by side, so an interrupted sweep leaves paired DDPG /
    QG-DDPG rows (a rerun resumes by trial name).
    """
    trials = [Trial(f"random/{p.name}/seed0", _FN + "random_trial", 0,
                    dict(max_steps=cfg["max_steps"], episodes=cfg["random_episodes"],
                         kind=p.kind, sigma=p.sigma)) for p in cfg["random"]]
    trials.append(Trial("fig2/seed0", _FN + "fig2_trial", 0, dict(cfg["fig2"])))
    trials += [Trial(f"{_name(algo, lr, it)}/seed{s}", _FN + "learner_trial", s,
                     _learner_params(cfg, algo, lr, it, cfg["steps"], BIG_MEMORY, GRID_REWARD))
               for lr, it in cfg["grid"] for s in range(n_seeds) for algo in ALGOS]
    return trials


def run(*, quick: bool, seeds: int | None, out_dir: Path, backend: str,
        ray_address: str | None, paper_scale: bool = False) -> ExperimentReport:
    """Grid count, random baselines, the reward and memory variants, Fig. 5 and the Fig. 2 toy.

    Full (fits 30 min on two idle cores): 8 settings × 2 algorithms × 1 seed
    × 200 training steps (one episode of ≤ 200 steps), one test episode at
    the end (paper: 3 seeds, 40 training episodes of ≤ 1000 steps, i.e. up
    to 40 000 steps, 8 test episodes: 3× fewer seeds, up to 200× fewer
    steps, 8× fewer test episodes); five random baselines × 2 episodes (the
    test's seed and the next); the variants at each algorithm's best
    setting, 200 steps; Fig. 2 with 3 seeds × 2000 updates. ``paper_scale``: 3 seeds,
    8000 training steps (40 episodes of ≤ 200 steps), 8 test episodes every
    2000 steps and per random baseline, Fig. 2 with 6000 updates. Quick:
    one setting (1e-3, 10) × 2 algorithms × 40 steps (episodes ≤ 20), 1
    test episode after every 20 steps, three random baselines × 1 episode,
    variants 20 steps, Fig. 2 with 1 seed and 400 updates.

    Two sweeps: the grid, the random baselines and the toy first; then the
    variants at the best setting each algorithm found.
    """
    if quick and paper_scale:
        raise ValueError("quick and paper_scale exclude each other")
    cfg = _QUICK if quick else _PAPER if paper_scale else _FULL
    n_seeds = seeds or cfg["seeds"]
    runs = Path(out_dir) / "runs"
    trials = first_sweep(cfg, n_seeds)
    results = {r["trial"]: r for r in run_sweep(trials, out_dir=runs, backend=backend,
                                                ray_address=ray_address)}
    best = {algo: best_setting(results, cfg, algo, n_seeds) for algo in ALGOS}
    variants = []
    for algo, (lr, it) in best.items():
        steps = cfg["variant_steps"]
        variants += [
            Trial(f"{algo}/{VARIANT_REWARD}_{_setting(lr, it)}/seed0", _FN + "learner_trial", 0,
                  _learner_params(cfg, algo, lr, it, steps, BIG_MEMORY, VARIANT_REWARD)),
            Trial(f"{algo}/memory300_{_setting(lr, it)}/seed0", _FN + "learner_trial", 0,
                  _learner_params(cfg, algo, lr, it, steps, 300, GRID_REWARD)),
        ]
    results.update({r["trial"]: r for r in run_sweep(variants, out_dir=runs, backend=backend,
                                                     ray_address=ray_address)})
    report = ExperimentReport("s004", quick, list(range(n_seeds)))
    report.rows.extend(_rows(results, cfg, n_seeds, best))
    fig = _fig5(results, cfg, n_seeds)
    report.figures.append(save_figure(fig, Path(out_dir) / "fig5_test_time.png"))
    report.figures.append(str(runs / "fig2" / "seed0" / "fig2_chain.png"))
    return report


def _setting(lr: float, it: int) -> str:
    return f"lr{lr:.0e}_it{it}"


def _learner_params(cfg, algo, lr, it, steps, memory, reward) -> dict:
    return dict(algorithm=algo, critic_lr=lr, gradient_steps=it, steps=steps,
                buffer_size=memory, reward="" if reward == "sparse" else reward,
                max_steps=cfg["max_steps"], eval_every=min(cfg["eval_every"], steps),
                test_episodes=cfg["test_episodes"], loop=dict(cfg["loop"]))


def best_setting(results: dict, cfg: dict, algo: str, n_seeds: int) -> tuple[float, int]:
    """The grid setting (critic lr, iterations) of ``algo`` with the lowest mean test time.

    Ties go to the first setting in grid order.
    """
    times = {g: _mean_time(results, algo, *g, n_seeds) for g in cfg["grid"]}
    return min(times, key=times.get)


def random_baselines(results: dict) -> dict[str, dict]:
    """Trial name → result of every random baseline in ``results``."""
    return {k: v for k, v in results.items() if k.startswith("random/")}


def beats_every_baseline(test_time_steps: float, baseline_times: list[float]) -> bool:
    """Seed 004 Fig. 4's rule: a setting beats random when it is faster than *every* baseline."""
    if not baseline_times:
        raise ValueError("baseline_times must not be empty")
    return test_time_steps < min(baseline_times)


def _mean_time(results, algo, lr, it, n_seeds) -> float:
    return float(np.mean([results[f"{_name(algo, lr, it)}/seed{s}"]["test_time"]
                          for s in range(n_seeds)]))


def _rows(results, cfg, n_seeds, best) -> list[Row]:
    rand = random_baselines(results)
    rand_times = [r["test_time"] for r in rand.values()]
    n = len(cfg["grid"])
    rows = []
    for r in rand.values():
        uniform = r["label"].startswith("Random residual, uniform")
        rows.append(Row(r["label"], TASK, "mean test time, steps", r["test_time"],
                        PAPER_BEST_RANDOM if uniform else None,
                        f"{cfg['random_episodes']} episodes <= {cfg['max_steps']} steps "
                        f"(unsolved = {cfg['max_steps']}); ends {r['end_reasons']}"
                        + ("; paper: 32 steps, episodes <= 1000 (Sec. VI-A, Fig. 3)"
                           if uniform else "; paper: Fig. 3 only, sigma not given")))
    for algo, (label, paper) in ALGOS.items():
        times = {(lr, it): _mean_time(results, algo, lr, it, n_seeds) for lr, it in cfg["grid"]}
        wins = sum(beats_every_baseline(t, rand_times) for t in times.values())
        detail = ", ".join(f"{lr:.0e}/{it}: {t:.0f}" for (lr, it), t in times.items())
        rows.append(Row(label, TASK, f"settings beating every random baseline (of {n})",
                        float(wins), paper if n == 8 else None,
                        f"paper: of 8 (Fig. 4, 'beating all random baselines'); best random "
                        f"{min(rand_times):.0f} of {len(rand_times)} baselines; test times "
                        f"{detail}; {cfg['steps']} steps, {n_seeds} seed(s), sparse reward"))
        lr, it = best[algo]
        rows.append(Row(label, TASK, "best mean test time, steps", times[(lr, it)], None,
                        f"setting {lr:.0e}/{it}, sparse reward (the grid's); paper Fig. 5 gives "
                        "curves, no single number"))
        for variant, what in ((VARIANT_REWARD, "dense pose reward (RunSpec.reward 'pose'"
                               + ("; Qgraph in dense mode)" if algo == "qg-ddpg" else ")")),
                              ("memory300", "300-transition memory, sparse reward")):
            r = results[f"{algo}/{variant}_{_setting(lr, it)}/seed0"]
            rows.append(Row(f"{label}, {what.split(' (')[0]}", TASK, "mean test time, steps",
                            r["test_time"], None,
                            f"{what}; best setting {lr:.0e}/{it}, {cfg['variant_steps']} steps, "
                            f"seed 0; paper Fig. 7: QG better than random, DDPG not"))
    for cond, summary in results["fig2/seed0"].items():
        if cond in ("trial", "seed"):
            continue
        rows.append(Row(f"Fig. 2 chain, {cond}", "chain toy", "Q spread, states k > 50",
                        summary["spread_k_gt_50"], None,
                        f"mean |Q − Q*| {summary['abs_err_mean']:.3g}; below LB "
                        f"{100 * summary['frac_below_lower']:.1f} %"))
    return rows


def _fig5(results, cfg, n_seeds):
    """Fig. 5: time per training episode (lines) and the tests (markers with ±1 s.e.m.),
    best and worst grid setting per algorithm, over training episodes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for algo, (label, _) in ALGOS.items():
        times = {g: _mean_time(results, algo, *g, n_seeds) for g in cfg["grid"]}
        best, worst = min(times, key=times.get), max(times, key=times.get)
        picks = {"best": best, "worst": worst} if times[best] < times[worst] else {
            "every setting tied, first": best}
        for which, (lr, it) in picks.items():
            runs = [results[f"{_name(algo, lr, it)}/seed{k}"] for k in range(n_seeds)]
            train = [r.get("train_times", []) for r in runs]
            n = min(len(t) for t in train)
            style = "-" if algo == "qg-ddpg" else "--"
            line = ax.plot(np.arange(1, n + 1), np.mean([t[:n] for t in train], axis=0),
                           style, marker=".", label=f"{label} {which} ({lr:.0e}, {it}): "
                           "training")[0]
            n = min(len(r["curve"]) for r in runs)  # tests fall at episode ends: counts differ
            x = [p["episodes"] + 0.5 for p in runs[0]["curve"][:n]]  # a test follows its episodes
            y = np.mean([[p["test_time"] for p in r["curve"][:n]] for r in runs], axis=0)
            sem = np.mean([[p.get("test_time_sem", 0.0) for p in r["curve"][:n]] for r in runs],
                          axis=0)
            ax.errorbar(x, y, yerr=sem, fmt="o", color=line.get_color(), capsize=3,
                        label=f"{label} {which}: test")
    best_random = min(r["test_time"] for r in random_baselines(results).values())
    ax.axhline(best_random, color="grey", lw=0.8, label="best random baseline")
    ax.set(xlabel="training episodes", ylabel="steps per episode (max = not solved)",
           ylim=(0, cfg["max_steps"] * 1.05), title="s004 shaft_bearing (Fig. 5)")
    ax.legend(fontsize=6)
    fig.tight_layout()
    return fig
