"""Seed 004: Qgraph-bounded DDPG vs DDPG on shaft_bearing over the paper's hyperparameter grid.

Paper (§V, §VI): critic learning rate in {1e-5, 1e-4, 1e-3, 1e-2} (actor
one tenth) × {10, 50} training iterations per 20-step cycle = 8 settings,
3 seeds, 40 training episodes (each ends at the goal or after 1000 steps)
from eight initial inclinations, then 8 test episodes (≤ 200 steps, all
inclinations); the figure of merit is the mean test time (steps to insert,
200 when it fails). QG beats every random baseline in 6 of 8 settings, DDPG
in 1 of 8 (Fig. 4, the dense reward); Fig. 5 the best and worst curves;
Fig. 6 the mean Q over training (only DDPG under bad settings diverges);
Fig. 7 the sparse-reward and 300-transition-memory variants at each
algorithm's best setting (QG better than random, DDPG not); Fig. 2 the
100-state chain toy.

Our task (:data:`TASK_OVERRIDES` on the shaft_bearing preset; the preset
itself is unchanged): Insertion-v0 with the hybrid base (the paper's
constant part, f_z = −15 N along the tool axis, with the hybrid
force/impedance controller of the paper's gains) and residual tool torques
in ±3 N·m; the start is one of eight inclinations (``ring8``: a 2° tilt at
azimuth k·45°, the video's "different inclinations"; the paper gives no
angle) with the preset's ±0.1 mm lateral error; and a lubricated fit,
μ = 0.2 (the preset's dry 0.4 jams the −15 N press in every probe, so the
prior never inserts; with μ = 0.2 it inserts in some episodes on its own,
as the paper's prior does — :data:`PRIOR` is that baseline, measured on the
tests' seeds). The grid runs the paper's dense pose reward
(``RunSpec.reward = "pose"``, QG-DDPG's Qgraph in dense mode); the variants
are the sparse −1/0 reward and the 300-transition memory, 3 seeds each.

Test time is :func:`test_time` (an unsolved episode, also one ended early by
a force limit or a jam, counts ``test_max_steps``); each trained policy is
tested once, after its 40 training episodes, on 8 fixed evaluation seeds
(``core.eval_seeds``, disjoint from the training resets); the random
baselines and the prior run on the same 8 seeds per seed index. Each
training episode logs the critic's mean Q over the newest 1000 transitions
of the memory (Fig. 6, :func:`precise_insert.learning.critic_probe.mean_q`).

Random baselines (§VI-A): the actor replaced by random residual torques in
the same ±3 N·m range, uniform, Gaussian ("normal") and Ornstein-Uhlenbeck
(θ = 1, dt = 0.01) with several σ (the paper gives no σ; ours are in
:data:`RANDOM_FULL`), :mod:`precise_insert.experiments.random_residuals`.
A setting "beats random" by the paper's rule when its mean test time is
below every random baseline's; the claims also ask that a one-sided
Mann–Whitney test over the pooled test episodes puts it below the best
baseline at p < 0.05 (:mod:`precise_insert.experiments.s004_claims`).

``table.json`` carries ``claims`` and ``machine``; :func:`partial_report`
tabulates a sweep cut short (finished trials only, ``progress`` says how
many). The sweep resumes by finished trial.

The learners of ``--paper-scale`` and the default train on shaft_bearing's train tier
(:data:`TRAIN_TIER`, 2.7× cheaper contact) and are tested on the faithful task; each trial
also tests its policy on the tier (``train_tier_test``: the transfer). The random bars and
the prior run on the faithful task only (nothing is trained).
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from precise_insert.experiments.random_residuals import RandomResidual
from precise_insert.experiments.report import (
    ClaimsReport,
    ExperimentReport,
    Row,
    end_reason_counts,
    save_figure,
)
from precise_insert.experiments.sweep import Trial, run_sweep

TASK = "shaft_bearing"
#: Seed 004's task on the shaft_bearing preset (module docstring): eight 2° inclinations,
#: a lubricated fit (μ = 0.2).
TASK_OVERRIDES = ["pose_error.distribution=ring8", "pose_error.tilt=0.03490658503988659",
                  "contact.mu_static=0.2", "contact.mu_dynamic=0.2"]
GRID = [(lr, it) for lr in (1e-5, 1e-4, 1e-3, 1e-2) for it in (10, 50)]
ALGOS = {"ddpg": ("DDPG", 1.0), "qg-ddpg": ("QG-DDPG", 6.0)}  # paper settings beating random
PAPER_BEST_RANDOM = 32.0  # § VI-A: uniform, the best random baseline, 32 steps on average
GRID_REWARD = "pose"  # the paper's grid: dense reward
VARIANTS = {"sparse": ("sparse", None), "memory300": (GRID_REWARD, 300)}  # Fig. 7
RANDOM_FULL = [RandomResidual("uniform"), RandomResidual("normal", 1.0),
               RandomResidual("normal", 3.0), RandomResidual("ou", 1.0),
               RandomResidual("ou", 3.0)]  # σ in N·m: 1/3 and 1 of the ±3 N·m range
RANDOM_QUICK = [RandomResidual("uniform"), RandomResidual("normal", 1.0),
                RandomResidual("ou", 3.0)]
PRIOR = "prior"  # the zero residual: the constant −15 N part alone
# --paper-scale: seed 004 §V — 3 seeds, 40 training episodes of <= 1000 steps, 8 test episodes
# of <= 200 steps, the random bars and the prior on 8 test episodes × 3 seeds, the variants
# at 3 seeds. Hours on two cores; resumes by finished trial.
# The learners train on shaft_bearing's train tier (scenarios.TRAIN_TIERS: 2.7x CPU RTF) and
# are tested on the faithful task (and on the tier, the transfer). Measured 2026-12-24 at the
# paper's budget (docs/benchmarks/shaft_bearing_transfer.py, QG-DDPG lr 1e-3 x 10, seed 0):
# 16/16 tests inserted on both, 27.75 steps faithful against 25.25 on the tier.
TRAIN_TIER = ["fidelity=train"]
_PAPER = dict(seeds=3, train_episodes=40, train_max_steps=1000, test_max_steps=200,
              test_episodes=8, grid=GRID, random=RANDOM_FULL, loop={}, checkpoint_every=2000,
              fig2=dict(seeds=(0, 1, 2), updates=6000), train_overrides=TRAIN_TIER)
PAPER_SCALE = True  # `experiment s004 --paper-scale` runs _PAPER
# Full (no flag): the same design at one seed and 10 training episodes (about an hour on two
# cores): a first look, not the paper's comparison.
_FULL = dict(_PAPER, seeds=1, train_episodes=10, fig2=dict(seeds=(0, 1, 2), updates=2000))
# --quick checks the outputs only (minutes): one setting, 2 training episodes of <= 20 steps
# with updates from step 20 on batches of 16, 1 test episode of <= 20 steps.
_QUICK = dict(seeds=1, train_episodes=2, train_max_steps=20, test_max_steps=20,
              test_episodes=1, grid=[(1e-3, 10)], random=RANDOM_QUICK,
              loop=dict(learning_starts=20, batch_size=16), checkpoint_every=20,
              fig2=dict(seeds=(0,), updates=400, snapshot_every=50), train_overrides=[])
BIG_MEMORY = 100_000
MEAN_Q_TRANSITIONS = 1000
_FN = "precise_insert.experiments.s004:"


def _name(algo: str, lr: float, it: int) -> str:
    return f"{algo}/lr{lr:.0e}_it{it}"


def _setting(lr: float, it: int) -> str:
    return f"lr{lr:.0e}_it{it}"


def test_time(episodes: list[dict], max_steps: int) -> float:
    """Mean test time, steps: an episode's steps when it inserts, ``max_steps`` otherwise.

    As in the paper (200 = not solved), an episode that ends early without
    inserting (force limit, jam, workspace) counts as unsolved.
    """
    if not episodes:
        raise ValueError("episodes must not be empty")
    return float(np.mean(episode_times(episodes, max_steps)))


def test_time_sem(episodes: list[dict], max_steps: int) -> float:
    """Standard error of :func:`test_time`'s mean, steps (0 for a single episode)."""
    t = episode_times(episodes, max_steps)
    return float(np.std(t, ddof=1) / np.sqrt(len(t))) if len(t) > 1 else 0.0


def episode_times(episodes: list[dict], max_steps: int) -> list[float]:
    """Each episode's time, steps: its steps when it inserted, ``max_steps`` otherwise."""
    return [float(e["steps"]) if e["success"] else float(max_steps) for e in episodes]


def _spec(*, algorithm: str, seed: int, max_steps: int, reward: str = "", buffer_size: int = 0,
          learner: dict | None = None, loop: dict | None = None,
          extra_overrides: list[str] | None = None):
    from precise_insert.learning.runs import RunSpec

    return RunSpec(algorithm=algorithm, seed=seed,
                   overrides=[*TASK_OVERRIDES, *(extra_overrides or [])],
                   max_episode_steps=max_steps, reward="" if reward == "sparse" else reward,
                   buffer_size=buffer_size, learner=dict(learner or {}), loop=dict(loop or {}))


def _test_env(spec, test_max_steps: int):
    """The run's env with the test episodes' time limit."""
    from precise_insert.envs import make_env
    from precise_insert.learning.runs import env_config

    return make_env("precise_insert/Insertion-v0",
                    env_config(replace(spec, max_episode_steps=test_max_steps)))


def learner_trial(*, out_dir: Path, seed: int, algorithm: str, critic_lr: float,
                  gradient_steps: int, train_episodes: int, train_max_steps: int,
                  test_max_steps: int, test_episodes: int, buffer_size: int, reward: str,
                  loop: dict | None = None, checkpoint_every: int = 0,
                  train_overrides: list[str] | None = None) -> dict:
    """Train DDPG or QG-DDPG for ``train_episodes`` episodes, then test it.

    One training run of the core's loop (a callback stops it after the last
    episode and records the critic's mean Q at every episode end); the final
    policy is tested on ``test_episodes`` deterministic episodes of at most
    ``test_max_steps`` steps on the run's evaluation seeds. A trial cut short
    resumes from its newest checkpoint, mean Q curve included
    (:func:`~precise_insert.experiments.resumable.learn_resumably`).

    Args:
        reward: "pose" (the dense reward, the grid's) or "sparse" (−1/0).
        loop: further LoopConfig overrides (the quick run's small batches).
        checkpoint_every: env steps between checkpoints (0 = ``train_max_steps``).
        train_overrides: overrides of the training env only (``["fidelity=train"]``: the
            preset's train tier); the test stays on the faithful task, and the same policy
            is also tested on the tier it trained on (``train_tier_test``: the transfer).
    """
    from precise_insert.atomic import write_text_atomically
    from precise_insert.experiments.resumable import EpisodeRecord, learn_resumably
    from precise_insert.learning.core import eval_seeds
    from precise_insert.learning.critic_probe import mean_q
    from precise_insert.learning.rollout import LearnerPolicy, evaluate
    from precise_insert.learning.runs import build_run, write_spec

    spec = _spec(algorithm=algorithm, seed=seed, max_steps=train_max_steps, reward=reward,
                 buffer_size=buffer_size,
                 learner={"critic_lr": critic_lr, "actor_lr": critic_lr / 10},
                 loop={**(loop or {}), "gradient_steps": gradient_steps,
                       "checkpoint_every": checkpoint_every or train_max_steps},
                 extra_overrides=train_overrides)
    write_spec(spec, out_dir)
    run = build_run(spec)
    q_curve = EpisodeRecord(Path(out_dir) / "mean_q.json")

    def on_episode(trainer, event: str, row: dict) -> bool | None:
        if event != "episode":
            return None
        q_curve.append(mean_q(trainer.learner, trainer.buffer, count=MEAN_Q_TRANSITIONS))
        return trainer.counters.episodes < train_episodes

    trainer = learn_resumably(
        run, out_dir, train_episodes * train_max_steps, callbacks=[on_episode],
        on_resume=lambda t: q_curve.restore(t.counters.episodes),
        finished=lambda t: t.counters.episodes >= train_episodes)
    run.env.close()
    policy = LearnerPolicy(run.learner, base_in_obs=run.loop.base_in_obs)

    def test(test_spec, name: str) -> list[dict]:
        env = _test_env(test_spec, test_max_steps)
        rows = evaluate(env, policy, seeds=eval_seeds(seed, test_episodes),
                        radial_force=run.radial_force)["episodes"]
        env.close()
        write_text_atomically(Path(out_dir) / name, json.dumps(rows, indent=1))
        return rows

    faithful = replace(spec, overrides=list(TASK_OVERRIDES)) if train_overrides else spec
    rows = test(faithful, "test_episodes.json")
    extra = {}
    if train_overrides:
        tier = test(spec, "test_episodes_train_tier.json")
        extra["train_tier_test"] = {
            "overrides": list(train_overrides), "test_time": test_time(tier, test_max_steps),
            "success_rate": float(np.mean([r["success"] for r in tier])),
            "end_reasons": end_reason_counts(tier)}
    return {**extra, "test_time": test_time(rows, test_max_steps),
            "test_time_sem": test_time_sem(rows, test_max_steps),
            "test_times": episode_times(rows, test_max_steps),
            "success_rate": float(np.mean([r["success"] for r in rows])),
            "end_reasons": end_reason_counts(rows), "mean_q": q_curve.entries,
            "train_episodes": trainer.counters.episodes, "train_steps": trainer.counters.steps,
            "train_times": train_times(Path(out_dir) / "progress.csv", train_max_steps)}


def train_times(progress_csv: Path, max_steps: int) -> list[float]:
    """Each finished training episode's time, steps, scored as :func:`test_time` scores a test.

    The episode cut off by the step budget is left out (it neither inserted
    nor ran to its limit).
    """
    from precise_insert.experiments.plots import finished_episodes

    rows = finished_episodes(progress_csv)
    return episode_times([{"steps": int(r["episode_length"]), "success": int(r["success"])}
                           for r in rows], max_steps)


def random_trial(*, out_dir: Path, seed: int, max_steps: int, episodes: int, kind: str,
                 sigma: float = 0.0) -> dict:
    """A random baseline's test time: random residual torques instead of the actor.

    ``kind`` "prior" is the zero residual (the constant part alone). The
    torques of episode j come from :meth:`RandomResidual.episode` with a
    generator seeded by (``seed``, j), on the evaluation seeds of the
    learners' tests of the same seed index (the one rollout,
    :func:`precise_insert.learning.rollout.evaluate`); ``episodes.json`` keeps
    each episode's row (steps, end, peak contact force).
    """
    from precise_insert.atomic import write_text_atomically
    from precise_insert.envs import make_env
    from precise_insert.learning.core import eval_seeds
    from precise_insert.learning.demo_data import radial_force_fn
    from precise_insert.learning.rollout import ConstantPolicy, SequencePolicy, evaluate
    from precise_insert.learning.runs import env_config

    env = make_env("precise_insert/Insertion-v0",
                   env_config(_spec(algorithm="ddpg", seed=seed, max_steps=max_steps)))
    n = env.action_space.shape[0]
    if kind == PRIOR:
        policy, label = ConstantPolicy(np.zeros(n, np.float32)), PRIOR_LABEL
    else:
        process = RandomResidual(kind, sigma)
        scale = process.limit / np.asarray(env.action_space.high, dtype=float)  # N·m per unit
        policy = SequencePolicy(lambda j: (process.episode(
            max_steps, n, np.random.default_rng([seed, j])) / scale).astype(np.float32))
        label = process.label
    rows = evaluate(env, policy, seeds=eval_seeds(seed, episodes),
                    radial_force=radial_force_fn(env))["episodes"]
    env.close()
    write_text_atomically(Path(out_dir) / "episodes.json", json.dumps(rows, indent=1))
    return {"test_time": test_time(rows, max_steps), "label": label,
            "test_times": episode_times(rows, max_steps),
            "success_rate": float(np.mean([r["success"] for r in rows])),
            "end_reasons": end_reason_counts(rows)}


PRIOR_LABEL = "Prior alone (zero residual: f_z = -15 N, hybrid controller)"


def fig2_trial(*, out_dir: Path, seed: int, seeds: list[int], **kwargs) -> dict:
    """Seed 004 Fig. 2 chain toy (:mod:`.s004_fig2`); returns the scalar summaries per condition."""
    from precise_insert.experiments import s004_fig2 as fig2

    result = fig2.measure(seeds=tuple(seeds), **kwargs)
    save_figure(fig2.figure(result), Path(out_dir) / "fig2_chain.png")
    keys = ("spread_k_le_10", "spread_k_gt_50", "abs_err_mean", "frac_below_lower")
    return {c: {k: float(result[c][k]) for k in keys} for c in result}


def bar_names(cfg: dict) -> list[str]:
    """Names of the baselines (the prior, then the random bars), e.g. ``uniform``."""
    return [PRIOR, *(p.name for p in cfg["random"])]


def first_sweep(cfg: dict, n_seeds: int) -> list[Trial]:
    """The first sweep's trials, in the order the pool starts them.

    The baselines (prior and random bars, every seed) and the toy first,
    then the grid seed by seed, each setting for both algorithms side by
    side, so an interrupted sweep leaves whole seeds of paired DDPG /
    QG-DDPG rows (a rerun resumes by trial name).
    """
    trials = []
    for s in range(n_seeds):
        trials.append(Trial(f"random/{PRIOR}/seed{s}", _FN + "random_trial", s, dict(
            max_steps=cfg["test_max_steps"], episodes=cfg["test_episodes"], kind=PRIOR)))
        trials += [Trial(f"random/{p.name}/seed{s}", _FN + "random_trial", s,
                         dict(max_steps=cfg["test_max_steps"], episodes=cfg["test_episodes"],
                              kind=p.kind, sigma=p.sigma)) for p in cfg["random"]]
    trials.append(Trial("fig2/seed0", _FN + "fig2_trial", 0, dict(cfg["fig2"])))
    trials += [Trial(f"{_name(algo, lr, it)}/seed{s}", _FN + "learner_trial", s,
                     _learner_params(cfg, algo, lr, it, BIG_MEMORY, GRID_REWARD))
               for s in range(n_seeds) for lr, it in cfg["grid"] for algo in ALGOS]
    return trials


def variant_sweep(cfg: dict, n_seeds: int, best: dict) -> list[Trial]:
    """Fig. 7's trials: each variant at each algorithm's best grid setting, every seed."""
    trials = []
    for s in range(n_seeds):
        for algo, (lr, it) in best.items():
            for variant, (reward, memory) in VARIANTS.items():
                trials.append(Trial(
                    f"{algo}/{variant}_{_setting(lr, it)}/seed{s}", _FN + "learner_trial", s,
                    _learner_params(cfg, algo, lr, it, memory or BIG_MEMORY, reward)))
    return trials


def _config(quick: bool, paper_scale: bool) -> dict:
    if quick and paper_scale:
        raise ValueError("quick and paper_scale exclude each other")
    return _QUICK if quick else _PAPER if paper_scale else _FULL


def run(*, quick: bool, seeds: int | None, out_dir: Path, backend: str,
        ray_address: str | None, paper_scale: bool = False) -> ExperimentReport:
    """Grid, baselines, the Fig. 7 variants, Figs. 4–7 and the Fig. 2 toy.

    ``paper_scale``: :data:`_PAPER` (seed 004 §V). Full: the same design at
    one seed and 10 training episodes. Quick: one setting (1e-3, 10) × 2
    algorithms × 2 training episodes of ≤ 20 steps, 1 test episode, three
    random bars, Fig. 2 with 1 seed and 400 updates.

    Two sweeps: the grid, the baselines and the toy first; then the variants
    at the best setting each algorithm found.
    """
    cfg = _config(quick, paper_scale)
    n_seeds = seeds or cfg["seeds"]
    runs = Path(out_dir) / "runs"
    results = {r["trial"]: r for r in run_sweep(first_sweep(cfg, n_seeds), out_dir=runs,
                                                backend=backend, ray_address=ray_address)}
    best = {algo: best_setting(results, cfg, algo, n_seeds) for algo in ALGOS}
    run_sweep(variant_sweep(cfg, n_seeds, best), out_dir=runs, backend=backend,
              ray_address=ray_address)
    return tabulate(Path(out_dir), cfg, n_seeds, quick=quick)


def partial_report(out_dir: Path, *, paper_scale: bool = True, quick: bool = False,
                   seeds: int | None = None) -> ExperimentReport:
    """The report of a sweep cut short: the trials with a ``result.json`` only.

    Runs nothing; write it with ``report.write_report(report, out_dir)``.
    """
    cfg = _config(quick, paper_scale)
    return tabulate(Path(out_dir), cfg, seeds or cfg["seeds"], quick=quick)


S004Report = ClaimsReport  # claims, machine and the sweep's progress


def finished_results(runs: Path) -> dict[str, dict]:
    """Trial name → result of every finished trial (a ``result.json``) under ``runs``."""
    found = {}
    for path in sorted(Path(runs).rglob("result.json")):
        found[str(path.parent.relative_to(runs))] = json.loads(path.read_text())
    return found


def tabulate(out: Path, cfg: dict, n_seeds: int, *, quick: bool) -> S004Report:
    """Rows, claims and figures from the finished trials under ``out/runs``."""
    from precise_insert.experiments import s004_claims, s004_figures
    from precise_insert.experiments.s000 import machine

    results = finished_results(out / "runs")
    report = S004Report("s004", quick, list(range(n_seeds)))
    grid = s004_claims.grid_summary(results, cfg, n_seeds)
    report.rows.extend(_rows(results, cfg, n_seeds, grid))
    report.claims = s004_claims.claims(results, cfg, n_seeds, grid)
    report.machine = machine()
    expected = len(first_sweep(cfg, n_seeds)) + len(ALGOS) * len(VARIANTS) * n_seeds
    report.progress = {"trials_finished": len(results), "trials": expected,
                       "grid_seeds_finished": grid["seeds_finished"]}
    for name, figure in s004_figures.figures(results, cfg, n_seeds, grid).items():
        report.figures.append(save_figure(figure, out / name))
    if "fig2/seed0" in results:
        report.figures.append(str(out / "runs" / "fig2" / "seed0" / "fig2_chain.png"))
    return report


def _learner_params(cfg, algo, lr, it, memory, reward) -> dict:
    return dict(algorithm=algo, critic_lr=lr, gradient_steps=it, buffer_size=memory,
                reward=reward, train_episodes=cfg["train_episodes"],
                train_max_steps=cfg["train_max_steps"], test_max_steps=cfg["test_max_steps"],
                test_episodes=cfg["test_episodes"], loop=dict(cfg["loop"]),
                checkpoint_every=cfg["checkpoint_every"],
                train_overrides=list(cfg["train_overrides"]) or None)


def best_setting(results: dict, cfg: dict, algo: str, n_seeds: int) -> tuple[float, int]:
    """The grid setting (critic lr, iterations) of ``algo`` with the lowest mean test time.

    Ties go to the first setting in grid order.
    """
    times = {g: _mean_time(results, algo, *g, n_seeds) for g in cfg["grid"]}
    return min(times, key=times.get)


def random_baselines(results: dict) -> dict[str, dict]:
    """Trial name → result of every random baseline (not the prior) in ``results``."""
    return {k: v for k, v in results.items()
            if k.startswith("random/") and not k.startswith(f"random/{PRIOR}/")}


def beats_every_baseline(test_time_steps: float, baseline_times: list[float]) -> bool:
    """Seed 004 Fig. 4's rule: a setting beats random when it is faster than *every* baseline."""
    if not baseline_times:
        raise ValueError("baseline_times must not be empty")
    return test_time_steps < min(baseline_times)


def _mean_time(results, algo, lr, it, n_seeds) -> float:
    return float(np.mean([results[f"{_name(algo, lr, it)}/seed{s}"]["test_time"]
                          for s in range(n_seeds)]))


def _rows(results, cfg, n_seeds, grid) -> list[Row]:
    rows = []
    for name, bar in grid["bars"].items():
        uniform = name == "uniform"
        rows.append(Row(bar["label"], TASK, "mean test time, steps", bar["mean"],
                        PAPER_BEST_RANDOM if uniform else None,
                        f"{bar['episodes']} test episodes ({bar['seeds']} seed(s)) <= "
                        f"{cfg['test_max_steps']} steps (unsolved = {cfg['test_max_steps']}); "
                        f"inserted {bar['successes']}/{bar['episodes']}; ends {bar['ends']}"
                        + ("; paper: 32 steps, episodes <= 1000 (Sec. VI-A, Fig. 3)" if uniform
                           else "" if name == PRIOR else "; paper: Fig. 3 only, sigma not given")))
    for algo, (label, paper) in ALGOS.items():
        g = grid["algos"][algo]
        detail = ", ".join(f"{lr:.0e}/{it}: {t:.0f}" for (lr, it), t in g["times"].items())
        rows.append(Row(label, TASK, f"settings beating every random baseline (of "
                        f"{len(cfg['grid'])})",
                        None if g["wins_paper_rule"] is None else float(g["wins_paper_rule"]),
                        paper if len(cfg["grid"]) == 8 else None,
                        f"paper rule (mean below every bar's mean); with Mann-Whitney p < 0.05 "
                        f"against the best bar: {g['wins_significant']}; test times {detail}; "
                        f"{g['seeds']} seed(s) x {cfg['test_episodes']} test episodes, "
                        f"{cfg['train_episodes']} training episodes, dense reward"))
        if g["best"] is None:
            continue
        lr, it = g["best"]
        rows.append(Row(label, TASK, "best mean test time, steps", g["times"][(lr, it)], None,
                        f"setting {lr:.0e}/{it}, dense reward (the grid's); paper Fig. 5 gives "
                        "curves, no single number"))
        for variant, what in (("sparse", "sparse -1/0 reward"),
                              ("memory300", "300-transition memory, dense reward")):
            v = grid["variants"].get((algo, variant))
            if v is None:
                continue
            rows.append(Row(f"{label}, {what}", TASK, "mean test time, steps", v["mean"], None,
                            f"best grid setting {lr:.0e}/{it}, {v['seeds']} seed(s) x "
                            f"{cfg['test_episodes']} test episodes; paper Fig. 7: QG better than "
                            "random, DDPG not"))
    for algo, t in grid["transfer"].items():
        rows.append(Row(f"{ALGOS[algo][0]}, trained on the train tier", TASK,
                        "success on the faithful task, %", 100.0 * t["faithful_success"], None,
                        f"same policies on the tier: {100.0 * t['tier_success']:.1f} % "
                        f"(drop {t['drop_points']:.1f} points; target <= 10); mean test time "
                        f"faithful {t['faithful_time']:.1f} vs tier {t['tier_time']:.1f} steps; "
                        f"{t['trials']} finished trial(s) x {cfg['test_episodes']} episodes"))
    for cond, summary in results.get("fig2/seed0", {}).items():
        if cond in ("trial", "seed"):
            continue
        rows.append(Row(f"Fig. 2 chain, {cond}", "chain toy", "Q spread, states k > 50",
                        summary["spread_k_gt_50"], None,
                        f"mean |Q − Q*| {summary['abs_err_mean']:.3g}; below LB "
                        f"{100 * summary['frac_below_lower']:.1f} %"))
    return rows
