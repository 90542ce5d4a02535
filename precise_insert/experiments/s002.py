"""Seed 002: residual recurrent TD3 with a decaying nominal controller on frame_insert.

Paper (Table 1, 100 insertions with the best-learnt policy after 3000 training
steps, goal noise σ = 15 mm on x, y, z): residual recurrent TD3 with decay
94 %, without decay 24 %, residual TD3 with decay 69 %, without decay 10 %,
impedance control without RL 40 %; Fig. 4: success rate and episode length
over training steps (5 seeds).

Before any learner's number, the experiment measures how hard our frame task
is for a blind controller: the impedance controller tracking the nominal
alone (no RL, no decay, and the decaying nominal of the issue's measurement)
over evaluation episodes whose goal errors are recorded, beside the analytic
estimate :func:`blind_success_probability` of a position controller that
succeeds when each lateral error lies inside the capture half-width
r = clearance + hole chamfer + peg chamfer and the vertical error leaves the
success depth reachable. A separate, clearly named scenario variant
``frame_funnel`` (10 mm chamfer, deeper frame) has a capture funnel closer to
what the paper's 40 % implies; the preset itself is not changed.

Budget (``run`` docstring) is scaled to fit 30 min on two cores.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import numpy as np

from precise_insert.atomic import write_text_atomically
from precise_insert.envs.episode import end_reason
from precise_insert.experiments.report import (
    ExperimentReport,
    Row,
    end_reason_counts,
    save_figure,
    success_interval,
)
from precise_insert.experiments.sweep import Trial, run_sweep

TASK = "frame_insert"
SIGMA = 0.015  # m, the paper's goal noise per axis
# method key: (label, algorithm or None for no RL, decay, paper Table 1 %)
METHODS = {
    "rrtd3_decay": ("Residual recurrent TD3 with decay + IC", "td3-recurrent", True, 94.0),
    "rrtd3": ("Residual recurrent TD3 + IC", "td3-recurrent", False, 24.0),
    "rtd3_decay": ("Residual TD3 with decay + IC", "td3", True, 69.0),
    "rtd3": ("Residual TD3 + IC", "td3", False, 10.0),
}
NO_DECAY = "controller.blend.decay=false"
# Separate variant with a larger capture funnel (chamfer <= peg radius is the preset's bound).
FUNNEL = ["hole.chamfer=0.01", "hole.depth=0.035", "hole.outer_half_width=0.045",
          "insertion_depth=0.015"]
_FULL = dict(seeds=2, steps=3000, eval_episodes=20, ic_episodes=60, methods=tuple(METHODS))
# The paper's own budget (Table 1: 5 seeds, 100 insertions); 101 min on two idle cores (session 5).
_PAPER = dict(_FULL, seeds=5, eval_episodes=100, ic_episodes=100)
PAPER_SCALE = True  # `experiment s002 --paper-scale` runs _PAPER
_QUICK = dict(seeds=1, steps=120, eval_episodes=2, ic_episodes=3,
              methods=("rrtd3_decay", "rtd3_decay"))
_QUICK_LOOP = {"learning_starts": 64, "random_steps": 64, "batch_size": 16}


def blind_success_probability(r: float, sigma: float, k: int, z_margin: float) -> float:
    """P(success) of a blind position controller under Gaussian goal noise.

    Success needs |e_i| < r on each of the ``k`` constrained lateral axes and
    e_z < z_margin on the insertion axis (the assumed goal above the true one
    by less than the depth between the success depth and the goal):
    (2Φ(r/σ) − 1)^k · Φ(z_margin/σ).

    Args:
        r: capture half-width per lateral axis, m (> 0).
        sigma: goal noise σ per axis, m (> 0).
        k: number of constrained lateral axes (>= 0).
        z_margin: m; ``math.inf`` when depth never limits.
    """
    for name, value in (("r", r), ("sigma", sigma)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a finite number > 0 m, got {value!r}")
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise ValueError(f"k must be an integer >= 0, got {k!r}")
    if not isinstance(z_margin, (int, float)) or math.isnan(z_margin):
        raise ValueError(f"z_margin must be a number (m) or inf, got {z_margin!r}")

    def phi(x: float) -> float:
        return 0.5 * (1.0 + math.erf(x / math.sqrt(2.0)))

    return (2.0 * phi(r / sigma) - 1.0) ** k * phi(z_margin / sigma)


def capture_geometry(overrides: list[str]) -> dict:
    """Capture half-width r and z margin of frame_insert with ``overrides``, m."""
    from precise_insert.envs import load_env_scenario

    s = load_env_scenario(TASK, list(overrides))
    r = s.hole.clearance + s.hole.chamfer + s.peg.chamfer
    return {"r": r, "z_margin": s.hole.depth - s.insertion_depth, "k": 2}


# ------------------------------------------------------------------ trials
def ic_trial(*, out_dir: Path, seed: int, episodes: int, overrides: list[str]) -> dict:
    """Impedance control over the nominal alone (zero residual), goal errors recorded."""
    from precise_insert.configs.envs import InsertionEnvConfig
    from precise_insert.envs import make_env
    from precise_insert.learning.core import eval_seed

    env = make_env("precise_insert/Insertion-v0", InsertionEnvConfig(
        base_policy="blend", scenario=TASK, scenario_overrides=list(overrides)))
    rows = []
    for j in range(episodes):
        _, info = env.reset(seed=eval_seed(seed, j))
        error = info["goal_assumed"] - env.unwrapped.p_goal  # P_gc − P_g, m, W
        steps, done, step_info = 0, False, {}
        while not done:
            _, _, term, trunc, step_info = env.step(np.zeros(3, np.float32))
            steps, done = steps + 1, term or trunc
        rows.append({"error": [float(e) for e in error], "steps": steps,
                     "success": bool(step_info.get("is_success", False)),
                     "end_reason": end_reason(step_info)})
    env.close()
    geo = capture_geometry(overrides)
    predicted = [_captured(r["error"], geo) for r in rows]
    agree = float(np.mean([p == r["success"] for p, r in zip(predicted, rows, strict=True)]))

    write_text_atomically(Path(out_dir) / "episodes.json", json.dumps(rows, indent=1))
    return {"success_rate": float(np.mean([r["success"] for r in rows])),
            "mean_steps": float(np.mean([r["steps"] for r in rows])),
            "capture_model_agreement": agree, **geo,
            "analytic": blind_success_probability(geo["r"], SIGMA, geo["k"], geo["z_margin"])}


def _captured(error, geo) -> bool:
    e = np.asarray(error)
    return bool(np.all(np.abs(e[:2]) < geo["r"]) and e[2] < geo["z_margin"])


def learner_trial(*, out_dir: Path, seed: int, algorithm: str, decay: bool, steps: int,
                  eval_episodes: int, loop: dict, env: dict | None = None) -> dict:
    """Train one residual learner on frame_insert, then evaluate it.

    ``env``: env config overrides (``RunSpec.env``, e.g. ``{"failure_reward": -100.0}``).
    """
    from precise_insert.learning.runs import RunSpec, build_run, write_spec

    spec = RunSpec(algorithm=algorithm, scenario=TASK, seed=seed, loop=dict(loop),
                   overrides=[] if decay else [NO_DECAY], env=dict(env or {}))
    write_spec(spec, out_dir)
    run = build_run(spec)
    trainer = run.trainer(out_dir, overwrite=True)  # a cut trial starts over
    trainer.learn(steps)
    result = trainer.evaluate(eval_episodes)
    run.env.close()
    episodes = result["episodes"]
    write_text_atomically(Path(out_dir) / "eval_episodes.json", json.dumps(episodes, indent=1))
    return {"success_rate": result["success_rate"], "mean_steps": result["mean_steps"],
            "end_reasons": end_reason_counts(episodes)}


def sweep_trials(cfg: dict, n_seeds: int, *, loop: dict) -> list[Trial]:
    """The no-RL controllers first, then the learners seed by seed.

    Seed-major order: a sweep cut short leaves every method with the same
    finished seeds, so its partial table compares like with like.
    """
    trials = [Trial(f"{name}/seed0", "precise_insert.experiments.s002:ic_trial", 0,
                    dict(episodes=cfg["ic_episodes"], overrides=ov))
              for name, ov in {"ic": [NO_DECAY], "ic_decay": [],
                               "ic_funnel": [NO_DECAY, *FUNNEL]}.items()]
    for s in range(n_seeds):
        for key in cfg["methods"]:
            _, algo, decay, _ = METHODS[key]
            trials.append(Trial(f"{key}/seed{s}", "precise_insert.experiments.s002:learner_trial",
                                s, dict(algorithm=algo, decay=decay, steps=cfg["steps"],
                                        eval_episodes=cfg["eval_episodes"], loop=loop)))
    return trials


# ------------------------------------------------------------------ experiment
def run(*, quick: bool, seeds: int | None, out_dir: Path, backend: str,
        ray_address: str | None, paper_scale: bool = False) -> ExperimentReport:
    """Table 1 and Fig. 4 on our frame task, plus the task-difficulty check.

    Full: 4 learners × 2 seeds × 3000 steps, 20 evaluation episodes per run
    (paper: 5 seeds, 100 insertions with the best policy: factors 2.5 and 5),
    60 episodes of each no-RL controller (1826 s on two idle cores, session
    6: the 30-min aim overshot by 1.4 %). Quick: 2 learners × 1 seed × 120
    steps (learning from step 64, batch 16), 2 evaluation episodes, 3
    episodes of each no-RL controller. ``paper_scale``: the paper's 5 seeds and
    100 evaluation insertions per run, 100 episodes of each no-RL controller.
    """
    if quick and paper_scale:
        raise ValueError("quick and paper_scale exclude each other")
    cfg = _QUICK if quick else _PAPER if paper_scale else _FULL
    n_seeds = seeds or cfg["seeds"]
    trials = sweep_trials(cfg, n_seeds, loop=_QUICK_LOOP if quick else {})
    results = run_sweep(trials, out_dir=Path(out_dir) / "runs", backend=backend,
                        ray_address=ray_address)
    by_name = {r["trial"]: r for r in results}
    report = ExperimentReport("s002", quick, list(range(n_seeds)))
    report.rows.extend(_learner_rows(by_name, cfg, n_seeds))
    report.rows.extend(_ic_rows(by_name, cfg))
    figure = _fig4(Path(out_dir), cfg["methods"], n_seeds)
    report.figures.append(save_figure(figure, Path(out_dir) / "fig4_success_length.png"))
    return report


def _learner_rows(by_name, cfg, n_seeds) -> list[Row]:
    rows = []
    for key in cfg["methods"]:
        label, _, _, paper = METHODS[key]
        n = cfg["eval_episodes"]
        results = [by_name[f"{key}/seed{s}"] for s in range(n_seeds)]
        wins = [_successes(r, n) for r in results]
        best = max(wins)
        rows.append(Row(label, TASK, "success % (best seed)", 100.0 * best / n, paper,
                        f"{n} eval episodes per seed after {cfg['steps']} steps; best seed "
                        f"{best}/{n} ({_interval(best, n)}); mean over {n_seeds} seed"
                        f"{'s' if n_seeds > 1 else ''} "
                        f"{100.0 * sum(wins) / (n * n_seeds):.1f} % (pooled {sum(wins)}/"
                        f"{n * n_seeds}, {_interval(sum(wins), n * n_seeds)}); paper: best "
                        "of 5 seeds, 100 insertions (Table 1)"
                        + _ends_note(results)))
    return rows


def _ends_note(results: list[dict]) -> str:
    """How the evaluation episodes ended, summed over seeds ('' for runs that lack it)."""
    if not all("end_reasons" in r for r in results):
        return ""
    total = Counter()
    for r in results:
        total.update(r["end_reasons"])
    return "; ends: " + ", ".join(f"{k or 'other'} {v}" for k, v in sorted(total.items()))


def _successes(result: dict, episodes: int) -> int:
    return int(round(result["success_rate"] * episodes))


def _interval(successes: int, trials: int) -> str:
    low, high = success_interval(successes, trials)
    return f"95 % Wilson {low:.1f}–{high:.1f} %"


def _ic_rows(by_name, cfg) -> list[Row]:
    n = cfg["ic_episodes"]
    ic, dec, fun = (by_name[f"{k}/seed0"] for k in ("ic", "ic_decay", "ic_funnel"))

    def geo_note(r):
        return (f"r = clearance + chamfers = {r['r'] * 1e3:.1f} mm, z margin "
                f"{r['z_margin'] * 1e3:.0f} mm, k = 2; capture model matches "
                f"{100 * r['capture_model_agreement']:.0f} % of the {n} episodes")

    return [
        Row("Impedance control without RL (nominal, no decay)", TASK, "success %",
            100 * ic["success_rate"], 40.0,
            f"{n} episodes, zero residual ({_interval(_successes(ic, n), n)}; Table 1)"),
        Row("Decaying nominal alone (zero residual)", TASK, "success %",
            100 * dec["success_rate"], None,
            f"{n} episodes ({_interval(_successes(dec, n), n)}); the issue measured 7 % on 30"),
        Row("Blind position control, analytic (2Φ(r/σ)−1)^2·Φ(z/σ)", TASK, "success %",
            100 * ic["analytic"], 40.0, geo_note(ic)),
        Row("Impedance control without RL (nominal, no decay)", "frame_funnel", "success %",
            100 * fun["success_rate"], 40.0,
            f"{n} episodes ({_interval(_successes(fun, n), n)}); variant overrides "
            f"{' '.join(FUNNEL)} (not the preset)"),
        Row("Blind position control, analytic", "frame_funnel", "success %",
            100 * fun["analytic"], 40.0, geo_note(fun)),
    ]


def _fig4(out: Path, methods, n_seeds):
    """Fig. 4: running success rate and episode length over training steps, mean of seeds."""
    from matplotlib.figure import Figure

    from precise_insert.learning.progress import read_progress

    fig = Figure(figsize=(9, 3.5))
    ax_s, ax_l = fig.subplots(1, 2)
    for key in methods:
        curves = [read_progress(out / "runs" / key / f"seed{s}" / "progress.csv")
                  for s in range(n_seeds)]
        curves = [c for c in curves if c]
        if not curves:
            continue
        grid = np.linspace(0, max(float(c[-1]["steps"]) for c in curves), 50)
        for ax, col, scale in ((ax_s, "success_rate", 100.0), (ax_l, "episode_length", 1.0)):
            ys = [np.interp(grid, [float(r["steps"]) for r in c],
                            [float(r[col]) * scale for r in c]) for c in curves]
            ax.plot(grid, np.mean(ys, axis=0), label=METHODS[key][0])
    ax_s.set(xlabel="training steps", ylabel="success rate (last 20 episodes), %", ylim=(-2, 102))
    ax_l.set(xlabel="training steps", ylabel="episode length, steps")
    ax_s.legend(fontsize=7)
    fig.suptitle(f"s002 frame_insert, σ = 15 mm, mean of {n_seeds} seed(s)")
    fig.tight_layout()
    return fig
