"""Trial functions of experiments s000 (DQfD, micro_peg) and s001 (GMR + NAF, pin_header).

Each function has the sweep signature ``fn(*, out_dir: Path, seed: int, **params) -> dict``
(JSON metrics) and writes its files into ``out_dir``: ``demos.npz`` (recorded
demonstrations), the run folder of ``precise-insert train`` (``run.json``,
``progress.csv``, ``checkpoints/``, ``final/``: training runs are built by
``learning.runs.build_run``) and ``eval_<name>.json`` (one row per evaluation
episode).

Every evaluation — trained learner, scripted demonstrator, GMR policy alone —
runs on the core's fixed evaluation seeds ``eval_seed(seed, j)``, so methods with
the same seed meet the same initial pose errors.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from precise_insert import checks
from precise_insert.atomic import write_text_atomically

__all__ = [
    "episodes_until_reward_stable",
    "episodes_until_stable",
    "eval_classic_discrete",
    "eval_gmr_alone",
    "record_demos",
    "residual_spec",
    "summarize_episodes",
    "train_dqfd",
    "train_residual",
    "unpriced_returns",
]

RESIDUAL_ALGORITHMS = ("naf", "ddpg")
BASES = ("gmr", "none")


def record_demos(
    *, out_dir: Path, seed: int, kind: str, scenario: str, overrides: list[str],
    episodes: int, max_steps: int,
) -> dict:
    """Record scripted force-guided demonstrations into ``out_dir/demos.npz``.

    Args:
        kind: "discrete" (DiscreteDemonstrator on DiscreteInsertion-v0, seed 000)
            or "continuous" (StageStepDemonstrator on Insertion-v0, seed 001).
        episodes: demonstration episodes (reset seeds ``seed + i``).
        max_steps: actions before truncation.

    Returns:
        ``path`` of the file and the demonstrations' summary.
    """
    from precise_insert import demos as d

    if kind not in ("discrete", "continuous"):
        raise ValueError(f"kind must be 'discrete' or 'continuous', got {kind!r}")
    env_id = d.DISCRETE_ENV_ID if kind == "discrete" else d.CONTINUOUS_ENV_ID
    demonstrator = d.DiscreteDemonstrator() if kind == "discrete" else d.StageStepDemonstrator()
    env = d.make_demo_env(env_id, scenario=scenario, scenario_overrides=list(overrides),
                          max_episode_steps=max_steps)
    recorded = d.record_demonstrations(env, demonstrator, episodes=episodes, seed=seed)
    env.close()
    path = d.save_demonstrations(recorded, Path(out_dir) / "demos.npz")
    summary = recorded.summary()
    return {"path": str(path), **{k: summary[k] for k in
                                  ("episodes", "successes", "mean_steps", "transitions")}}


# ---------------------------------------------------------------- evaluation helpers


def summarize_episodes(rows: list[dict]) -> dict:
    """Success rate, mean steps of the inserted episodes, mean and max of the peak radial force.

    Args:
        rows: per-episode dicts with ``success`` (bool), ``steps`` and
            ``max_radial_force`` (N, NaN when unknown).

    Returns:
        ``success_rate``, ``steps_per_insertion`` (None when nothing inserted),
        ``mean_max_radial_force_N`` and ``max_radial_force_N`` (None when unknown).
    """
    if not rows:
        raise ValueError("rows must hold at least one episode, got []")
    ok = [r["steps"] for r in rows if r["success"]]
    forces = np.array([r["max_radial_force"] for r in rows], dtype=float)
    finite = forces[np.isfinite(forces)]
    return {
        "episodes": len(rows),
        "success_rate": float(np.mean([bool(r["success"]) for r in rows])),
        "steps_per_insertion": float(np.mean(ok)) if ok else None,
        "mean_max_radial_force_N": float(finite.mean()) if finite.size else None,
        "max_radial_force_N": float(finite.max()) if finite.size else None,
    }


def _write_eval(out_dir: Path, name: str, rows: list[dict]) -> dict:
    summary = summarize_episodes(rows)
    clean = [{k: (None if isinstance(v, float) and not np.isfinite(v) else v)
              for k, v in r.items()} for r in rows]
    text = json.dumps({"summary": summary, "episodes": clean}, indent=1, allow_nan=False)
    write_text_atomically(Path(out_dir) / f"eval_{name}.json", text)
    return summary


def _scripted_episodes(env, policy, *, seed: int, episodes: int, radial) -> list[dict]:
    """Rows of ``policy`` (``act()``, :mod:`precise_insert.learning.rollout`) on the
    evaluation seeds ``eval_seed(seed, j)``: the one rollout the learners' tests use."""
    from precise_insert.learning.core import eval_seeds
    from precise_insert.learning.rollout import evaluate

    return evaluate(env, policy, seeds=eval_seeds(seed, episodes), radial_force=radial)[
        "episodes"]


def _learner_episodes(env, run, *, seed: int, episodes: int) -> list[dict]:
    from precise_insert.learning.core import evaluate_policy
    from precise_insert.learning.demo_data import radial_force_fn

    result = evaluate_policy(env, run.learner, episodes=episodes, seed=seed, config=run.loop,
                             radial_force=radial_force_fn(env))
    return result["episodes"]


# ---------------------------------------------------------------- s000: DQfD on micro_peg


def _discrete_env(overrides: list[str], *, modulate: bool, max_steps: int):
    from precise_insert.configs.envs import DiscreteEnvConfig
    from precise_insert.envs import make_env

    cfg = DiscreteEnvConfig(scenario="micro_peg", scenario_overrides=list(overrides),
                            modulate=modulate, max_episode_steps=max_steps)
    return make_env("precise_insert/DiscreteInsertion-v0", cfg)


def eval_classic_discrete(
    *, out_dir: Path, seed: int, overrides: list[str], episodes: int, max_steps: int,
    variants: dict[str, list[str]] | None = None,
) -> dict:
    """Seed 000's comparison method: the scripted force-guided strategy, fixed step (no K).

    The DiscreteDemonstrator picks one of the five actions from the contact
    wrench; the env's step modulation is off (the classic method has none).

    Args:
        overrides: scenario overrides of every evaluation.
        episodes: evaluation episodes per variant.
        variants: name → extra overrides (e.g. ``{"clearance_8um": ["hole.clearance=4e-6"]}``);
            the base setting is always evaluated as ``"base"``.

    Returns:
        One summary per variant (see :func:`summarize_episodes`).
    """
    from precise_insert.demos import DiscreteDemonstrator
    from precise_insert.learning.rollout import FunctionPolicy

    demonstrator = DiscreteDemonstrator()

    def act(obs, info):
        state = np.asarray(info["state"], dtype=float)
        return demonstrator.act(state[:3], float(state[6]), moment=state[3:5])

    out = {}
    for name, extra in {"base": [], **(variants or {})}.items():
        env = _discrete_env([*overrides, *extra], modulate=False, max_steps=max_steps)
        rows = _scripted_episodes(env, FunctionPolicy(act), seed=seed, episodes=episodes,
                                  radial=None)
        env.close()
        out[name] = _write_eval(out_dir, f"classic_{name}", rows)
    return out


def train_dqfd(
    *, out_dir: Path, seed: int, demos: str, overrides: list[str], steps: int,
    pretrain_updates: int, max_steps: int, eval_episodes: int, learner: dict | None = None,
    variants: dict[str, list[str]] | None = None, e_threshold: int | None = None,
    train_overrides: list[str] | None = None, checkpoint_every: int = 0,
) -> dict:
    """Train DQfD (seed 000) on micro_peg, then evaluate with and without K = e^r.

    Training runs on DiscreteInsertion-v0 with the step modulation on (the
    env default). ``demos`` is the demonstration file; ``pretrain_updates = 0``
    trains without pretraining (the demonstrations stay in the buffer's demo
    partition only when pretraining is on: without it the buffer starts empty).

    Args:
        demos: ``demos.npz`` of :func:`record_demos` (discrete).
        steps: env steps of interaction.
        pretrain_updates: updates on the demonstrations before interaction.
        eval_episodes: evaluation episodes per setting.
        learner: DQfDConfig overrides.
        variants: name → extra overrides, evaluated with K = e^r.
        e_threshold: finished episodes before the first interaction update
            (seed 000's E_threshold, ``LoopConfig.learning_starts_episodes``);
            None = the DQfD run's default (20, the paper's).
        train_overrides: overrides of the training env only, after ``overrides``
            (e.g. ``["fidelity=train"]``: train on micro_peg's cheaper tier);
            every evaluation runs on ``overrides`` alone (the faithful tier).
        checkpoint_every: env steps between checkpoints (0 = one at the end only): a
            trial cut short resumes from its newest checkpoint
            (:func:`~precise_insert.experiments.resumable.learn_resumably`).

    Every training step's exploration flag and reward go to ``actions.csv``
    (:mod:`precise_insert.experiments.action_log`, seed 000 Fig. 7(b)).

    Returns:
        Training counters, ``action_correctness_rate`` (final running rate of
        positive-reward greedy actions; None without a greedy action),
        ``greedy_actions`` and one evaluation summary per setting:
        ``eval_modulated``, ``eval_fixed_step``, ``eval_modulated_<variant>`` and, with
        ``train_overrides``, ``eval_modulated_train_tier`` (the tier it trained on, beside
        the faithful ``eval_modulated``: the transfer).
    """
    from precise_insert.experiments.action_log import ActionRecorder
    from precise_insert.experiments.resumable import EpisodeRecord, learn_resumably
    from precise_insert.learning.runs import RunSpec, build_run, write_spec

    spec = RunSpec(algorithm="dqfd", scenario="micro_peg",
                   overrides=[*overrides, *(train_overrides or [])], seed=seed,
                   demos=demos if pretrain_updates else "", max_episode_steps=max_steps,
                   loop={"pretrain_updates": pretrain_updates,
                         "checkpoint_every": checkpoint_every or steps,
                         **({} if e_threshold is None else
                            {"learning_starts_episodes": e_threshold})},
                   learner=dict(learner or {}))
    out_dir = Path(out_dir)
    write_spec(spec, out_dir)
    run = build_run(spec)
    recorder = run.learner = ActionRecorder(run.learner)
    record = EpisodeRecord(out_dir / "actions_by_episode.json")  # the action log, resumable

    def log_actions(trainer, event: str, row: dict) -> None:
        if event == "episode" and len(record.entries) < trainer.counters.episodes:
            record.append(recorder.episode_steps(trainer.counters.episodes - 1))  # finished

    def resumed(trainer) -> None:
        record.restore(trainer.counters.episodes)
        recorder.restore(record.entries)

    counters = learn_resumably(run, out_dir, steps, callbacks=[log_actions],
                               on_resume=resumed).counters
    result = {"steps": counters.steps, "episodes": counters.episodes,
              "updates": counters.updates, "pretrain_updates": counters.pretrain_done,
              "action_correctness_rate": recorder.write(out_dir / "actions.csv"),
              "greedy_actions": sum(not explored for _, explored, _ in recorder.steps)}
    settings = {"modulated": ([], True), "fixed_step": ([], False)}
    settings.update({f"modulated_{k}": (v, True) for k, v in (variants or {}).items()})
    if train_overrides:  # the transfer: the same policy on the tier it trained on
        settings["modulated_train_tier"] = (list(train_overrides), True)
    for name, (extra, modulate) in settings.items():
        env = _discrete_env([*overrides, *extra], modulate=modulate, max_steps=max_steps)
        rows = _learner_episodes(env, run, seed=seed, episodes=eval_episodes)
        env.close()
        result[f"eval_{name}"] = _write_eval(out_dir, name, rows)
    run.env.close()
    return result


# ---------------------------------------------------------------- s001: residual learners


def _fit_gmr(demos: str, seed: int):
    from precise_insert.learning import demo_data

    return demo_data.fit_gmr_policy(demo_data.load_demos(demos), seed=seed)


def eval_gmr_alone(
    *, out_dir: Path, seed: int, demos: str, scenario: str, overrides: list[str],
    episodes: int, max_steps: int, radial_force_limit: float = 0.0,
) -> dict:
    """Seed 001's initial policy alone: GMR fitted to the demonstrations, zero residual.

    Returns:
        The evaluation summary (see :func:`summarize_episodes`) and the GMM's K.
    """
    from precise_insert.envs import make_env
    from precise_insert.learning.demo_data import radial_force_fn
    from precise_insert.learning.rollout import ConstantPolicy
    from precise_insert.learning.runs import env_config

    gmr = _fit_gmr(demos, seed)
    spec = residual_spec("naf", "gmr", seed=seed, demos=demos, scenario=scenario,
                         overrides=overrides, max_steps=max_steps,
                         radial_force_limit=radial_force_limit)  # the residual runs' env
    env = make_env(spec.env_id, env_config(spec), gmr_policy=gmr)
    zero = ConstantPolicy(np.zeros(env.action_space.shape, dtype=np.float32))
    rows = _scripted_episodes(env, zero, seed=seed, episodes=episodes,
                              radial=radial_force_fn(env))
    env.close()
    return {**_write_eval(out_dir, "gmr_alone", rows),
            "gmm_components": int(gmr.n_components)}


def episodes_until_stable(success: list[int], *, window: int = 10, rate: float = 0.9) -> int | None:
    """First episode count after which the moving success rate never drops below ``rate``.

    Args:
        success: 0/1 per training episode, in order.
        window: episodes of the moving window W.
        rate: the stable success rate.

    Returns:
        k (episodes) such that every window of W episodes ending at or after
        episode k (1-based) has a success rate >= ``rate``; None when the run
        never got there (fewer than W episodes, or the last window is below).
    """
    checks.int_at_least("window", window, 1)
    s = np.asarray(success, dtype=float)
    if s.size < window:
        return None
    counts = np.convolve(s, np.ones(window), mode="valid")  # window ending at episode i+W
    return _stable_from(counts < rate * window - 1e-9, window)


def _stable_from(bad: np.ndarray, window: int) -> int | None:
    """1-based episode after the last bad trailing window (window j ends at episode j + W).

    None when the last window is bad; W when none is.
    """
    bad_at = np.flatnonzero(bad)
    if bad_at.size and bad_at[-1] == bad.size - 1:
        return None
    first = 0 if not bad_at.size else bad_at[-1] + 1
    return int(first + window)


def episodes_until_reward_stable(returns: list[float], *, window: int = 10,
                                 tolerance: float = 1.0) -> int | None:
    """Seed 001's criterion: the first episode after which the reward varies by less than 1.

    Seed 001 § IV-B-3: "The reward is considered to convergence if its
    variation is less than 1." Our reading (the paper gives no window): the
    variation is max − min of the episode returns over a trailing window of
    ``window`` episodes, and the run is stable from the first episode k
    such that every window ending at or after k varies by less than
    ``tolerance``. (The paper applies it to the mean curve of 5 seeds; pass
    that mean to do the same.)

    Args:
        returns: episode returns in order.
        window: episodes W of the trailing window.
        tolerance: the variation bound (seed 001: 1).

    Returns:
        k (1-based episode count, >= W), or None when the run never gets
        there (fewer than W episodes, or the last window varies by >= tolerance).
    """
    checks.int_at_least("window", window, 1)
    checks.positive("tolerance", tolerance)
    r = checks.finite_array("returns", returns)
    if r.size < window:
        return None
    windows = np.lib.stride_tricks.sliding_window_view(r, window)
    return _stable_from(windows.max(axis=1) - windows.min(axis=1) >= tolerance, window)


S001_DDPG = {"hidden": [256, 256], "tau": 0.005, "actor_lr": 1e-3, "critic_lr": 1e-3}
"""Seed 001's DDPG baseline settings over :class:`~precise_insert.learning.td3.DDPGConfig`
(seed 001 gives none): TD3's defaults, two critics' worth of width and Polyak targets;
the switches that make it DDPG (one critic, no smoothing, no delay) are DDPG's."""
S001_LOOP = {"batch_size": 64, "learning_starts": 64, "train_freq": 1, "gradient_steps": 1}
"""Seed 001's loop: one update per step on batches of 64 after 64 steps (both learners)."""
S001_MEMORY = 100_000


def residual_spec(algorithm: str, base: str, *, seed: int, demos: str, scenario: str,
                  overrides: list[str], max_steps: int, loop: dict | None = None,
                  learner: dict | None = None, reward: str = "",
                  radial_force_limit: float = 0.0,
                  failure_remaining_step_reward: float | None = None,
                  residual_limit: list[float] | None = None, step_limit_failure: bool = False):
    """The :class:`~precise_insert.learning.runs.RunSpec` of a seed-001 residual run.

    NAF or DDPG on Insertion-v0 with the GMR stage base (``base="gmr"``, fitted
    to ``demos``) or none (``base="none"``: the zero GMR, the learner's action
    the whole stage step, ``residual_limit`` = the GMR's step limit). The env
    starts from the env config's defaults, not a seed paper's (``seed_env``
    false); ``reward`` is the env's ("" = sparse; "hierarchical" = seed
    001's, which gives NAF's adaptive exploration its r^in, see
    :func:`~precise_insert.learning.naf_exploration.fuzzy_baseline_for`);
    ``radial_force_limit`` (N, 0 = off) ends an episode as the failure
    "radial_force" once the radial force leaves [0, limit] (seed 001 §IV-A:
    30 mN, ``termination.radial_force_limit``); ``failure_remaining_step_reward``
    also prices such a failure as the steps it cuts off at that rate (the env
    option of that name; None = seed 001's reward alone); ``residual_limit``
    ([dx, dy, dz], m; None = the GMR's step limit) bounds the residual step, seed
    001's a_m^μ of eq 29 (the paper gives no value); ``step_limit_failure`` makes reaching
    ``max_steps`` without inserting the failure "step_limit" (seed 001: k > k_max, r = −1;
    ``termination.step_limit_failure``) instead of a truncation.
    """
    from precise_insert.configs.envs import InsertionEnvConfig
    from precise_insert.learning.runs import ZERO_GMR, RunSpec

    if algorithm not in RESIDUAL_ALGORITHMS:
        raise ValueError(f"algorithm must be one of {RESIDUAL_ALGORITHMS}, got {algorithm!r}")
    if base not in BASES:
        raise ValueError(f"base must be one of {BASES}, got {base!r}")
    env: dict = {"base_policy": "gmr"}
    termination = {**({"radial_force_limit": float(radial_force_limit)}
                      if radial_force_limit else {}),
                   **({"step_limit_failure": True} if step_limit_failure else {})}
    if termination:
        env["termination"] = termination
    if failure_remaining_step_reward is not None:
        env["failure_remaining_step_reward"] = float(failure_remaining_step_reward)
    if base == "none":
        env["residual_limit"] = list(InsertionEnvConfig().gmr_step_limit)
    elif residual_limit is not None:
        env["residual_limit"] = [float(v) for v in residual_limit]
    return RunSpec(algorithm=algorithm, scenario=scenario, overrides=list(overrides), seed=seed,
                   demos=demos if base == "gmr" else "",
                   gmr_policy=ZERO_GMR if base == "none" else "",
                   max_episode_steps=max_steps, reward=reward,
                   loop={**S001_LOOP, **(loop or {})}, buffer_size=S001_MEMORY,
                   learner={**(S001_DDPG if algorithm == "ddpg" else {}), **(learner or {})},
                   env=env, seed_env=False)


def train_residual(
    *, out_dir: Path, seed: int, algorithm: str, base: str, demos: str, scenario: str,
    overrides: list[str], steps: int, max_steps: int, eval_episodes: int,
    loop: dict | None = None, learner: dict | None = None, reward: str = "",
    radial_force_limit: float = 0.0, failure_remaining_step_reward: float | None = None,
    residual_limit: list[float] | None = None, step_limit_failure: bool = False,
    train_overrides: list[str] | None = None, checkpoint_every: int = 0,
) -> dict:
    """Train NAF or DDPG on Insertion-v0 (seed 001), over the GMR policy or from scratch.

    Args:
        algorithm: "naf" (seed 001's learner) or "ddpg" (the core's DDPG with
            :data:`S001_DDPG`).
        base: "gmr" (residual on the GMR policy fitted to ``demos``) or "none"
            (the learner's action is the whole stage step).
        demos: continuous ``demos.npz`` of :func:`record_demos`.
        steps: env steps of interaction.
        loop: LoopConfig overrides; learner: config overrides.
        reward: the env's reward (see :func:`residual_spec`).
        radial_force_limit: the radial-force failure stop, N (0 = off; see
            :func:`residual_spec`).
        failure_remaining_step_reward: the learner's price of a failure per step cut
            off (see :func:`residual_spec`); ``returns`` and the reward criterion
            stay on seed 001's reward (the price taken back out of each failed
            episode's return), ``returns_trained`` are the priced ones.
        residual_limit: bound of the residual step over the GMR base, m (see
            :func:`residual_spec`; ignored with ``base="none"``).
        step_limit_failure: reaching ``max_steps`` is the failure "step_limit"
            (see :func:`residual_spec`).
        train_overrides: overrides of the training env only, after ``overrides``
            (``["fidelity=train"]``: the preset's cheaper tier); the evaluation ``eval``
            runs on ``overrides`` alone (the faithful task), and the same policy on the
            tier it trained on gives ``eval_train_tier`` (the transfer).
        checkpoint_every: env steps between checkpoints (0 = none: a cut trial starts
            over); a trial cut short resumes from its newest checkpoint
            (:func:`~precise_insert.experiments.resumable.learn_resumably`).

    The folder is a run folder as ``precise-insert train`` writes it
    (``run.json``, ``progress.csv``, ``final/``), so ``precise-insert
    evaluate DIR`` works on it.

    Returns:
        Training counters, both stability criteria (``episodes_until_stable``:
        success rate, :func:`episodes_until_stable`;
        ``episodes_until_reward_stable``: seed 001's reward variation < 1,
        :func:`episodes_until_reward_stable`), the finished episodes'
        ``returns`` and the evaluation summary ``eval``.
    """
    from dataclasses import replace

    from precise_insert.experiments.plots import finished_episodes
    from precise_insert.experiments.resumable import learn_resumably
    from precise_insert.learning.runs import build_run, write_spec

    out_dir = Path(out_dir)
    demos = str(Path(demos).resolve())  # run.json must work from any working directory
    loop = {**(loop or {}), **({"checkpoint_every": checkpoint_every} if checkpoint_every else {})}
    spec = residual_spec(algorithm, base, seed=seed, demos=demos, scenario=scenario,
                         overrides=[*overrides, *(train_overrides or [])], max_steps=max_steps,
                         loop=loop, learner=learner,
                         reward=reward, radial_force_limit=radial_force_limit,
                         failure_remaining_step_reward=failure_remaining_step_reward,
                         residual_limit=residual_limit, step_limit_failure=step_limit_failure)
    write_spec(spec, out_dir)
    run = build_run(spec)
    if checkpoint_every:
        counters = learn_resumably(run, out_dir, steps).counters
    else:
        counters = run.trainer(out_dir, overwrite=True).learn(steps)  # a cut trial starts over
    rows = finished_episodes(out_dir / "progress.csv")
    success = [int(float(r["success"])) for r in rows]
    trained = [float(r["return"]) for r in rows]
    returns = unpriced_returns(rows, max_steps, failure_remaining_step_reward)
    tier = {}
    if train_overrides:  # the transfer: the same policy on the tier it trained on
        rows_tier = _learner_episodes(run.env, run, seed=seed, episodes=eval_episodes)
        tier = {"eval_train_tier": _write_eval(out_dir, "train_tier", rows_tier)}
        run.env.close()
        faithful = build_run(replace(spec, overrides=list(overrides)), with_buffer=False)
        env = faithful.env
    else:
        env = run.env
    evals = _learner_episodes(env, run, seed=seed, episodes=eval_episodes)
    env.close()
    return {**tier, "steps": counters.steps, "episodes": counters.episodes,
            "updates": counters.updates, "episodes_until_stable": episodes_until_stable(success),
            "episodes_until_reward_stable": (episodes_until_reward_stable(returns)
                                             if np.all(np.isfinite(returns)) else None),
            "returns": returns, "returns_trained": trained,
            "eval": _write_eval(out_dir, "final", evals)}


def unpriced_returns(rows: list[dict], max_steps: int, price: float | None) -> list[float]:
    """Episode returns without the failure price (``failure_remaining_step_reward``).

    A finished episode that neither inserted nor ran to ``max_steps`` ended by a
    failure at step k and was paid ``price`` × (``max_steps`` − k) on top of the
    reward; that is taken back out. ``rows``: finished progress rows.
    """
    out = []
    for r in rows:
        ret, k = float(r["return"]), int(float(r["episode_length"]))
        failed = not int(float(r["success"])) and k < max_steps
        out.append(ret - price * (max_steps - k) if price is not None and failed else ret)
    return out
