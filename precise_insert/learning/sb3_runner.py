"""SAC / TD3 / PPO from stable-baselines3 on seed 003's skill environment.

stable-baselines3 is used unchanged; this module builds the three learners
with seed 003's defaults (:mod:`precise_insert.learning.sb3_config`), runs
them for a number of env steps (skill executions on ``Skill-v0``) into an
output directory, and evaluates them.

Run directory::

    run.json                 algorithm, learner config, run settings, env, seed
    progress.csv             one row per finished training episode (progress.COLUMNS,
                             the core's vocabulary)
    evaluations.csv          one row per evaluation (every ``eval_every`` steps)
    evaluation_episodes.csv  one row per evaluation rollout
    checkpoints/step_N/      model.zip, replay_buffer.pkl (SAC/TD3), state.json
    final/                   model.zip at the end of training (what ``evaluate`` loads)

Evaluation (seed 003 §IV-B): every ``eval_every`` = 200 env steps, five
deterministic-policy rollouts on the fixed reset seeds ``eval_seed + i`` (so
every evaluation of a run sees the same five hole positions) on a second env
instance; the training env and all RNGs are untouched by it.

Checkpoints and resume. A checkpoint falls due every ``checkpoint_every``
steps and is written at the next point where (a) SB3 has finished the
update of the last step and (b) the last step ended an episode: the replay
buffer then holds every transition, the env has just been reset for the next
episode, and the env's generator is stored as it was *before* that reset, so
that the reset SB3 makes on resume draws the same start (a Drake simulation
cannot be snapshotted mid-episode, but an episode start is a pure function of
the env's generator). Resuming from such a checkpoint reproduces the
uninterrupted run bitwise on CPU (same weights, same progress rows), which
the runner checks by comparing the reset observation with the stored one
(``resume_exact`` in the result). PPO is checkpointed between rollouts
instead (SB3 neither saves nor can resume a partial rollout); if the last
step did not end an episode the episode in progress is abandoned on resume
and the run differs from an uninterrupted one from there on
(``exact_resume: false`` in ``state.json``). The last checkpoint, at the end
of training, is exact only if the run ended on an episode boundary.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from precise_insert.atomic import write_folder_atomically, write_text_atomically
from precise_insert.learning import sb3_checkpoint as ckpt
from precise_insert.learning.checkpoint import CheckpointError, describe_error, first_readable
from precise_insert.learning.progress import ProgressLog
from precise_insert.learning.sb3_config import (
    ALGORITHMS,
    check_algorithm,
    config_from_dict,
    config_to_dict,
    make_learner_config,
    sb3_class,
)
from precise_insert.learning.sb3_env import EpisodeTracker, env_spec, make_env_from_spec
from precise_insert.learning.sb3_evaluate import sb3_row, summarize
from precise_insert.learning.sb3_loop import (
    FILES,
    LOSS_KEYS,
    LossLogger,
    RunCallback,
    RunSettings,
    cut_rows,
)

__all__ = ["ALGORITHMS", "DEFAULT_ENV_ID", "RunSettings", "evaluate_run", "load_trained", "train"]

DEFAULT_ENV_ID = "precise_insert/Skill-v0"


def _build_model(algorithm: str, config, venv, seed: int):
    kwargs = config.sb3_kwargs()
    if algorithm == "sb3-td3" and config.action_noise_sigma > 0:
        from stable_baselines3.common.noise import NormalActionNoise

        n = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(n),
                                                   np.full(n, config.action_noise_sigma))
    return sb3_class(algorithm)("MlpPolicy", venv, seed=seed, verbose=0, **kwargs)


# --------------------------------------------------------------------------- API
def train(
    algorithm: str,
    *,
    out_dir: str | Path,
    total_steps: int,
    seed: int | None = None,
    learner_overrides: Sequence[str] = (),
    env_id: str | None = None,
    env_config: Any = None,
    settings: RunSettings | None = None,
    resume: bool = False,
    env_factory: Callable[[], gym.Env] | None = None,
    warn: Callable[[str], None] | None = None,
) -> dict:
    """Train an SB3 learner for ``total_steps`` env steps into ``out_dir`` (see module docstring).

    Args:
        algorithm: "sb3-sac", "sb3-td3" or "sb3-ppo".
        out_dir: run directory; must not hold a run unless ``resume``.
        total_steps: env steps (skill executions) the run ends at, counted
            from the run's start (a resumed run trains the remainder).
        seed: seeds SB3 (numpy, torch, Python, action space) and the first
            env reset; default 0.
        learner_overrides: ``learner.KEY=VALUE`` strings on seed 003's defaults.
        env_id: a ``precise_insert/…`` id or any gymnasium id; default
            :data:`DEFAULT_ENV_ID`.
        env_config: the env's config dataclass (precise_insert ids) or gymnasium
            ``make`` kwargs (other ids); stored in ``run.json``.
        settings: checkpoint/evaluation settings (defaults: :class:`RunSettings`).
        resume: continue from the newest checkpoint of ``out_dir``. Seed, env
            and learner config then come from ``run.json``; those given
            explicitly must agree with it (``total_steps`` and ``settings``
            may change).
        env_factory: builds the training env instead of ``env_id`` (tests);
            evaluations still use ``env_id``.
        warn: receives the one-line warning when the newest checkpoint is
            damaged and ``resume`` falls back to the previous one (default
            :func:`warnings.warn`).

    Returns:
        ``{"run_dir", "algorithm", "steps", "episodes", "evaluations",
        "checkpoint", "resumed_from", "resume_exact"}`` (``resume_exact``:
        None for a fresh run, else whether the resumed env reset reproduced
        the checkpoint's observation).

    Raises:
        ValueError/TypeError: bad argument (named, value quoted).
    """
    check_algorithm(algorithm)
    _check_int("total_steps", total_steps, 1)
    if seed is not None:
        _check_int("seed", seed, 0)
    settings = (settings or RunSettings()).validate()
    out = Path(out_dir)
    if resume:
        seed, config, spec, candidates = _resume_inputs(
            out, algorithm, seed, learner_overrides, env_id, env_config
        )
    else:
        seed, start = 0 if seed is None else seed, None
        config = make_learner_config(algorithm, learner_overrides)
        spec = env_spec(DEFAULT_ENV_ID if env_id is None else env_id, env_config)
        _start_run(out, algorithm, seed, config, spec, settings)
    torch.set_num_threads(settings.torch_threads)
    from stable_baselines3.common.vec_env import DummyVecEnv

    tracker = EpisodeTracker(env_factory() if env_factory else make_env_from_spec(spec))
    venv = DummyVecEnv([lambda: tracker])
    logger = LossLogger(LOSS_KEYS[algorithm])
    if not resume:
        model = _build_model(algorithm, config, venv, seed)
        counters = {"episodes": 0, "evaluations": 0, "next_eval": settings.eval_every,
                    "next_checkpoint": settings.checkpoint_every, **{f"rows_{n}": 0 for n in FILES}}
    else:  # the newest checkpoint that loads (a damaged one is named in a warning)
        start, (model, state) = first_readable(
            candidates, lambda c: _load_model(algorithm, config, c, venv, tracker, seed), warn=warn)
        counters = state["counters"]
        for name in ("evaluations", "evaluation_episodes"):
            cut_rows(out / FILES[name], counters[f"rows_{name}"])
    model.set_logger(logger)
    progress = ProgressLog(out, keep_rows=None if start is None else counters["rows_progress"])
    run = RunCallback(algorithm=algorithm, out=out, settings=settings, env_spec=spec,
                      tracker=tracker, logger=logger, counters=counters, progress=progress)
    if start is not None:
        run.restore(state)
    remaining = total_steps - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(remaining, callback=run, reset_num_timesteps=start is None)
    finally:
        progress.close()
    # final/: the trained policy (no replay), as the core's runs end (checkpoint.save_checkpoint)
    write_folder_atomically(out, "final", lambda tmp: model.save(tmp / "model.zip"))
    return {"run_dir": str(out), "algorithm": algorithm, "steps": int(model.num_timesteps),
            "episodes": counters["episodes"], "evaluations": counters["evaluations"],
            "checkpoint": str(run.last_checkpoint or start),
            "resumed_from": None if start is None else str(start),
            "resume_exact": run.resume_exact}


def _resume_inputs(out: Path, algorithm, seed, overrides, env_id, env_config):
    """Seed, learner config, env spec and checkpoint of a run to resume (checked)."""
    stored = _read_run(out)
    if stored["algorithm"] != algorithm:
        raise ValueError(
            f"resume: algorithm {algorithm!r} contradicts the run's {stored['algorithm']!r}"
        )
    if seed is not None and seed != stored["seed"]:
        raise ValueError(f"resume: seed {seed!r} contradicts the run's {stored['seed']!r}")
    config = config_from_dict(algorithm, stored["learner"])
    if overrides and make_learner_config(algorithm, overrides) != config:
        raise ValueError(
            f"resume: learner overrides {list(overrides)!r} contradict the run's "
            f"learner config {stored['learner']!r}"
        )
    if env_id is not None or env_config is not None:
        spec = env_spec(DEFAULT_ENV_ID if env_id is None else env_id, env_config)
        if spec != stored["env"]:
            raise ValueError(f"resume: env {spec!r} contradicts the run's {stored['env']!r}")
    candidates = ckpt.list_checkpoints(out / "checkpoints")[::-1]
    if not candidates:
        raise ValueError(f"out_dir {str(out)!r} holds no complete checkpoint to resume from")
    return stored["seed"], config, stored["env"], candidates


def _start_run(out: Path, algorithm, seed, config, spec, settings) -> None:
    import stable_baselines3

    if (out / "run.json").exists():
        raise ValueError(f"out_dir {str(out)!r} already holds a run; pass resume=True or "
                         "choose another directory")
    out.mkdir(parents=True, exist_ok=True)
    run = {"algorithm": algorithm, "seed": seed, "env": spec, "learner": config_to_dict(config),
           "settings": dataclasses.asdict(settings), "sb3_version": stable_baselines3.__version__}
    write_text_atomically(out / "run.json", json.dumps(run, indent=2))


def _load_model(algorithm, config, start: Path, venv, tracker, seed: int):
    """Load a checkpoint without SB3 re-seeding anything, then restore every RNG.

    Every file is read before any RNG is restored.

    Raises:
        CheckpointError: a file of the checkpoint is missing or damaged (named).
    """
    state = ckpt.read_state(start)
    model = _load_sb3_model(algorithm, config, start, venv)
    model.seed = seed
    if algorithm != "sb3-ppo":
        path = start / "replay_buffer.pkl"
        try:
            model.load_replay_buffer(path)
        except Exception as err:  # EOFError, UnpicklingError, …
            problem = f"load_replay_buffer failed ({describe_error(err)})"
            raise CheckpointError(path, problem) from None
    try:
        ckpt.restore_rng(state["rng"], model, tracker)
    except (KeyError, TypeError, ValueError) as err:
        problem = f"bad RNG state ({describe_error(err)})"
        raise CheckpointError(start / "state.json", problem) from None
    return model, state


def _load_sb3_model(algorithm, config, start: Path, venv=None):
    """``cls.load`` of a checkpoint's model.zip (seed None: no re-seeding of globals)."""
    path = start / "model.zip"
    if not path.is_file():
        raise CheckpointError(path, "missing")
    try:
        return sb3_class(algorithm).load(
            path, env=venv, device=config.device, custom_objects={"seed": None}
        )
    except Exception as err:  # BadZipFile, RuntimeError, EOFError, …
        raise CheckpointError(path, f"SB3 load failed ({describe_error(err)})") from None


def load_trained(run_dir: str | Path):
    """The trained policy of a run (``final/``, else the newest checkpoint) and its env
    (:class:`~.runs.Trained`).

    The seeds are the run's evaluation seeds, ``eval_seed + i`` of its
    :class:`RunSettings` (what every evaluation during training used).

    Raises:
        ValueError: no run or checkpoint in ``run_dir``.
        CheckpointError: a damaged ``model.zip`` (named).
    """
    from precise_insert.learning.rollout import SB3Policy
    from precise_insert.learning.runs import Trained

    run = _read_run(Path(run_dir))
    algorithm = check_algorithm(run["algorithm"])
    config = config_from_dict(algorithm, run["learner"])
    final = Path(run_dir) / "final"
    start = final if final.is_dir() else ckpt.latest_checkpoint(Path(run_dir) / "checkpoints")
    if start is None:
        raise ValueError(f"run_dir {str(run_dir)!r} holds no weights (no final/ and no "
                         "complete checkpoint)")
    model = _load_sb3_model(algorithm, config, start)  # names a damaged model.zip
    first = int(run.get("settings", {}).get("eval_seed", RunSettings().eval_seed))
    env_spec_ = run["env"]
    scenario = (env_spec_.get("config") or {}).get("scenario", "")
    return Trained(make_env_from_spec(env_spec_), SB3Policy(model),
                   lambda n: [first + i for i in range(n)], None,
                   {"algorithm": algorithm, "env_id": env_spec_["id"], "scenario": scenario,
                    "weights": str(start), "step": int(model.num_timesteps)})


def evaluate_run(
    run_dir: str | Path, episodes: int, seed: int, reset_options: Sequence[dict] | None = None,
    progress: Callable | None = None,
) -> dict:
    """Roll out a run's trained policy (:func:`load_trained`; deterministic actions).

    Args:
        run_dir: a directory written by :func:`train`.
        episodes: rollouts, reset seeds ``seed, seed + 1, …``.
        seed: first reset seed (≥ 0).
        reset_options: one reset-options dict per episode (Skill-v0:
            ``{"hole_offset": (dx, dy)}``), or None.
        progress: wraps the episode indices, e.g. a tqdm bar (None = plain).

    Returns:
        ``{"run_dir", "algorithm", "checkpoint", "step", "episodes",
        "success_rate", "mean_return", "mean_skills_used" (mean length of the
        successful episodes, NaN if none), "mean_episode_length",
        "success_by_radius" ({bucket: {episodes, successes, success_rate}}),
        "table" (one dict per episode, :func:`~.sb3_evaluate.rollout`'s row)}``.

    Raises:
        ValueError: bad ``episodes``/``seed``, or no run or checkpoint in ``run_dir``.
    """
    from precise_insert.learning.rollout import evaluate

    _check_int("episodes", episodes, 1)
    _check_int("seed", seed, 0)
    trained = load_trained(run_dir)
    result = evaluate(trained.env, trained.policy, seeds=[seed + i for i in range(episodes)],
                      options=reset_options, progress=progress)
    trained.env.close()
    rows = [sb3_row(r) for r in result["episodes"]]
    return {"run_dir": str(run_dir), "algorithm": trained.info["algorithm"],
            "checkpoint": trained.info["weights"], "step": trained.info["step"],
            **summarize(rows), "table": rows}


# ----------------------------------------------------------------------- helpers
def _check_int(name: str, value, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{name} must be an integer ≥ {low}, got {value!r}")


def _read_run(out: Path) -> dict:
    path = out / "run.json"
    if not path.is_file():
        raise ValueError(f"run_dir {str(out)!r} holds no run.json (not a run directory)")
    return json.loads(path.read_text())
