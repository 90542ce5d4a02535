"""Seed 002 §4.2.2, robustness: a stored trained policy evaluated, without training, on a variant.

The paper evaluates "the policy with the highest success rate in the insertion
setup" on the object wrapped in 5 mm-thick foam (85/100 inserted, 69 steps per
episode against 45 on the original object). :func:`robustness_trial` loads a
stored run folder (``run.json`` + ``final/``), adds scenario overrides on top
of the run's own (e.g. :data:`precise_insert.experiments.s002.FOAM`) and
evaluates the loaded weights on the run's own evaluation seeds
(``eval_seed(run seed, j)``, the seeds of the s002 learner trial that made the
run), through the trainer's evaluation (the one rollout). Nothing is trained
and nothing is written into the run folder.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from precise_insert.atomic import write_text_atomically
from precise_insert.experiments.report import cpu_model, end_reason_counts, success_interval


def _weights(run_dir: Path) -> Path:
    """``run_dir/final`` (the trained weights), or a ValueError naming ``run_dir``."""
    if not (run_dir / "run.json").is_file():
        raise ValueError(f"run_dir {str(run_dir)!r} holds no training run (no run.json)")
    folder = run_dir / "final"
    if not folder.is_dir():
        raise ValueError(f"run_dir {str(run_dir)!r} holds no trained weights (no final/)")
    return folder


def load_run(*, run_dir: Path, overrides: list[str] | tuple[str, ...] = ()):
    """The run of ``run_dir`` rebuilt with ``overrides`` after its own, its ``final/`` loaded.

    Args:
        run_dir: a stored run folder (``run.json`` + ``final/``).
        overrides: ``dotted.key=value`` scenario overrides applied after the
            run's own (later ones win).

    Returns:
        ``(run, state)``: the :class:`~precise_insert.learning.runs.Run`
        (no replay buffer) and the checkpoint's ``state.json``.

    Raises:
        ValueError: ``run_dir`` holds no run.json or no final/ (named), or an
            override is bad.
    """
    from precise_insert.learning.checkpoint import load_learner
    from precise_insert.learning.runs import build_run, read_spec

    run_dir = Path(run_dir)
    folder = _weights(run_dir)
    if isinstance(overrides, str):
        raise TypeError(f"overrides must be a list of 'key=value' strings, got {overrides!r}")
    spec = read_spec(run_dir)
    spec = dataclasses.replace(spec, overrides=[*spec.overrides, *overrides])
    run = build_run(spec, with_buffer=False)
    state = load_learner(run.learner, folder)
    return run, state


def robustness_trial(*, out_dir: Path, seed: int, run_dir: Path,
                     overrides: list[str] | tuple[str, ...], episodes: int) -> dict:
    """Evaluate the stored policy of ``run_dir`` without training on ``overrides``.

    Args:
        out_dir: where ``eval_episodes.json`` goes (one row per episode: reset
            seed, return, steps, success, forces in N, end reason).
        seed: the trial's seed; must be the run's seed (``run.json``), whose
            evaluation seeds ``eval_seed(seed, j)`` the episodes use, so that
            the rows pair with the run's own stored evaluation.
        run_dir: a stored run folder (``run.json`` + ``final/``).
        overrides: scenario overrides after the run's own ([] = the run's task
            with today's code).
        episodes: evaluation episodes (>= 1).

    Returns:
        success_rate, successes, episodes, Wilson 95 % interval (percent),
        mean steps of all episodes and of the successes (None without one),
        end reasons, the overrides, the weights folder, CPU and torch.

    Raises:
        ValueError: a bad ``run_dir`` (named), a ``seed`` that is not the run's,
            or a bad ``episodes``.
    """
    import numpy as np
    import torch

    run, state = load_run(run_dir=Path(run_dir), overrides=overrides)
    try:
        if seed != run.spec.seed:
            raise ValueError(f"seed must be the run's seed {run.spec.seed} (run.json of "
                             f"{str(run_dir)!r}), got {seed!r}")
        result = run.trainer(None).evaluate(episodes)
    finally:
        run.env.close()
    rows = result["episodes"]
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    write_text_atomically(Path(out_dir) / "eval_episodes.json", json.dumps(rows, indent=1))
    wins = int(sum(bool(e["success"]) for e in rows))
    steps = [float(e["steps"]) for e in rows if e["success"]]
    return {"success_rate": result["success_rate"], "successes": wins, "episodes": len(rows),
            "wilson95": list(success_interval(wins, len(rows))),
            "mean_steps": result["mean_steps"],
            "mean_success_steps": float(np.mean(steps)) if steps else None,
            "end_reasons": end_reason_counts(rows), "overrides": list(overrides),
            "run_dir": str(run_dir),
            "weights_step": state.get("trainer", {}).get("counters", {}).get("steps"),
            "cpu": cpu_model(), "torch": torch.__version__,
            "torch_threads": torch.get_num_threads()}
