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
at 45°, ±5 mm; hole ±10 mm; N = 15; K = 70 mm; γ = 0.99) with seed 003's
force noise N(0, 0.2² N²) per sample and its joint-position noise
N(0, 0.02² rad²) in two readings (:data:`NOISE_READINGS`): per sample into
the skill controller and the observation (the main setting) or as a
per-episode offset (the variant); see :mod:`precise_insert.envs.skill` for
why a per-sample draw cannot enter the torque impedance loop. SB3 learners
of :mod:`precise_insert.learning.sb3_runner` unchanged except for the
warm-up / rollout sizes a small budget forces (:func:`learner_overrides`).

Controls, on the same stratified hole offsets and reset seeds as the
learners (so episodes pair): each learner's untrained policy (same
algorithm, config and seed, 0 skill executions: :func:`untrained_model`),
the zero action of T̂1 and T̂2 (ω = 0, v_xy = 6.25 mm/s; T̂2 also k = 5.5e-4
m/(N·s), F_z = 10.5 N) and the scripted straight slide (ω = 0, 10 mm/s).
Claims: :mod:`precise_insert.experiments.s003_claims`, from the stored
``final_episodes.json`` of every trial.

Learning curves: the runner's evaluations (every ``eval_every`` skill
executions, ``eval_episodes`` rollouts on fixed reset seeds). Table I: after
training, the deterministic policy on a stratified set of hole offsets
(:mod:`precise_insert.experiments.s003_table` says how the bins are read and
weighted).

Budgets: :data:`_FULL` (the default, ≈ 4 h on two workers at ~1 s of CPU per skill
execution: five learners × 3 seeds × 1000 skill executions, main noise reading); :data:`_PAPER`
(``--paper-scale``) is what the issue asks, all five learners × 3 seeds ×
5000 skill executions with both noise readings (tens of hours on one
worker), resuming by finished trial and from SB3 checkpoints inside a trial.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np

from precise_insert.experiments.report import (
    ClaimsReport,
    ExperimentReport,
    Row,
    save_figure,
    success_interval,
)
from precise_insert.experiments.s003_table import BINS, pool_rows, stratified_offsets
from precise_insert.experiments.sweep import Trial, run_sweep

TASK = "peg_skill"
ENV_ID = "precise_insert/Skill-v0"
#: Built for ``experiment s003 --paper-scale`` (:data:`_PAPER`).
PAPER_SCALE = True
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
#: Seed 003's randomisations (§III-B, §IV-A) as SkillEnvConfig fields, two readings of
#: the joint noise "N(0 rad, 0.02² rad²) added to the joint position signals the robot
#: controller receives" (EXPERIMENTS.md s003, "Noise"); the force noise N(0, 0.2² N²) per
#: sample in both. "per_sample" (the main setting): a fresh draw every 10 ms sample that
#: the skill controller and the observation read (the believed tip pose), the torque
#: impedance loop, which stands in for the paper's directly written joint velocities and
#: flange-peg compliance, receives the true joint positions. "per_episode" (the variant):
#: one draw per episode, received by the impedance loop and the skills alike.
NOISE_READINGS = {
    "per_sample": {"force_noise_std": 0.2, "joint_offset_std": 0.0, "joint_noise_std": 0.02,
                   "joint_noise_renewal": "sample", "joint_noise_loop": "skills"},
    "per_episode": {"force_noise_std": 0.2, "joint_offset_std": 0.02, "joint_noise_std": 0.0},
}
MAIN_NOISE, VARIANT_NOISE = "per_sample", "per_episode"
NOISE_LABELS = {"per_sample": "", "per_episode": " [per-episode joint offset]"}
#: Back-compatible name: the main reading.
NOISE = NOISE_READINGS[MAIN_NOISE]
SCRIPTED = "straight"
SCRIPTED_LABEL = "Scripted straight, \u03c9 = 0, 10 mm/s"
#: Fixed-action controls: key -> (label, action set, action in [-1, 1]^n).
#: The zero action maps (env.skill.skill_parameters) onto ω = 0 rad, v_xy = 6.25 mm/s
#: and, for T̂2, k = 5.5e-4 m/(N·s), F_z = 10.5 N (each range's midpoint).
CONTROLS = {
    "zero_t1": (f"Zero action, {_T1} (\u03c9 = 0, 6.25 mm/s)", "slide2", (0.0, 0.0)),
    "zero_t2": (f"Zero action, {_T2} (\u03c9 = 0, 6.25 mm/s, k = 5.5e-4, F_z = 10.5 N)",
                "slide4", (0.0, 0.0, 0.0, 0.0)),
    SCRIPTED: (SCRIPTED_LABEL, "slide2", (0.0, 1.0)),
}
UNTRAINED = "_untrained"
_OFF_POLICY = {"full": [], "quick": ["learner.learning_starts=3"], "paper": []}
# PPO's default rollout (2048) is longer than the default design's run: 200 gives it 5 updates
_PPO = {"full": ["learner.n_steps=200", "learner.batch_size=50"],
        "quick": ["learner.n_steps=3", "learner.batch_size=3"], "paper": []}
_T1_METHODS = ("sac_t1", "td3_t1", "ppo_t1")
#: The default design (issue 31's cut of the paper scale, the main noise reading only): all
#: five learners × 3 seeds × 1000 skill executions with SB3's defaults (PPO's rollout cut to
#: 200), the paper's curves (5 rollouts every 200), Table I on the 80 stratified offsets, every
#: learner's untrained policy and the three controls. ≈ 1000 training + 100 curve + ~350
#: Table I skill executions per learner trial at ~1 s each: ≈ 8 CPU h, ≈ 4 h on two workers;
#: it resumes by finished trial and from the checkpoints inside a trial, across sessions.
_FULL = dict(seeds=3, steps=1000, max_skills=15, eval_every=200, eval_episodes=5,
             checkpoint_every=200, per_stratum=20, mode="full", workers=2,
             readings={MAIN_NOISE: dict(methods=tuple(METHODS), controls=tuple(CONTROLS))})
#: What the issue asks (runs across sessions, resuming by finished trial and from SB3
#: checkpoints inside a trial): all 5 learners × 3 seeds × 5000 skill executions with
#: SB3's defaults, the paper's curves (5 rollouts every 200), Table I on 80 stratified
#: offsets; untrained policies and all three controls; both noise readings.
_PAPER = dict(seeds=3, steps=5000, max_skills=15, eval_every=200, eval_episodes=5,
              checkpoint_every=200, per_stratum=20, mode="paper", workers=1,
              readings={MAIN_NOISE: dict(methods=tuple(METHODS), controls=tuple(CONTROLS)),
                        VARIANT_NOISE: dict(methods=tuple(METHODS),
                                            controls=tuple(CONTROLS))})
_QUICK = dict(seeds=1, steps=6, max_skills=3, eval_every=6, eval_episodes=1,
              checkpoint_every=6, per_stratum=1, mode="quick", workers=None,
              readings={MAIN_NOISE: dict(methods=("sac_t1", "td3_t2", "ppo_t1"),
                                         controls=("zero_t1", SCRIPTED))})


def learner_overrides(algorithm: str, mode: str) -> list[str]:
    """The ``learner.KEY=VALUE`` changes to SB3's defaults a budget of ``mode`` needs."""
    table = _PPO if algorithm == "sb3-ppo" else _OFF_POLICY
    if mode not in table:
        raise ValueError(f"mode must be 'full', 'quick' or 'paper', got {mode!r}")
    return list(table[mode])


def evaluation_options(per_stratum: int) -> list[dict]:
    """Reset options of the final evaluation: the stratified hole offsets, m."""
    offsets = stratified_offsets(per_stratum, np.random.default_rng(OFFSET_SEED))
    return [{"hole_offset": [float(x), float(y)]} for x, y in offsets]


def _env_config(action_set: str, max_skills: int, noise: str = MAIN_NOISE):
    from precise_insert.configs.envs import SkillEnvConfig

    if noise not in NOISE_READINGS:
        raise ValueError(f"noise must be one of {tuple(NOISE_READINGS)}, got {noise!r}")
    return SkillEnvConfig(action_set=action_set, max_skills=max_skills,
                          **NOISE_READINGS[noise])


def _machine() -> dict:
    import torch

    from precise_insert.experiments.report import cpu_model

    return {"cpu": cpu_model(), "torch": torch.__version__,
            "torch_threads": torch.get_num_threads()}


# ------------------------------------------------------------------ trials
def learner_trial(*, out_dir: Path, seed: int, algorithm: str, action_set: str, steps: int,
                  max_skills: int, eval_every: int, eval_episodes: int, per_stratum: int,
                  overrides: list[str], noise: str = MAIN_NOISE,
                  checkpoint_every: int | None = None) -> dict:
    """Train one SB3 learner on Skill-v0 (resuming a run in ``out_dir``), then Table I.

    A run interrupted after a checkpoint resumes from it (``sb3_runner.train``
    with ``resume``); one interrupted before its first checkpoint starts afresh.
    """
    from precise_insert.learning.sb3_checkpoint import latest_checkpoint
    from precise_insert.learning.sb3_runner import RunSettings, evaluate_run, train

    out = Path(out_dir)
    settings = RunSettings(checkpoint_every=checkpoint_every or steps, eval_every=eval_every,
                           eval_episodes=eval_episodes)
    resume = (out / "run.json").exists()
    if resume and latest_checkpoint(out / "checkpoints") is None:
        # interrupted before its first checkpoint: nothing to resume, start afresh
        shutil.rmtree(out)
        out.mkdir(parents=True)
        resume = False
    trained = train(algorithm, out_dir=out, total_steps=steps, seed=seed,
                    learner_overrides=[] if resume else overrides,
                    env_id=None if resume else ENV_ID,
                    env_config=None if resume else _env_config(action_set, max_skills, noise),
                    settings=settings, resume=resume)
    options = evaluation_options(per_stratum)
    result = evaluate_run(out, len(options), FINAL_SEED, reset_options=options)
    return {**_finish(out, result["table"]), "resumed_from": trained["resumed_from"],
            "resume_exact": trained["resume_exact"], "steps": trained["steps"]}


def untrained_model(algorithm: str, overrides: list[str], env, seed: int):
    """The freshly built SB3 model of a learner: same algorithm, config and seed, 0 steps.

    Built as :func:`precise_insert.learning.sb3_runner.train` builds it (SB3's
    class on ``MlpPolicy`` with the learner config's keyword arguments and
    ``seed``); SB3 seeds torch before it creates the networks, so the weights
    are those a run of that seed starts from (a test checks it against
    ``train``'s first checkpoint). TD3's exploration noise is left out: the
    deterministic policy does not use it.
    """
    from stable_baselines3 import PPO, SAC, TD3

    from precise_insert.learning.sb3_config import make_learner_config

    cls = {"sb3-sac": SAC, "sb3-td3": TD3, "sb3-ppo": PPO}.get(algorithm)
    if cls is None:
        raise ValueError(f"algorithm must be sb3-sac, sb3-td3 or sb3-ppo, got {algorithm!r}")
    config = make_learner_config(algorithm, overrides)
    return cls("MlpPolicy", env, seed=seed, verbose=0, **config.sb3_kwargs())


def untrained_trial(*, out_dir: Path, seed: int, algorithm: str, action_set: str,
                    max_skills: int, per_stratum: int, overrides: list[str],
                    noise: str = MAIN_NOISE) -> dict:
    """A learner's untrained initial policy (deterministic) on the stratified offsets."""
    import torch

    from precise_insert.envs import make_env
    from precise_insert.learning.sb3_evaluate import rollout

    torch.set_num_threads(1)
    env = make_env(ENV_ID, _env_config(action_set, max_skills, noise))
    model = untrained_model(algorithm, overrides, env, seed)
    options = evaluation_options(per_stratum)
    rows = [rollout(model, env, FINAL_SEED + i, o) for i, o in enumerate(options)]
    env.close()
    return _finish(Path(out_dir), rows)


class FixedPolicy:
    """The same action at every step (``predict`` like SB3)."""

    def __init__(self, action) -> None:
        self.action = np.asarray(action, np.float32).copy()

    def predict(self, obs, deterministic: bool = True):
        del obs, deterministic
        return self.action.copy(), None


class StraightPolicy(FixedPolicy):
    """ω = 0 at the top speed: slide straight at the ideal hole (``predict`` like SB3)."""

    def __init__(self, action_size: int) -> None:
        action = np.zeros(action_size, np.float32)
        action[1] = 1.0  # v_xy = 10 mm/s; T̂2's k, F_z at their mid-range
        super().__init__(action)


def control_trial(*, out_dir: Path, seed: int, control: str, max_skills: int,
                  per_stratum: int, noise: str = MAIN_NOISE) -> dict:
    """A fixed-action control (:data:`CONTROLS`) on the same stratified offsets."""
    from precise_insert.envs import make_env
    from precise_insert.learning.sb3_evaluate import rollout

    del seed  # deterministic policy; the reset seeds are FINAL_SEED + i as for the learners
    if control not in CONTROLS:
        raise ValueError(f"control must be one of {tuple(CONTROLS)}, got {control!r}")
    _, action_set, action = CONTROLS[control]
    env = make_env(ENV_ID, _env_config(action_set, max_skills, noise))
    options = evaluation_options(per_stratum)
    policy = FixedPolicy(action)
    rows = [rollout(policy, env, FINAL_SEED + i, o) for i, o in enumerate(options)]
    env.close()
    return _finish(Path(out_dir), rows)


def scripted_trial(*, out_dir: Path, seed: int, action_set: str, max_skills: int,
                   per_stratum: int, noise: str = MAIN_NOISE) -> dict:
    """The straight-slide reference on the same stratified offsets (T̂1 actions)."""
    if action_set != "slide2":
        raise ValueError(f"the scripted slide runs on slide2 actions, got {action_set!r}")
    return control_trial(out_dir=out_dir, seed=seed, control=SCRIPTED, max_skills=max_skills,
                         per_stratum=per_stratum, noise=noise)


def _finish(out: Path, rows: list[dict]) -> dict:
    from precise_insert.atomic import write_text_atomically

    out.mkdir(parents=True, exist_ok=True)
    write_text_atomically(out / "final_episodes.json", json.dumps(rows, indent=1))
    pooled = pool_rows(rows)
    return {"bins": pooled["bins"], "mean_skills_used": _none_if_nan(pooled["mean_skills_used"]),
            "episodes": pooled["episodes"], **_machine()}


def _none_if_nan(x: float) -> float | None:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else x


# ------------------------------------------------------------------ experiment
S003Report = ClaimsReport  # claims, machine and the sweep's progress


def _config(quick: bool, paper_scale: bool) -> dict:
    if quick and paper_scale:
        raise ValueError("quick and paper_scale exclude each other")
    return _QUICK if quick else _PAPER if paper_scale else _FULL


def trial_name(noise: str, key: str, seed: int) -> str:
    """``<noise>/<method or control>/seed<k>`` (the trial's folder under ``runs/``)."""
    return f"{noise}/{key}/seed{seed}"


def sweep_trials(cfg: dict, n_seeds: int) -> list[Trial]:
    """Per noise reading (main first): fixed controls, then per seed the untrained policies
    and the learners."""
    fn = "precise_insert.experiments.s003:"
    trials = []
    for noise, part in cfg["readings"].items():
        for control in part["controls"]:
            trials.append(Trial(trial_name(noise, control, 0), fn + "control_trial", 0, dict(
                control=control, max_skills=cfg["max_skills"], per_stratum=cfg["per_stratum"],
                noise=noise)))
        for s in range(n_seeds):  # seed by seed, so that a partial sweep has whole pairs
            for key in part["methods"]:
                _, algo, action_set = METHODS[key]
                trials.append(Trial(trial_name(noise, key + UNTRAINED, s),
                                    fn + "untrained_trial", s, dict(
                    algorithm=algo, action_set=action_set, max_skills=cfg["max_skills"],
                    per_stratum=cfg["per_stratum"], noise=noise,
                    overrides=learner_overrides(algo, cfg["mode"]))))
            for key in part["methods"]:
                _, algo, action_set = METHODS[key]
                trials.append(Trial(trial_name(noise, key, s), fn + "learner_trial", s, dict(
                    algorithm=algo, action_set=action_set, steps=cfg["steps"],
                    max_skills=cfg["max_skills"], eval_every=cfg["eval_every"],
                    eval_episodes=cfg["eval_episodes"], per_stratum=cfg["per_stratum"],
                    overrides=learner_overrides(algo, cfg["mode"]), noise=noise,
                    checkpoint_every=cfg["checkpoint_every"])))
    return trials


def run(*, quick: bool, seeds: int | None, out_dir: Path, backend: str,
        ray_address: str | None, paper_scale: bool = False) -> ExperimentReport:
    """Table I, mean skills, Fig. 4, the controls and the claims (budgets: :data:`_FULL`,
    :data:`_PAPER` with ``paper_scale``, :data:`_QUICK`).

    The sweep resumes by finished trial (``runs/<trial>/result.json``) and a
    learner inside its trial from its newest SB3 checkpoint.
    """
    cfg = _config(quick, paper_scale)
    n_seeds = seeds or cfg["seeds"]
    trials = sweep_trials(cfg, n_seeds)
    kwargs = {} if cfg["workers"] is None else {"workers": cfg["workers"]}
    run_sweep(trials, out_dir=Path(out_dir) / "runs", backend=backend,
              ray_address=ray_address, **kwargs)
    return tabulate(Path(out_dir), cfg, n_seeds, quick=quick)


def partial_report(out_dir: Path, *, paper_scale: bool = True, quick: bool = False,
                   seeds: int | None = None) -> S003Report:
    """The report of a sweep cut short: the trials with a ``result.json`` only (runs nothing)."""
    cfg = _config(quick, paper_scale)
    return tabulate(Path(out_dir), cfg, seeds or cfg["seeds"], quick=quick)


def _read_trial(out: Path, name: str) -> tuple[dict, list[dict]] | None:
    folder = out / "runs" / name
    if not (folder / "result.json").exists():
        return None
    return (json.loads((folder / "result.json").read_text()),
            json.loads((folder / "final_episodes.json").read_text()))


def tabulate(out: Path, cfg: dict, n_seeds: int, *, quick: bool) -> S003Report:
    """Rows, claims and Fig. 4 from the finished trials under ``out/runs``."""
    report = S003Report("s003", quick, list(range(n_seeds)))
    finished, total = {}, sweep_trials(cfg, n_seeds)
    for t in total:
        got = _read_trial(out, t.name)
        if got is not None:
            finished[t.name] = got
    episodes: dict[str, dict[str, dict[int, list[dict]]]] = {}
    for noise, part in cfg["readings"].items():
        eps = episodes.setdefault(noise, {})
        keys = [*part["controls"], *(k + UNTRAINED for k in part["methods"]), *part["methods"]]
        for key in keys:
            n = 1 if key in CONTROLS else n_seeds
            runs = {s: finished[trial_name(noise, key, s)] for s in range(n)
                    if trial_name(noise, key, s) in finished}
            eps[key] = {s: rows for s, (_, rows) in runs.items()}
        for key in part["methods"]:
            report.rows.extend(method_rows(
                METHODS[key][0] + NOISE_LABELS[noise], key,
                [finished[trial_name(noise, key, s)][0] for s in sorted(eps[key])], cfg))
        for key in part["methods"]:
            label = METHODS[key][0] + ", untrained (0 skill executions)" + NOISE_LABELS[noise]
            report.rows.extend(method_rows(
                label, key + UNTRAINED,
                [finished[trial_name(noise, key + UNTRAINED, s)][0]
                 for s in sorted(eps[key + UNTRAINED])], cfg))
        for key in part["controls"]:
            report.rows.extend(method_rows(
                CONTROLS[key][0] + NOISE_LABELS[noise], key,
                [finished[trial_name(noise, key, 0)][0]] if eps[key] else [], cfg))
    from precise_insert.experiments.s003_claims import s003_claims

    report.claims = s003_claims(episodes, cfg)
    report.machine = _report_machine([r for r, _ in finished.values()])
    report.progress = {"trials_finished": len(finished), "trials": len(total),
                       "unfinished": [t.name for t in total if t.name not in finished]}
    for noise, part in cfg["readings"].items():
        if part["methods"]:
            figure = fig4(out, noise, part["methods"], n_seeds)
            report.figures.append(save_figure(
                figure, out / f"fig4_return_success_skills_{noise}.png"))
    return report


def _report_machine(results: list[dict]) -> dict:
    import os
    import platform

    import torch

    from precise_insert.experiments.report import cpu_model

    return {"cpu": cpu_model(), "nproc": os.cpu_count(), "torch": torch.__version__,
            "python": platform.python_version(),
            "trial_cpus": sorted({r["cpu"] for r in results if "cpu" in r}),
            "trial_torch_threads": sorted({r["torch_threads"] for r in results
                                           if "torch_threads" in r})}


def method_rows(label: str, key: str, runs: list[dict], cfg: dict) -> list[Row]:
    """Table I rows (one per bin, %), the raw inserted count and the mean-skills row of
    one method, seeds pooled (``runs``: the trials' results; none = rows of None)."""
    n = len(runs)
    episodes = sum(r["episodes"] for r in runs)
    if key in CONTROLS:
        after = "a fixed-action control (no training)"
    elif key.endswith(UNTRAINED):
        after = "0 skill executions (the freshly built model)"
    else:
        after = f"{cfg['steps']} skill executions"
    where = (f"{episodes} stratified evaluation episodes ({cfg['per_stratum']} per radius "
             f"stratum × {n} seed(s)), {after}, N = "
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
    wins = sum(int(r["bins"]["total"]["successes"]) for r in runs)
    if episodes:
        low, high = success_interval(wins, episodes)
        count_note = f"of {episodes} episodes, raw (95 % Wilson {low:.1f}–{high:.1f} %)"
    else:
        count_note = "no finished trial yet"
    rows.append(Row(label, TASK, "episodes inserted", float(wins) if episodes else None, None,
                    count_note))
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


def fig4(out: Path, noise: str, methods, n_seeds: int):
    """Fig. 4: average return, success rate and skills used over skill executions (seed mean)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.0, 7.5))
    axes = fig.subplots(3, 1, sharex=True)
    columns = (("mean_return", "average return", 1.0), ("success_rate", "success rate, %", 100.0),
               ("mean_skills_used", "skills used (successful)", 1.0))
    for key in methods:
        curves = [read_evaluations(out / "runs" / trial_name(noise, key, s) / "evaluations.csv")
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
    fig.suptitle(f"s003 peg_skill (Skill-v0), {noise} joint noise, mean of {n_seeds} seed(s)",
                 fontsize=9)
    fig.tight_layout()
    return fig
