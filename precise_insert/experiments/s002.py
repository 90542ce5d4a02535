"""Seed 002: residual recurrent TD3 with a decaying nominal controller on frame_insert.

Paper (Table 1, 100 insertions with the best-learnt policy after 3000 training
steps, goal noise σ = 15 mm on x, y, z): residual recurrent TD3 with decay
94 %, without decay 24 %, residual TD3 with decay 69 %, without decay 10 %,
impedance control without RL 40 %; Fig. 4: success rate and episode length
over training steps (5 seeds); successful insertions take 45 steps on average.

The task (issue 30) is seed 002's, set on top of the ``frame_insert`` preset
by :data:`PAPER_TASK` (scenario overrides) and :data:`PAPER_ENV` (env
settings); the preset itself is unchanged, because a 10 cm start and a 10 mm
funnel would move the preset's built-in-strategy and simulation benchmark
rows and the tests that pin them. What is the paper's and what we chose:

- Paper (§4.1, Algorithm 1): start ≈ 10 cm in front of the assumed goal
  along the approach (``start_above_goal``); actions at 15 Hz (the env's
  ``policy_hz``: 65 ms, 13 ticks of the 5 ms controller, 15.4 Hz); T = 100
  actions per episode and λ_k = max(0, 1 − k/T) per action
  (``controller.blend.horizon_steps``); the sparse reward −1 per step, +100 at
  the goal; goal noise N(0, 15 mm) on X, Y, Z (the blend env's defaults).
- Left open by the paper, calibrated with impedance control + nominal alone
  (never a learner) to its only anchor, IC alone at 40 % (calibration reset seeds
  50000–50129, not the experiment's; EXPERIMENTS.md): a hanger-like lead-in
  funnel — a 10 mm 45° chamfer on the frame (the preset's upper bound, the
  part's half-width) and a 3 mm chamfer on the part, a 45 mm deep frame with
  success counted at 15 mm (so the funnel lies above the success depth and
  a goal assumed up to 30 mm too high still reaches it) — and the nominal's
  clip ("saturated within a suitable range", eq 8): 3 mm laterally, 20 mm
  along the approach. The clip bounds the spring force of the impedance
  toward the assumed goal to S·clip (600 N/m: 1.8 N laterally, 12 N axially),
  so the chamfer can push the part sideways off a wrong lateral goal
  (measured on calibration seeds: with a 2 mm part chamfer a 10 mm lateral clip
  inserts 14 of 60 starts, 3 mm 23 of 60; a 3 mm part chamfer then 53 of 130).
  The impedance controller's gains are the preset's (its loop analysis is
  untouched: the clip shapes the reference, not the loop). The residual's
  limit stays 10 mm per axis (``residual_limit``, the old default).

Before any learner's number, the experiment measures how hard the task is for
a blind controller: the impedance controller tracking the nominal alone (no
RL, no decay; and the decaying nominal), over evaluation episodes whose goal
errors are recorded, beside the analytic estimate
:func:`blind_success_probability` of a position controller that succeeds when
each lateral error lies inside the capture half-width r = clearance + hole
chamfer + part chamfer and the vertical error leaves the success depth
reachable; and the same on the preset's own geometry (``ic_preset``).

``table.json`` carries ``claims`` (:func:`claims`, computed from the stored
episodes) and ``machine``. :func:`partial_report` tabulates a sweep cut short
(finished trials only).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import numpy as np

from precise_insert.atomic import write_text_atomically
from precise_insert.experiments.report import (
    ClaimsReport,
    ExperimentReport,
    Row,
    cpu_model,
    end_reason_counts,
    save_figure,
    success_interval,
)
from precise_insert.experiments.sweep import Trial, run_sweep

TASK = "frame_insert"
SIGMA = 0.015  # m, the paper's goal noise per axis
PAPER_IC = 40.0  # %, Table 1: impedance control without RL
PAPER_SUCCESS_STEPS = 45.0  # steps, §4.2: mean episode length of the original object
# method key: (label, algorithm, decay, paper Table 1 %)
METHODS = {
    "rrtd3_decay": ("Residual recurrent TD3 with decay + IC", "td3-recurrent", True, 94.0),
    "rrtd3": ("Residual recurrent TD3 + IC", "td3-recurrent", False, 24.0),
    "rtd3_decay": ("Residual TD3 with decay + IC", "td3", True, 69.0),
    "rtd3": ("Residual TD3 + IC", "td3", False, 10.0),
}
NO_DECAY = "controller.blend.decay=false"
#: seed 002's blend horizon: T = 100 actions, λ per action (not 3 s).
PAPER_HORIZON = "controller.blend.horizon_steps=100"
#: seed 002's task on top of the frame_insert preset (see the module docstring).
PAPER_TASK = (
    PAPER_HORIZON,
    "controller.blend.clip=[0.003,0.003,0.02]",  # m: lateral, lateral, approach
    "hole.chamfer=0.01",  # m, the lead-in funnel (<= the part's half-width)
    "peg.chamfer=0.003",  # m
    "hole.depth=0.045",  # m
    "hole.outer_half_width=0.045",  # m, room for the 21.5 mm mouth
    "insertion_depth=0.015",  # m, below the 10 mm funnel
)
#: Drake hydroelastic modulus of the foam-wrapped part, Pa (seed 002 §4.2.2; see :data:`FOAM`).
FOAM_MODULUS = 1.5e5
#: seed 002 §4.2.2's foam-wrapped object, overrides on top of :data:`PAPER_TASK`.
#: The part is 5 mm larger per side (half side 15 mm) and soft; the frame keeps
#: its 11.5 mm half opening (hence a negative clearance, 3.5 mm of interference
#: per side, which the foam takes up). Drake's compliant box has a pressure
#: field p = E·d/d_max with d_max = 15 mm (the half side, the medial axis),
#: while a 5 mm foam layer of modulus E_f gives p = E_f·δ/5 mm: E = 3·E_f.
#: E = 1.5e5 Pa is E_f ≈ 50 kPa, a firm polyurethane foam at large strain; the
#: lined-up part inserts in 33 actions (the original object 21) below the
#: nominal's 12 N push. Not 5e4 Pa (E_f ≈ 17 kPa, chosen first): the box is soft
#: to its medial axis, and at 5e4 Pa most insertions ended with the part's
#: 10 mm core inside the frame's wall (measured, EXPERIMENTS.md "Robustness");
#: at 1.5e5 Pa none did, in the same probes. The compliant box ignores
#: ``peg_resolution_hint`` (Drake meshes a Box on its medial axis), so the
#: preset's hint stays. Not modelled: the foam under the tip (the part's length
#: and its 3 mm tip chamfer stay), foam densification, and a rigid core.
FOAM = (
    "peg.radius=0.015",  # m, half side: 10 mm + 5 mm foam
    "hole.clearance=-0.0035",  # m: frame half opening 11.5 mm, part 15 mm
    "hole.interference=true",
    f"contact.peg_hydroelastic_modulus={FOAM_MODULUS:g}",  # Pa
)
#: seed 002's task with the foam-wrapped object.
FOAM_TASK = (*PAPER_TASK, *FOAM)
#: seed 002 §4.2.3's hanging setup, overrides on top of :data:`PAPER_TASK`: "we
#: rotate the frame and reposition it". The frame's axis tilts 45° toward the
#: robot (H rotated −45° about y) and the frame is raised 20 cm; the policy
#: observes and acts in H (``envs.observation.PolicyFrame``), as the paper's
#: hanger-frame states, so the same weights run unchanged. 45°, not a vertical
#: frame with a horizontal axis: the arm's inverse kinematics from its home
#: configuration reaches no start 10 cm in front of a horizontal-axis frame at
#: the six placements tried (0.2–0.5 m high, 0.45–0.7 m out), and random
#: restarts found only flipped-wrist configurations at some (EXPERIMENTS.md);
#: raised 20 cm, not 10: at 10 cm 3 of 300 evaluation resets had no IK solution.
HANGING = (f"robot.hole_rpy=[0,{-math.pi / 4!r},0]", "robot.hole_position=[0.5,0,0.3]")
#: seed 002's task on the rotated, repositioned frame.
HANGING_TASK = (*PAPER_TASK, *HANGING)
#: The robustness rows (§4.2.2–4.2.3): variant -> (overrides after the run's
#: own task, the paper's insertions of 100 with its best policy).
ROBUSTNESS = {"foam": (FOAM, 85.0), "hanging": (HANGING, 86.0)}
#: the learner whose best seed the robustness rows evaluate (the paper's method).
ROBUSTNESS_METHOD = "rrtd3_decay"
#: seed 002's env settings (InsertionEnvConfig fields; RunSpec.env).
PAPER_ENV = {
    "start_above_goal": 0.1,  # m, "≈ 10 cm in front of the assumed goal position"
    "residual_limit": [0.01, 0.01, 0.01],  # m per action unit (the clip changed)
    "termination": {"workspace_radius": 0.12, "workspace_height": 0.2},  # m, the 10 cm start
}
_FULL = dict(seeds=2, steps=3000, eval_episodes=20, ic_episodes=60, methods=tuple(METHODS))
# The paper's own budget (Table 1: 5 seeds, 100 insertions).
_PAPER = dict(_FULL, seeds=5, eval_episodes=100, ic_episodes=100)
PAPER_SCALE = True  # `experiment s002 --paper-scale` runs _PAPER
_QUICK = dict(seeds=1, steps=120, eval_episodes=2, ic_episodes=3,
              methods=("rrtd3_decay", "rtd3_decay"))
_QUICK_LOOP = {"learning_starts": 64, "random_steps": 64, "batch_size": 16}
# The no-RL controllers: name -> scenario overrides (all with PAPER_ENV).
IC_TRIALS = {
    "ic": [*PAPER_TASK, NO_DECAY],
    "ic_decay": list(PAPER_TASK),
    "ic_preset": [PAPER_HORIZON, NO_DECAY],  # the preset's geometry and clip, paper start
}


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


def capture_geometry(overrides) -> dict:
    """Capture half-width r and z margin of frame_insert with ``overrides``, m."""
    from precise_insert.envs import load_env_scenario

    s = load_env_scenario(TASK, list(overrides))
    r = s.hole.clearance + s.hole.chamfer + s.peg.chamfer
    return {"r": r, "z_margin": s.hole.depth - s.insertion_depth, "k": 2}


def paper_env_config(overrides=PAPER_TASK, env: dict | None = None):
    """The InsertionEnvConfig of seed 002's task: blend base, ``overrides``, :data:`PAPER_ENV`.

    Args:
        overrides: scenario overrides on frame_insert (default :data:`PAPER_TASK`).
        env: more InsertionEnvConfig fields on top of :data:`PAPER_ENV`.
    """
    from precise_insert.configs.envs import InsertionEnvConfig, TerminationConfig

    settings = {**PAPER_ENV, **(env or {})}
    settings["termination"] = TerminationConfig(**settings["termination"])
    return InsertionEnvConfig(base_policy="blend", scenario=TASK,
                              scenario_overrides=list(overrides), **settings)


# ------------------------------------------------------------------ trials
def ic_trial(*, out_dir: Path, seed: int, episodes: int, overrides: list[str]) -> dict:
    """Impedance control over the nominal alone (zero residual), goal errors recorded.

    The episodes run through the one rollout (:func:`precise_insert.learning.rollout.evaluate`)
    on the core's evaluation seeds; the policy records each reset's goal error
    P_gc − P_g in the hole frame's axes (m; W's on an unrotated frame).
    """
    from precise_insert.envs import make_env
    from precise_insert.learning.core import eval_seed
    from precise_insert.learning.rollout import ConstantPolicy, evaluate

    env = make_env("precise_insert/Insertion-v0", paper_env_config(overrides))
    errors: list[list[float]] = []

    class ZeroResidual(ConstantPolicy):
        def reset(self, info: dict) -> None:
            error = info["goal_assumed"] - env.unwrapped.p_goal  # P_gc − P_g, m, W
            error = env.unwrapped.policy_frame.to_H(error)  # lateral, lateral, axial
            errors.append([float(e) for e in error])

    result = evaluate(env, ZeroResidual(np.zeros(3, np.float32)),
                      seeds=[eval_seed(seed, j) for j in range(episodes)])
    rows = [{"reset_seed": e["seed"], "error": error, "steps": e["steps"],
             "success": e["success"], "end_reason": e["end_reason"]}
            for e, error in zip(result["episodes"], errors, strict=True)]
    env.close()
    geo = capture_geometry(overrides)
    predicted = [_captured(r["error"], geo) for r in rows]
    agree = float(np.mean([p == r["success"] for p, r in zip(predicted, rows, strict=True)]))

    write_text_atomically(Path(out_dir) / "episodes.json", json.dumps(rows, indent=1))
    return {"success_rate": float(np.mean([r["success"] for r in rows])),
            "successes": int(sum(r["success"] for r in rows)), "episodes": len(rows),
            "mean_steps": float(np.mean([r["steps"] for r in rows])),
            "end_reasons": end_reason_counts(rows),
            "capture_model_agreement": agree, **geo,
            "analytic": blind_success_probability(geo["r"], SIGMA, geo["k"], geo["z_margin"])}


def _captured(error, geo) -> bool:
    e = np.asarray(error)
    return bool(np.all(np.abs(e[:2]) < geo["r"]) and e[2] < geo["z_margin"])


def learner_trial(*, out_dir: Path, seed: int, algorithm: str, decay: bool, steps: int,
                  eval_episodes: int, loop: dict, env: dict | None = None,
                  overrides: list[str] | None = None) -> dict:
    """Train one residual learner on seed 002's task, then evaluate it.

    ``overrides``: scenario overrides (default :data:`PAPER_TASK`); ``env``:
    env config overrides on top of :data:`PAPER_ENV` (``RunSpec.env``, e.g.
    ``{"failure_reward": -100.0}``). The result records the CPU model and
    torch's thread count of the process that trained it.
    """
    import torch

    from precise_insert.learning.runs import RunSpec, build_run, write_spec

    task = list(PAPER_TASK if overrides is None else overrides)
    spec = RunSpec(algorithm=algorithm, scenario=TASK, seed=seed, loop=dict(loop),
                   overrides=task if decay else [*task, NO_DECAY],
                   env={**PAPER_ENV, **(env or {})})
    write_spec(spec, out_dir)
    run = build_run(spec)
    trainer = run.trainer(out_dir, overwrite=True)  # a cut trial starts over
    trainer.learn(steps)
    result = trainer.evaluate(eval_episodes)
    run.env.close()
    episodes = result["episodes"]
    write_text_atomically(Path(out_dir) / "eval_episodes.json", json.dumps(episodes, indent=1))
    return {"success_rate": result["success_rate"], "mean_steps": result["mean_steps"],
            "successes": int(sum(bool(e["success"]) for e in episodes)),
            "episodes": len(episodes), "end_reasons": end_reason_counts(episodes),
            "cpu": cpu_model(), "torch": torch.__version__,
            "torch_threads": torch.get_num_threads()}


def sweep_trials(cfg: dict, n_seeds: int, *, loop: dict) -> list[Trial]:
    """The no-RL controllers first, then the learners seed by seed.

    Seed-major order: a sweep cut short leaves every method with the same
    finished seeds, so its partial table compares like with like.
    """
    trials = [Trial(f"{name}/seed0", "precise_insert.experiments.s002:ic_trial", 0,
                    dict(episodes=cfg["ic_episodes"], overrides=list(ov)))
              for name, ov in IC_TRIALS.items()]
    for s in range(n_seeds):
        for key in cfg["methods"]:
            _, algo, decay, _ = METHODS[key]
            trials.append(Trial(f"{key}/seed{s}", "precise_insert.experiments.s002:learner_trial",
                                s, dict(algorithm=algo, decay=decay, steps=cfg["steps"],
                                        eval_episodes=cfg["eval_episodes"], loop=loop)))
    return trials


def robustness_trials(out: Path, cfg: dict, n_seeds: int) -> list[Trial]:
    """Seed 002 §4.2.2–4.2.3, run after the learners: every :data:`ROBUSTNESS` variant.

    Impedance control alone (nominal, no decay) on each variant, and the best
    seed of :data:`ROBUSTNESS_METHOD` (chosen by its training curve, as its
    Table 1 row) evaluated there without training, on its own evaluation seeds
    (the episodes pair with its stored evaluation). The policy trials appear
    only once every seed of that method has finished: the best seed is final.
    """
    trials = [Trial(f"ic_{kind}/seed0", "precise_insert.experiments.s002:ic_trial", 0,
                    dict(episodes=cfg["ic_episodes"], overrides=[*PAPER_TASK, *ov, NO_DECAY]))
              for kind, (ov, _) in ROBUSTNESS.items()]
    if ROBUSTNESS_METHOD not in cfg["methods"]:
        return trials
    stats = _learner_stats(Path(out), ROBUSTNESS_METHOD, n_seeds)
    if len(stats["seeds"]) < n_seeds:
        return trials
    best = stats["best"]
    run_dir = Path(out).resolve() / "runs" / ROBUSTNESS_METHOD / f"seed{best}"
    return trials + [
        Trial(f"robust_{kind}/seed{best}",
              "precise_insert.experiments.s002_robustness:robustness_trial", best,
              dict(run_dir=str(run_dir), overrides=list(ov), episodes=cfg["eval_episodes"]))
        for kind, (ov, _) in ROBUSTNESS.items()]


# ------------------------------------------------------------------ experiment
S002Report = ClaimsReport  # claims, machine and the sweep's progress


def _config(quick: bool, paper_scale: bool) -> dict:
    if quick and paper_scale:
        raise ValueError("quick and paper_scale exclude each other")
    return _QUICK if quick else _PAPER if paper_scale else _FULL


def run(*, quick: bool, seeds: int | None, out_dir: Path, backend: str,
        ray_address: str | None, paper_scale: bool = False) -> ExperimentReport:
    """Table 1 and Fig. 4 on seed 002's task, the task-difficulty rows and the claims.

    Full: 4 learners × 2 seeds × 3000 steps, 20 evaluation episodes per run,
    60 episodes of each no-RL controller. ``paper_scale``: the paper's 5 seeds
    and 100 evaluation insertions per run, 100 episodes of each no-RL
    controller. Then the robustness rows (:func:`robustness_trials`: the foam
    part and the hanging frame, as many episodes as a learner's evaluation).
    Quick: 2 learners × 1 seed × 120 steps (learning from step 64, batch 16),
    2 evaluation episodes, 3 episodes of each no-RL controller.
    The sweep resumes by finished trial (``runs/<trial>/result.json``).
    """
    cfg = _config(quick, paper_scale)
    n_seeds = seeds or cfg["seeds"]
    trials = sweep_trials(cfg, n_seeds, loop=_QUICK_LOOP if quick else {})
    run_sweep(trials, out_dir=Path(out_dir) / "runs", backend=backend, ray_address=ray_address)
    run_sweep(robustness_trials(Path(out_dir), cfg, n_seeds), out_dir=Path(out_dir) / "runs",
              backend=backend, ray_address=ray_address)
    return tabulate(Path(out_dir), cfg, n_seeds, quick=quick)


def partial_report(out_dir: Path, *, paper_scale: bool = True, quick: bool = False,
                   seeds: int | None = None) -> S002Report:
    """The report of a sweep cut short: the trials with a ``result.json`` only.

    Runs nothing; write it with ``report.write_report(report, out_dir)``.
    """
    cfg = _config(quick, paper_scale)
    return tabulate(Path(out_dir), cfg, seeds or cfg["seeds"], quick=quick)


def _results(out: Path, cfg: dict, n_seeds: int) -> dict[str, dict]:
    """Finished trials' results by trial name."""
    names = [*(f"{k}/seed0" for k in IC_TRIALS),
             *(f"{k}/seed{s}" for s in range(n_seeds) for k in cfg["methods"])]
    found = {}
    for name in names:
        path = out / "runs" / name / "result.json"
        if path.exists():
            found[name] = json.loads(path.read_text())
    return found


def tabulate(out: Path, cfg: dict, n_seeds: int, *, quick: bool) -> S002Report:
    """Rows, claims and Fig. 4 from the finished trials under ``out/runs``."""
    by_name = _results(out, cfg, n_seeds)
    report = S002Report("s002", quick, list(range(n_seeds)))
    per = {key: _learner_stats(out, key, n_seeds) for key in cfg["methods"]}
    report.rows.extend(_learner_rows(per, cfg))
    report.rows.extend(_ic_rows(by_name))
    report.rows.extend(_funnel_rows(out, per, by_name))
    report.rows.extend(_robustness_rows(out, per, cfg))
    report.claims = claims(per, by_name.get("ic/seed0"), cfg)
    report.machine = machine(by_name)
    total = len(IC_TRIALS) + n_seeds * len(cfg["methods"])
    report.progress = {"trials_finished": len(by_name), "trials": total,
                       "seeds_finished": {k: v["seeds"] for k, v in per.items()},
                       "eval_seeds_disjoint_from_training": _seeds_disjoint(per, cfg)}
    figure = _fig4(out, cfg["methods"], n_seeds)
    report.figures.append(save_figure(figure, out / "fig4_success_length.png"))
    return report


def machine(by_name: dict) -> dict:
    """CPU model(s), ``nproc``, torch version and the trials' torch threads, as recorded."""
    import os
    import platform

    import torch

    learners = [r for r in by_name.values() if "torch_threads" in r]
    return {"cpu": cpu_model(), "nproc": os.cpu_count(), "torch": torch.__version__,
            "python": platform.python_version(),
            "trial_cpus": sorted({r["cpu"] for r in learners}),
            "trial_torch_threads": sorted({r["torch_threads"] for r in learners})}


def _learner_stats(out: Path, key: str, n_seeds: int) -> dict:
    """Evaluation episodes and training curve per finished seed of method ``key``.

    The best seed is chosen by its training curve (the running success rate
    of its last 20 training episodes, then its mean over the run), never by
    the evaluation episodes it is then scored on.
    """
    from precise_insert.learning.progress import read_progress

    seeds, evals, curves, training_episodes = [], {}, {}, {}
    for s in range(n_seeds):
        d = out / "runs" / key / f"seed{s}"
        if not (d / "result.json").exists():
            continue
        seeds.append(s)
        evals[s] = json.loads((d / "eval_episodes.json").read_text())
        curves[s] = read_progress(d / "progress.csv")
        training_episodes[s] = int(float(curves[s][-1]["episodes"])) if curves[s] else 0

    def selection(s):
        rates = [float(r["success_rate"]) for r in curves[s]] or [0.0]
        return (rates[-1], float(np.mean(rates)), -s)

    best = max(seeds, key=selection) if seeds else None
    return {"seeds": seeds, "evals": evals, "best": best, "training_episodes": training_episodes,
            "selection": {s: selection(s)[:2] for s in seeds}}


def _wins(episodes: list[dict]) -> int:
    return int(sum(bool(e["success"]) for e in episodes))


def _interval(successes: int, trials: int) -> str:
    low, high = success_interval(successes, trials)
    return f"95 % Wilson {low:.1f}–{high:.1f} %"


def _pooled(stats: dict) -> tuple[int, int]:
    eps = [e for s in stats["seeds"] for e in stats["evals"][s]]
    return _wins(eps), len(eps)


def _success_steps(episodes: list[dict]) -> float | None:
    steps = [float(e["steps"]) for e in episodes if e["success"]]
    return float(np.mean(steps)) if steps else None


def _learner_rows(per: dict, cfg: dict) -> list[Row]:
    rows = []
    for key, stats in per.items():
        label, _, _, paper = METHODS[key]
        if not stats["seeds"]:
            rows.append(Row(label, TASK, "success % (best seed)", None, paper,
                            "no seed finished yet"))
            continue
        b = stats["best"]
        ev = stats["evals"][b]
        k, n = _wins(ev), len(ev)
        pk, pn = _pooled(stats)
        per_seed = " / ".join(f"{_wins(stats['evals'][s])}" for s in stats["seeds"])
        steps = _success_steps(ev)
        rows.append(Row(
            label, TASK, "success % (best seed)", 100.0 * k / n, paper,
            f"{len(stats['seeds'])} seed(s) finished of {cfg['seeds']}; best seed {b} (chosen "
            f"by its training curve) {k}/{n} ({_interval(k, n)}); pooled {pk}/{pn} = "
            f"{100.0 * pk / pn:.1f} % ({_interval(pk, pn)}); inserted per seed "
            f"{stats['seeds']}: {per_seed} of {cfg['eval_episodes']}; mean steps of the best "
            f"seed's successes {'—' if steps is None else f'{steps:.1f}'} (paper 45); ends "
            + ", ".join(f"{r} {c}" for r, c in sorted(Counter(
                str(e["end_reason"]) for s in stats["seeds"]
                for e in stats["evals"][s]).items()))))
        rows.append(Row(label, TASK, "success % (pooled seeds)", 100.0 * pk / pn, None,
                        f"{pk}/{pn} ({_interval(pk, pn)}) over seeds {stats['seeds']}"))
    return rows


def _ic_rows(by_name: dict) -> list[Row]:
    def geo_note(r):
        return (f"r = clearance + chamfers = {r['r'] * 1e3:.1f} mm, z margin "
                f"{r['z_margin'] * 1e3:.0f} mm, k = 2; capture model matches "
                f"{100 * r['capture_model_agreement']:.0f} % of the {r['episodes']} episodes")

    labels = {"ic": ("Impedance control without RL (nominal, no decay)", TASK, PAPER_IC),
              "ic_decay": ("Decaying nominal alone (zero residual)", TASK, None),
              "ic_preset": ("Impedance control without RL, preset geometry and clip",
                            "frame_insert (preset)", PAPER_IC)}
    rows = []
    for name, (label, task, paper) in labels.items():
        r = by_name.get(f"{name}/seed0")
        if r is None:
            rows.append(Row(label, task, "success %", None, paper, "not run yet"))
            continue
        k, n = r["successes"], r["episodes"]
        ends = ", ".join(f"{a} {b}" for a, b in r["end_reasons"].items())
        rows.append(Row(label, task, "success %", 100.0 * r["success_rate"], paper,
                        f"{k}/{n} ({_interval(k, n)}); zero residual; mean steps "
                        f"{r['mean_steps']:.1f}; ends {ends}; overrides "
                        f"{' '.join(IC_TRIALS[name])}"))
        rows.append(Row(f"Blind position control, analytic (2Φ(r/σ)−1)^2·Φ(z/σ) [{name}]",
                        task, "success %", 100.0 * r["analytic"], paper, geo_note(r)))
    return rows


def _mcnemar(first: list[dict], second: list[dict]) -> str:
    """Paired exact McNemar of two episode lists on their shared reset seeds (two-sided)."""
    from scipy.stats import binomtest

    def by_seed(rows):
        return {r.get("seed", r.get("reset_seed")): bool(r["success"]) for r in rows}

    a, b = by_seed(first), by_seed(second)
    common = sorted(set(a) & set(b))
    only_a = sum(a[s] and not b[s] for s in common)
    only_b = sum(b[s] and not a[s] for s in common)
    p = binomtest(only_a, only_a + only_b, 0.5).pvalue if only_a + only_b else 1.0
    return (f"paired on {len(common)} reset seeds: {only_a} inserted only on the base task, "
            f"{only_b} only here, exact McNemar p = {p:.3g}")


def _robustness_rows(out: Path, per: dict, cfg: dict) -> list[Row]:
    """IC alone and the best policy on each :data:`ROBUSTNESS` variant (no retraining)."""
    rows = []
    label = METHODS[ROBUSTNESS_METHOD][0]
    stats = per.get(ROBUSTNESS_METHOD)
    for kind, (overrides, paper) in ROBUSTNESS.items():
        task = f"{TASK} ({kind})"
        ic = out / "runs" / f"ic_{kind}" / "seed0" / "result.json"
        if ic.exists():
            r = json.loads(ic.read_text())
            k, n = r["successes"], r["episodes"]
            ends = ", ".join(f"{a} {b}" for a, b in r["end_reasons"].items())
            rows.append(Row(f"Impedance control without RL, {kind}", task, "success %",
                            100.0 * r["success_rate"], None,
                            f"{k}/{n} ({_interval(k, n)}); ends {ends}; overrides "
                            f"{' '.join(overrides)}"))
        best = stats["best"] if stats else None
        folder = out / "runs" / f"robust_{kind}" / f"seed{best}"
        if best is None or not (folder / "result.json").exists():
            rows.append(Row(f"{label}, {kind}, no retraining", task, "success %", None, paper,
                            f"not run yet (runs once every seed of {ROBUSTNESS_METHOD} "
                            "has finished)"))
            continue
        eps = json.loads((folder / "eval_episodes.json").read_text())
        k, n = _wins(eps), len(eps)
        steps = _success_steps(eps)
        ends = ", ".join(f"{a} {c}" for a, c in sorted(Counter(
            str(e["end_reason"]) for e in eps).items()))
        rows.append(Row(
            f"{label}, {kind}, no retraining", task, "success %", 100.0 * k / n, paper,
            f"best seed {best}'s weights; {k}/{n} ({_interval(k, n)}); mean steps of the "
            f"successes {'—' if steps is None else f'{steps:.1f}'} (paper: foam 69, base 45); "
            f"ends {ends}; {_mcnemar(stats['evals'][best], eps)}"))
    return rows


def goal_errors(reset_seeds, overrides=PAPER_TASK) -> dict[int, list[float]]:
    """P_gc − P_g (3, m, W) of the env's reset with each seed in ``reset_seeds``.

    The assumed goal depends on the reset seed alone, so this recovers the goal
    error of any stored episode (learners' evaluations record only the seed).
    """
    from precise_insert.envs import make_env

    env = make_env("precise_insert/Insertion-v0", paper_env_config(overrides))
    out = {}
    for s in sorted(set(int(x) for x in reset_seeds)):
        _, info = env.reset(seed=s)
        out[s] = [float(e) for e in info["goal_assumed"] - env.unwrapped.p_goal]
    env.close()
    return out


def _outside(error, r: float) -> bool:
    """The lateral goal error leaves the funnel (no contact cue toward the hole there)."""
    return bool(max(abs(error[0]), abs(error[1])) >= r)


def _funnel_rows(out: Path, per: dict, by_name: dict) -> list[Row]:
    """Success inside and outside the funnel (lateral error < r or not), per controller.

    Outside the funnel the part lands on the frame's flat face, whose contact
    force carries no direction toward the hole: only a search inserts there.
    """
    ic = by_name.get("ic/seed0")
    if ic is None:
        return []
    r = ic["r"]
    groups = {"Impedance control without RL (nominal, no decay)":
              json.loads((out / "runs" / "ic" / "seed0" / "episodes.json").read_text())}
    seeds = [e["seed"] for st in per.values() for s in st["seeds"] for e in st["evals"][s]]
    errors = goal_errors(seeds) if seeds else {}
    for key, st in per.items():
        if st["seeds"]:
            groups[METHODS[key][0]] = [dict(e, error=errors[e["seed"]]) for s in st["seeds"]
                                       for e in st["evals"][s]]
    rows = []
    for label, eps in groups.items():
        parts = {side: [e for e in eps if _outside(e["error"], r) == (side == "outside")]
                 for side in ("inside", "outside")}
        for side, part in parts.items():
            k, n = _wins(part), len(part)
            rows.append(Row(label, TASK, f"success % with the lateral goal error {side} the "
                            f"funnel (r = {r * 1e3:.1f} mm)", 100.0 * k / n if n else None, None,
                            f"{k}/{n}" + (f" ({_interval(k, n)})" if n else "")))
    return rows


# ------------------------------------------------------------------ claims
def _claim(claim, paper, ours, test, p_value, holds) -> dict:
    return {"claim": claim, "paper": paper, "ours": ours, "test": test,
            "p_value": None if p_value is None else float(p_value),
            "holds": None if holds is None else bool(holds)}


def claims(per: dict, ic: dict | None, cfg: dict) -> list[dict]:
    """Seed 002's headline claims from the stored episodes (``holds`` computed here).

    1. Recurrent TD3 with decay reaches >= 80 % on its best seed (chosen by
       its training curve) within the training budget: holds when the
       evaluation rate is >= 80 %; p: exact binomial P(X <= k; p = 0.8).
    2. It beats impedance control alone: one-sided Fisher exact test of its
       best seed's evaluation against IC alone; holds at p < 0.01.
    3. The paper's order of the four learners (94 > 69 > 24 > 10 %), pair by
       adjacent pair, on the pooled evaluation episodes of all finished seeds:
       holds only where the 95 % Wilson intervals separate the pair in the
       paper's direction; p: one-sided Fisher exact test.
    4. Mean episode length of the best seed's successful insertions beside
       the paper's 45 steps (reported, no test: holds None).
    5. The calibration: IC alone inserts 30–50 % (paper 40 %); p: two-sided
       exact binomial test against 40 %.
    """
    from scipy.stats import binomtest, fisher_exact

    out = []
    main = per.get("rrtd3_decay")
    ic_k = ic_n = None
    if ic is not None:
        ic_k, ic_n = ic["successes"], ic["episodes"]
    if main and main["seeds"]:
        ev = main["evals"][main["best"]]
        k, n = _wins(ev), len(ev)
        budget = f"{cfg['steps']} training steps"
        out.append(_claim(
            f"Residual recurrent TD3 with decay reaches >= 80 % success on its best seed "
            f"within {budget}", "94 % of 100 (Table 1); > 80 % within 3000 steps (Fig. 4)",
            f"{100 * k / n:.1f} % ({k}/{n}, {_interval(k, n)}), best seed {main['best']} of "
            f"seeds {main['seeds']}", "exact binomial, P(X <= k; p = 0.8)",
            binomtest(k, n, 0.8, alternative="less").pvalue, k / n >= 0.8))
        if ic_k is not None:
            p = fisher_exact([[k, n - k], [ic_k, ic_n - ic_k]], alternative="greater")[1]
            out.append(_claim(
                "Residual recurrent TD3 with decay inserts more often than impedance control "
                "alone", "94 % vs 40 % (Table 1)",
                f"{100 * k / n:.1f} % ({k}/{n}) vs {100 * ic_k / ic_n:.1f} % ({ic_k}/{ic_n})",
                "Fisher exact, one-sided, p < 0.01", p, p < 0.01))
        steps = _success_steps(ev)
        out.append(_claim(
            "Mean episode length of successful insertions (recurrent TD3 with decay, best "
            "seed)", f"{PAPER_SUCCESS_STEPS:.0f} steps (§4.2)",
            "no success" if steps is None else f"{steps:.1f} steps over {k} insertions",
            "reported beside the paper, no test", None, None))
    order = ["rrtd3_decay", "rtd3_decay", "rrtd3", "rtd3"]
    for hi, lo in zip(order, order[1:], strict=False):
        if not (per.get(hi) and per[hi]["seeds"] and per.get(lo) and per[lo]["seeds"]):
            continue
        hk, hn = _pooled(per[hi])
        lk, ln = _pooled(per[lo])
        h_int, l_int = success_interval(hk, hn), success_interval(lk, ln)
        p = fisher_exact([[hk, hn - hk], [lk, ln - lk]], alternative="greater")[1]
        out.append(_claim(
            f"{METHODS[hi][0]} inserts more often than {METHODS[lo][0]}",
            f"{METHODS[hi][3]:.0f} % vs {METHODS[lo][3]:.0f} % (Table 1)",
            f"pooled {100 * hk / hn:.1f} % ({hk}/{hn}, {h_int[0]:.1f}–{h_int[1]:.1f}) vs "
            f"{100 * lk / ln:.1f} % ({lk}/{ln}, {l_int[0]:.1f}–{l_int[1]:.1f})",
            "95 % Wilson intervals separate (pooled seeds); p: Fisher exact, one-sided",
            p, h_int[0] > l_int[1]))
    if ic_k is not None:
        out.append(_claim(
            "Impedance control alone inserts 30–50 % (the task's calibration to the paper)",
            "40 % (Table 1)", f"{100 * ic_k / ic_n:.1f} % ({ic_k}/{ic_n}, "
            f"{_interval(ic_k, ic_n)})", "rate in [30, 50] %; p: exact binomial vs 40 %",
            binomtest(ic_k, ic_n, 0.4).pvalue, 0.3 <= ic_k / ic_n <= 0.5))
    return out


def _seeds_disjoint(per: dict, cfg: dict) -> bool:
    """No evaluation reset seed (any seed's, and IC's) is a reset seed of a training episode."""
    from precise_insert.learning.core import episode_seed, eval_seed

    evals, train = set(), set()
    for stats in per.values():
        for s in stats["seeds"]:
            evals.update(eval_seed(s, j) for j in range(len(stats["evals"][s])))
            train.update(episode_seed(s, e) for e in range(stats["training_episodes"][s] + 1))
    evals.update(eval_seed(0, j) for j in range(cfg["ic_episodes"]))
    return not (evals & train)


def _running(rows: list[dict], col: str, average: bool, window: int = 20) -> np.ndarray:
    """Column ``col`` of progress rows; with ``average``, its mean over the last ``window`` rows
    (episodes), as ``success_rate`` already is."""
    v = np.array([float(r[col]) for r in rows])
    if not average:
        return v
    c = np.concatenate([[0.0], np.cumsum(v)])
    i = np.arange(1, len(v) + 1)
    lo = np.maximum(0, i - window)
    return (c[i] - c[lo]) / (i - lo)


def _fig4(out: Path, methods, n_seeds):
    """Fig. 4: running success rate and episode length over training steps over seeds."""
    from matplotlib.figure import Figure

    from precise_insert.learning.progress import read_progress

    fig = Figure(figsize=(10, 3.8))
    ax_s, ax_l = fig.subplots(1, 2)
    shown = 0
    for key in methods:
        curves = [read_progress(out / "runs" / key / f"seed{s}" / "progress.csv")
                  for s in range(n_seeds)
                  if (out / "runs" / key / f"seed{s}" / "result.json").exists()]
        curves = [c for c in curves if c]
        if not curves:
            continue
        shown = max(shown, len(curves))
        grid = np.linspace(0, max(float(c[-1]["steps"]) for c in curves), 60)
        for ax, col, scale in ((ax_s, "success_rate", 100.0), (ax_l, "episode_length", 1.0)):
            ys = np.array([np.interp(grid, [float(r["steps"]) for r in c],
                                     _running(c, col, col == "episode_length") * scale)
                           for c in curves])
            (line,) = ax.plot(grid, ys.mean(axis=0),
                              label=f"{METHODS[key][0]} ({len(curves)} seeds)")
            ax.fill_between(grid, ys.min(axis=0), ys.max(axis=0), color=line.get_color(),
                            alpha=0.15, linewidth=0)
    ax_s.set(xlabel="training steps", ylabel="success rate (last 20 episodes), %", ylim=(-2, 102))
    ax_l.set(xlabel="training steps", ylabel="episode length (last 20 episodes), steps")
    if shown:
        ax_s.legend(fontsize=7)
    fig.suptitle(f"s002 (seed 002's task), σ = 15 mm: mean and min–max over up to {shown} "
                 "seed(s)")
    fig.tight_layout()
    return fig
