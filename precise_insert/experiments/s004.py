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
``max_steps``); the curves are tests after every ``eval_every`` training
steps (``test_curve.json`` in each run folder). The random baseline replaces
the actor by uniform residual torques in the same range.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from precise_insert.experiments.report import ExperimentReport, Row, save_figure
from precise_insert.experiments.sweep import Trial, run_sweep

TASK = "shaft_bearing"
GRID = [(lr, it) for lr in (1e-5, 1e-4, 1e-3, 1e-2) for it in (10, 50)]
ALGOS = {"ddpg": ("DDPG", 1.0), "qg-ddpg": ("QG-DDPG", 6.0)}  # paper settings beating random
_FULL = dict(seeds=1, steps=600, max_steps=200, eval_every=200,
             test_episodes=2, grid=GRID, memory_steps=600, fig2=dict(seeds=(0, 1, 2)))
_QUICK = dict(seeds=1, steps=100, max_steps=50, eval_every=50,
              test_episodes=1, grid=[(1e-3, 10)], memory_steps=50,
              fig2=dict(seeds=(0,), updates=800, snapshot_every=50))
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
    return float(np.mean([e["steps"] if e["success"] else max_steps for e in episodes]))


def learner_trial(*, out_dir: Path, seed: int, algorithm: str, critic_lr: float,
                  gradient_steps: int, steps: int, max_steps: int, eval_every: int,
                  test_episodes: int, buffer_size: int) -> dict:
    """Train DDPG or QG-DDPG with one grid setting, testing every ``eval_every`` steps.

    Training runs in chunks of ``eval_every`` steps (a chunk's end cuts the
    running episode); after each, ``test_episodes`` deterministic episodes on
    the fixed evaluation seeds give one point of the test-time curve.
    """
    from precise_insert.atomic import write_text_atomically
    from precise_insert.learning.progress import read_progress
    from precise_insert.learning.runs import RunSpec, build_run, write_spec

    if not 1 <= eval_every <= steps:
        raise ValueError(f"eval_every must be in [1, steps={steps}], got {eval_every!r}")
    spec = RunSpec(algorithm=algorithm, seed=seed, max_episode_steps=max_steps,
                   buffer_size=buffer_size,
                   learner={"critic_lr": critic_lr, "actor_lr": critic_lr / 10},
                   loop={"gradient_steps": gradient_steps})
    write_spec(spec, out_dir)
    run = build_run(spec)
    trainer = run.trainer(out_dir)
    curve, reasons = [], {}
    for done in range(eval_every, steps + 1, eval_every):
        rows = len(read_progress(Path(out_dir) / "progress.csv")) if curve else None
        trainer.learn(done, resumed_rows=rows)
        result = trainer.evaluate(test_episodes)
        curve.append({"steps": done, "episodes": trainer.counters.episodes,
                      "test_time": test_time(result["episodes"], max_steps)})
        for e in result["episodes"]:
            reasons[e["end_reason"]] = reasons.get(e["end_reason"], 0) + 1
    run.env.close()
    write_text_atomically(Path(out_dir) / "test_curve.json", json.dumps(curve, indent=1))
    return {"test_time": curve[-1]["test_time"], "success_rate": result["success_rate"],
            "curve": curve, "end_reasons": reasons}


def random_trial(*, out_dir: Path, seed: int, max_steps: int, episodes: int) -> dict:
    """Uniform random residual torques in the action range: the random baseline's test time."""
    from precise_insert.learning.core import eval_seed
    from precise_insert.learning.runs import RunSpec, build_run

    run = build_run(RunSpec(algorithm="ddpg", seed=seed, max_episode_steps=max_steps),
                    with_buffer=False)
    env, rng = run.env, np.random.default_rng(seed)
    rows, reasons = [], {}
    for j in range(episodes):
        env.reset(seed=eval_seed(seed, j))
        steps, done, info = 0, False, {}
        while not done:
            action = rng.uniform(env.action_space.low, env.action_space.high).astype(np.float32)
            _, _, term, trunc, info = env.step(action)
            steps, done = steps + 1, term or trunc
        rows.append({"steps": steps, "success": bool(info.get("is_success", False))})
        reason = info.get("termination_reason", info.get("truncation_reason", ""))
        reasons[reason] = reasons.get(reason, 0) + 1
    env.close()
    return {"test_time": test_time(rows, max_steps),
            "success_rate": float(np.mean([r["success"] for r in rows])), "end_reasons": reasons}


def fig2_trial(*, out_dir: Path, seed: int, seeds: list[int], **kwargs) -> dict:
    """Seed 004 Fig. 2 chain toy (learning.fig2); returns the scalar summaries per condition."""
    from precise_insert.learning import fig2

    result = fig2.measure(seeds=tuple(seeds), **kwargs)
    save_figure(fig2.figure(result), Path(out_dir) / "fig2_chain.png")
    keys = ("spread_k_le_10", "spread_k_gt_50", "abs_err_mean", "frac_below_lower")
    return {c: {k: float(result[c][k]) for k in keys} for c in result}


def run(*, quick: bool, seeds: int | None, out_dir: Path, backend: str,
        ray_address: str | None) -> ExperimentReport:
    """Grid count, memory variant, Fig. 5 curves and the Fig. 2 toy.

    Full: 8 settings × 2 algorithms × 1 seed × 600 training steps (episodes
    ≤ 200 steps), 2 test episodes after every 200 steps (paper: 3 seeds, 40
    training episodes of ≤ 1000 steps, i.e. up to 40 000 steps, 8 test
    episodes: 3× fewer seeds, up to ~65× fewer steps, 4× fewer test
    episodes), sized for ~7–40 env steps/s of the hybrid env on two cores.
    Quick: one setting (1e-3, 10) × 2
    algorithms × 100 steps (episodes ≤ 50), 1 test episode, memory variant
    50 steps, Fig. 2 with 1 seed and 800 updates.
    """
    cfg = _QUICK if quick else _FULL
    n_seeds = seeds or cfg["seeds"]
    common = dict(max_steps=cfg["max_steps"], eval_every=cfg["eval_every"],
                  test_episodes=cfg["test_episodes"])
    trials = []
    for algo in ALGOS:
        for lr, it in cfg["grid"]:
            for s in range(n_seeds):
                trials.append(Trial(f"{_name(algo, lr, it)}/seed{s}", _FN + "learner_trial", s,
                                    dict(algorithm=algo, critic_lr=lr, gradient_steps=it,
                                         steps=cfg["steps"], buffer_size=BIG_MEMORY, **common)))
        # the 300-transition memory variant at the setting (1e-3, 10)
        trials.append(Trial(f"{algo}/memory300/seed0", _FN + "learner_trial", 0,
                            dict(algorithm=algo, critic_lr=1e-3, gradient_steps=10,
                                 steps=cfg["memory_steps"], buffer_size=300, **common)))
    trials.append(Trial("random/seed0", _FN + "random_trial", 0,
                        dict(max_steps=cfg["max_steps"], episodes=2 * cfg["test_episodes"])))
    trials.append(Trial("fig2/seed0", _FN + "fig2_trial", 0, dict(cfg["fig2"])))
    results = {r["trial"]: r for r in run_sweep(trials, out_dir=Path(out_dir) / "runs",
                                                backend=backend, ray_address=ray_address)}
    report = ExperimentReport("s004", quick, list(range(n_seeds)))
    report.rows.extend(_rows(results, cfg, n_seeds))
    fig = _fig5(results, cfg, n_seeds)
    report.figures.append(save_figure(fig, Path(out_dir) / "fig5_test_time.png"))
    report.figures.append(str(Path(out_dir) / "runs" / "fig2" / "seed0" / "fig2_chain.png"))
    return report


def _mean_time(results, algo, lr, it, n_seeds) -> float:
    return float(np.mean([results[f"{_name(algo, lr, it)}/seed{s}"]["test_time"]
                          for s in range(n_seeds)]))


def _rows(results, cfg, n_seeds) -> list[Row]:
    rand = results["random/seed0"]["test_time"]
    n = len(cfg["grid"])
    rows = [Row("Uniform random residual", TASK, "mean test time, steps", rand, None,
                f"{2 * cfg['test_episodes']} episodes ≤ {cfg['max_steps']} steps")]
    for algo, (label, paper) in ALGOS.items():
        times = {(lr, it): _mean_time(results, algo, lr, it, n_seeds) for lr, it in cfg["grid"]}
        wins = sum(t < rand for t in times.values())
        detail = ", ".join(f"{lr:.0e}/{it}: {t:.0f}" for (lr, it), t in times.items())
        rows.append(Row(label, TASK, f"settings beating random (of {n})", float(wins),
                        paper if n == 8 else None,
                        f"paper: of 8 (Fig. 4); test times {detail}; {cfg['steps']} steps, "
                        f"{n_seeds} seed(s)"))
        rows.append(Row(label, TASK, "best mean test time, steps", min(times.values()), None,
                        "paper Fig. 5 gives curves, no single number"))
        mem = results[f"{algo}/memory300/seed0"]["test_time"]
        rows.append(Row(f"{label}, memory 300", TASK, "mean test time, steps", mem, None,
                        f"setting 1e-3/10, {cfg['memory_steps']} steps; paper Fig. 7: QG better "
                        "than random, DDPG not; grid rows use memory 1e5 and sparse reward "
                        "(our only seed-004 reward)"))
    for cond, summary in results["fig2/seed0"].items():
        if cond in ("trial", "seed"):
            continue
        rows.append(Row(f"Fig. 2 chain, {cond}", "chain toy", "Q spread, states k > 50",
                        summary["spread_k_gt_50"], None,
                        f"mean |Q − Q*| {summary['abs_err_mean']:.3g}; below LB "
                        f"{100 * summary['frac_below_lower']:.1f} %"))
    return rows


def _fig5(results, cfg, n_seeds):
    """Fig. 5: test time over training episodes, best and worst setting per algorithm."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for algo, (label, _) in ALGOS.items():
        times = {g: _mean_time(results, algo, *g, n_seeds) for g in cfg["grid"]}
        picks = {"best": min(times, key=times.get), "worst": max(times, key=times.get)}
        for which, (lr, it) in picks.items():
            curves = [results[f"{_name(algo, lr, it)}/seed{k}"]["curve"] for k in range(n_seeds)]
            x = [p["steps"] for p in curves[0]]
            y = np.mean([[p["test_time"] for p in c] for c in curves], axis=0)
            ax.plot(x, y, "-" if algo == "qg-ddpg" else "--", marker="o",
                    label=f"{label} {which} ({lr:.0e}, {it})")
    ax.axhline(results["random/seed0"]["test_time"], color="grey", lw=0.8, label="random")
    ax.set(xlabel="training steps", ylabel="mean test time, steps (max = not solved)",
           ylim=(0, cfg["max_steps"] * 1.05), title="s004 shaft_bearing (Fig. 5)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig
