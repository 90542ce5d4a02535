"""Seed 003: SAC / TD3 / PPO (stable-baselines3) learning slide-skill parameters on peg_skill.

Paper (§IV-B, Table I): SAC and TD3 with the action configurations T̂1
[ω, v_xy] and T̂2 [ω, v_xy, k, F_z], PPO (which "did not yield any
significant success"); 5 seeds, short runs of up to 50 000 and long runs of
up to 200 000 skill executions, evaluated every 200 skill executions with 5
rollouts; Table I gives the success rate by hole randomisation radius
≤ 2.5 / ≤ 5 / ≤ 10 mm / total (short runs 67.62–92.83 % total, long runs
up to 97.32 %); the mean skill count "converged towards 3"; Fig. 4 the
average return, success rate and skills used over training.

Ours: ``Skill-v0`` (peg_skill, the paper's start 45 mm from the ideal hole
at 45°, ±5 mm; hole ±10 mm; N = 15; K = 70 mm; γ = 0.99; seed 003's two
simulation randomisations, :data:`NOISE`: force noise N(0, 0.2² N²) per
sample and a per-episode joint-position offset N(0, 0.02² rad²) per joint
that the arm controller believes, see :mod:`precise_insert.envs.skill`)
with the SB3
learners of :mod:`precise_insert.learning.sb3_runner` unchanged except for
the warm-up / rollout sizes the tiny budget forces (``_FULL``/``_QUICK``).
Learning curves: the runner's evaluations (every ``eval_every`` skill
executions, ``eval_episodes`` rollouts on fixed reset seeds). Table I: after
training, the deterministic policy on a stratified set of hole offsets (the
same offsets for every method; :mod:`precise_insert.experiments.s003_table`
says how the bins are read and weighted). A scripted reference, "slide
straight at the ideal hole at full speed" (ω = 0, v_xy = 10 mm/s, and the
slide's default force law for T̂2's entries), runs on the same offsets: it
bounds what the task asks of a learner.

Budget: one skill execution costs ~4 s of CPU on this machine (measured,
EXPERIMENTS_s003 draft), so the full run trains ``steps`` = 60 skill
executions per run, 1 seed: 4 167× fewer than the paper's 5 seeds × 50 000
short-run skill executions per method.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np

from precise_insert.experiments.report import ExperimentReport, Row, save_figure
from precise_insert.experiments.s003_table import BINS, pool_rows, stratified_offsets
from precise_insert.experiments.sweep import Trial, run_sweep

TASK = "peg_skill"
ENV_ID = "precise_insert/Skill-v0"
#: Seed of the stratified evaluation offsets (the same for every method and seed).
OFFSET_SEED = 3003
#: Reset seeds of the final evaluation: episode i uses FINAL_SEED + i.
FINAL_SEED = 2_000_000
_T1, _T2 = "T\u03021", "T\u03022"  # T̂1, T̂2
# Table I (paper), short and long runs: ≤ 2.5 / ≤ 5 / ≤ 10 mm / total, %.
PAPER_SHORT = {
    "sac_t1": (100.0, 100.0, 98.36, 92.83),
    "sac_t2": (100.0, 98.77, 89.09, 78.28),
    "td3_t1": (100.0, 96.30, 78.68, 67.62),
    "td3_t2": (100.0, 99.51, 91.36, 83.95),
}
PAPER_LONG = {
    "sac_t1": (100.0, 99.75, 99.43, 96.37),
    "sac_t2": (98.10, 99.01, 97.98, 94.33),
    "td3_t1": (100.0, 99.75, 98.68, 97.32),
    "td3_t2": (100.0, 100.0, 96.09, 92.83),
}
PAPER_SKILLS = 3.0  # §IV-B: "the average skill count converged towards 3" (long runs)
# key: (label, algorithm, action set)
METHODS = {
    "sac_t1": (f"SAC, {_T1}", "sb3-sac", "slide2"),
    "sac_t2": (f"SAC, {_T2}", "sb3-sac", "slide4"),
    "td3_t1": (f"TD3, {_T1}", "sb3-td3", "slide2"),
    "td3_t2": (f"TD3, {_T2}", "sb3-td3", "slide4"),
    "ppo_t1": (f"PPO, {_T1}", "sb3-ppo", "slide2"),
}
BIN_METRICS = {"le_2.5mm": "success % r <= 2.5 mm", "le_5mm": "success % r <= 5 mm",
               "le_10mm": "success % r <= 10 mm", "total": "success % total"}
#: Why "total" may sit below every "r <= x" bin: it alone holds the square's corners.
TOTAL_NOTE = (
    "; total = every hole of the ±10 mm square, including its corners (10 < r <= 14.1 mm, "
    f"{100 * (1 - math.pi / 4):.1f} % of the area, the hardest holes), so it can be below "
    "every r <= x bin"
)
#: Seed 003's randomisations (§III-B, §IV-A) as SkillEnvConfig fields, set
#: explicitly so a run records them: force noise σ 0.2 N per sample; the
#: 0.02 rad joint-position noise read as a per-episode offset (a per-sample
#: draw of 0.02 rad trips the approach's force limit; see the env docstring).
NOISE = {"force_noise_std": 0.2, "joint_offset_std": 0.02, "joint_noise_std": 0.0}
SCRIPTED = "straight"
SCRIPTED_LABEL = "Scripted straight, \u03c9 = 0, 10 mm/s"
_OFF_POLICY = {"full": ["learner.learning_starts=20"], "quick": ["learner.learning_starts=3"]}
_PPO = {"full": ["learner.n_steps=20", "learner.batch_size=10"],
        "quick": ["learner.n_steps=3", "learner.batch_size=3"]}
_FULL = dict(seeds=1, steps=60, max_skills=15, eval_every=20, eval_episodes=2,
             per_stratum=2, methods=tuple(METHODS), mode="full")
_QUICK = dict(seeds=1, steps=6, max_skills=3, eval_every=6, eval_episodes=1,
              per_stratum=1, methods=("sac_t1", "td3_t2", "ppo_t1"), mode="quick")


def learner_overrides(algorithm: str, mode: str) -> list[str]:
    """The ``learner.KEY=VALUE`` changes to SB3's defaults a budget of ``mode`` needs."""
    table = _PPO if algorithm == "sb3-ppo" else _OFF_POLICY
    if mode not in table:
        raise ValueError(f"mode must be 'full' or 'quick', got {mode!r}")
    return list(table[mode])


def evaluation_options(per_stratum: int) -> list[dict]:
    """Reset options of the final evaluation: the stratified hole offsets, m."""
    offsets = stratified_offsets(per_stratum, np.random.default_rng(OFFSET_SEED))
    return [{"hole_offset": [float(x), float(y)]} for x, y in offsets]


def _env_config(action_set: str, max_skills: int):
    from precise_insert.configs.envs import SkillEnvConfig

    return SkillEnvConfig(action_set=action_set, max_skills=max_skills, **NOISE)


# ------------------------------------------------------------------ trials
def learner_trial(*, out_dir: Path, seed: int, algorithm: str, action_set: str, steps: int,
                  max_skills: int, eval_every: int, eval_episodes: int, per_stratum: int,
                  overrides: list[str]) -> dict:
    """Train one SB3 learner on Skill-v0 (resuming a run in ``out_dir``), then Table I."""
    from precise_insert.learning.sb3_checkpoint import latest_checkpoint
    from precise_insert.learning.sb3_runner import RunSettings, evaluate_run, train

    out = Path(out_dir)
    settings = RunSettings(checkpoint_every=steps, eval_every=eval_every,
                           eval_episodes=eval_episodes)
    resume = (out / "run.json").exists()
    if resume and latest_checkpoint(out / "checkpoints") is None:
        # interrupted before its first checkpoint: nothing to resume, start afresh
        shutil.rmtree(out)
        out.mkdir(parents=True)
        resume = False
    train(algorithm, out_dir=out, total_steps=steps, seed=seed,
          learner_overrides=[] if resume else overrides,
          env_id=None if resume else ENV_ID,
          env_config=None if resume else _env_config(action_set, max_skills),
          settings=settings, resume=resume)
    options = evaluation_options(per_stratum)
    result = evaluate_run(out, len(options), FINAL_SEED, reset_options=options)
    return _finish(out, result["table"])


class StraightPolicy:
    """ω = 0 at the top speed: slide straight at the ideal hole (``predict`` like SB3)."""

    def __init__(self, action_size: int) -> None:
        self.action = np.zeros(action_size, np.float32)
        self.action[1] = 1.0  # v_xy = 10 mm/s; T̂2's k, F_z at their mid-range

    def predict(self, obs, deterministic: bool = True):
        del obs, deterministic
        return self.action.copy(), None


def scripted_trial(*, out_dir: Path, seed: int, action_set: str, max_skills: int,
                   per_stratum: int) -> dict:
    """The straight-slide reference on the same stratified offsets."""
    from precise_insert.envs import make_env
    from precise_insert.learning.sb3_evaluate import rollout

    del seed  # deterministic policy; the reset seeds are FINAL_SEED + i as for the learners
    env = make_env(ENV_ID, _env_config(action_set, max_skills))
    options = evaluation_options(per_stratum)
    policy = StraightPolicy(env.action_space.shape[0])
    rows = [rollout(policy, env, FINAL_SEED + i, o) for i, o in enumerate(options)]
    env.close()
    return _finish(Path(out_dir), rows)


def _finish(out: Path, rows: list[dict]) -> dict:
    from precise_insert.atomic import write_text_atomically

    write_text_atomically(out / "final_episodes.json", json.dumps(rows, indent=1))
    pooled = pool_rows(rows)
    return {"bins": pooled["bins"], "mean_skills_used": _none_if_nan(pooled["mean_skills_used"]),
            "episodes": pooled["episodes"]}


def _none_if_nan(x: float) -> float | None:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else x


# ------------------------------------------------------------------ experiment
def run(*, quick: bool, seeds: int | None, out_dir: Path, backend: str,
        ray_address: str | None) -> ExperimentReport:
    """Table I, mean skills and Fig. 4 (see the module docstring for the budget).

    Full: 5 learners (SAC, TD3 × T̂1, T̂2; PPO × T̂1) × 1 seed × 60 skill
    executions (SAC/TD3 learn from skill 20, PPO updates every 20), learning
    curves from 2 rollouts every 20 skill executions, Table I on 8 stratified
    offsets (2 per radius stratum), N = 15; the scripted reference on the
    same 8. Quick: SAC T̂1, TD3 T̂2, PPO T̂1 × 6 skill executions, N = 3,
    one 1-rollout evaluation, 4 offsets (1 per stratum).
    """
    cfg = _QUICK if quick else _FULL
    n_seeds = seeds or cfg["seeds"]
    fn = "precise_insert.experiments.s003:"
    trials = []
    for key in cfg["methods"]:
        _, algo, action_set = METHODS[key]
        for s in range(n_seeds):
            trials.append(Trial(f"{key}/seed{s}", fn + "learner_trial", s, dict(
                algorithm=algo, action_set=action_set, steps=cfg["steps"],
                max_skills=cfg["max_skills"], eval_every=cfg["eval_every"],
                eval_episodes=cfg["eval_episodes"], per_stratum=cfg["per_stratum"],
                overrides=learner_overrides(algo, cfg["mode"]))))
    trials.append(Trial(f"{SCRIPTED}/seed0", fn + "scripted_trial", 0, dict(
        action_set="slide2", max_skills=cfg["max_skills"], per_stratum=cfg["per_stratum"])))
    results = run_sweep(trials, out_dir=Path(out_dir) / "runs", backend=backend,
                        ray_address=ray_address)
    by_name = {r["trial"]: r for r in results}
    report = ExperimentReport("s003", quick, list(range(n_seeds)))
    for key in cfg["methods"]:
        runs = [by_name[f"{key}/seed{s}"] for s in range(n_seeds)]
        report.rows.extend(method_rows(METHODS[key][0], key, runs, cfg))
    report.rows.extend(method_rows(SCRIPTED_LABEL, SCRIPTED, [by_name[f"{SCRIPTED}/seed0"]], cfg))
    figure = fig4(Path(out_dir), cfg["methods"], n_seeds)
    report.figures.append(save_figure(figure, Path(out_dir) / "fig4_return_success_skills.png"))
    return report


def method_rows(label: str, key: str, runs: list[dict], cfg: dict) -> list[Row]:
    """Table I rows (one per bin, %) and the mean-skills row of one method, seeds pooled."""
    n = len(runs)
    episodes = sum(r["episodes"] for r in runs)
    where = (f"{episodes} stratified evaluation episodes ({cfg['per_stratum']} per radius "
             f"stratum × {n} seed(s)) after {cfg['steps']} skill executions, N = "
             f"{cfg['max_skills']}; area-weighted")
    paper, long = PAPER_SHORT.get(key), PAPER_LONG.get(key)
    rows = []
    for j, (bin_name, _) in enumerate(BINS):
        rates = [r["bins"][bin_name]["success_rate"] for r in runs]
        rates = [x for x in rates if x is not None and not math.isnan(x)]
        ours = 100.0 * float(np.mean(rates)) if rates else None
        note = where + (f"; mean of {n} seeds" if n > 1 else "")
        if paper is not None:
            note += f"; paper short runs (long: {long[j]:.2f} %)"
        elif key == "ppo_t1":
            note += "; paper: PPO 'did not yield any significant success' (no number)"
        if bin_name == "total":
            note += TOTAL_NOTE
        rows.append(Row(label, TASK, BIN_METRICS[bin_name], ours,
                        None if paper is None else paper[j], note))
    skills = [r["mean_skills_used"] for r in runs if r["mean_skills_used"] is not None]
    rows.append(Row(label, TASK, "mean skills (successful episodes)",
                    float(np.mean(skills)) if skills else None,
                    PAPER_SKILLS if key in PAPER_SHORT else None,
                    where.replace("; area-weighted", "; unweighted")
                    + ("; paper ≈ 3 (§IV-B, long runs)" if key in PAPER_SHORT else "")))
    return rows


def read_evaluations(path: Path) -> dict[str, np.ndarray]:
    """step, mean_return, success_rate, mean_skills_used columns of a run's ``evaluations.csv``."""
    if not path.is_file():
        return {}
    with path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    names = ("step", "mean_return", "success_rate", "mean_skills_used")
    return {n: np.array([float(r[n]) if r.get(n, "") not in ("", "nan") else np.nan
                         for r in rows]) for n in names}


def nan_mean_rows(values: np.ndarray) -> np.ndarray:
    """Column means of (seeds, points) ignoring NaN; NaN where a column is all NaN."""
    v = np.asarray(values, dtype=float)
    ok = np.isfinite(v)
    count = ok.sum(axis=0)
    total = np.where(ok, v, 0.0).sum(axis=0)
    return np.divide(total, count, out=np.full(total.shape, np.nan), where=count > 0)


def fig4(out: Path, methods, n_seeds: int):
    """Fig. 4: average return, success rate and skills used over skill executions (seed mean)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 7.5))
    axes = fig.subplots(3, 1, sharex=True)
    columns = (("mean_return", "average return", 1.0), ("success_rate", "success rate, %", 100.0),
               ("mean_skills_used", "skills used (successful)", 1.0))
    for key in methods:
        curves = [read_evaluations(out / "runs" / key / f"seed{s}" / "evaluations.csv")
                  for s in range(n_seeds)]
        curves = [c for c in curves if c and c["step"].size]
        if not curves:
            continue
        steps = curves[0]["step"]
        curves = [c for c in curves if np.array_equal(c["step"], steps)]
        for ax, (col, _, scale) in zip(axes, columns, strict=True):
            ax.plot(steps, nan_mean_rows(np.array([c[col] for c in curves]) * scale),
                    marker=".", label=METHODS[key][0])
    for ax, (_, ylabel, _) in zip(axes, columns, strict=True):
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
    axes[1].set_ylim(-2, 102)
    axes[-1].set_xlabel("skill executions")
    if axes[0].get_lines():
        axes[0].legend(fontsize=7)
    fig.suptitle(f"s003 peg_skill (Skill-v0), mean of {n_seeds} seed(s)", fontsize=9)
    fig.tight_layout()
    return fig
