"""Ray Tune backend of :func:`precise_insert.experiments.sweep.run_sweep`.

Imported only when ``backend="ray"``: ray is an optional extra
(``pip install -e ".[distributed]"``).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

from precise_insert.experiments.sweep import Trial, run_trial


def _trainable(config: dict[str, Any]) -> None:
    from ray import tune

    _init_threads()
    cfg = config["cfg"]
    tune.report(run_trial(Trial(**cfg["trial"]), cfg["out_dir"]))


def _init_threads() -> None:
    try:
        import torch
    except ImportError:
        return
    torch.set_num_threads(1)


def run_with_ray(
    trials: list[Trial], *, out_dir: Path, workers: int, address: str
) -> list[dict[str, Any]]:
    """Run the trials as one Ray Tune grid; resume it if its folder exists."""
    try:
        import ray
        from ray import tune
    except ImportError:
        raise ValueError('backend "ray" needs ray: pip install -e ".[distributed]"') from None
    started_here = not ray.is_initialized()
    if started_here:
        if address == "local":
            # Local workers import trial functions from the driver's own path.
            path = os.pathsep.join(p for p in sys.path if p)
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                log_to_driver=False,
                runtime_env={"env_vars": {"PYTHONPATH": path}},
            )
        else:
            ray.init(address=address, include_dashboard=False, log_to_driver=False)
    try:
        trainable = tune.with_resources(_trainable, {"cpu": 1})
        storage, name = str(out_dir / "ray"), "sweep"
        configs = [
            {
                "trial": {"name": t.name, "fn": t.fn, "seed": t.seed, "params": t.params},
                "out_dir": str(out_dir),
            }
            for t in trials
        ]
        path = Path(storage) / name
        if path.exists() and tune.Tuner.can_restore(str(path)):
            tuner = tune.Tuner.restore(
                str(path), trainable, resume_unfinished=True, resume_errored=True
            )
        else:
            tuner = tune.Tuner(
                trainable,
                param_space={"cfg": tune.grid_search(configs)},
                tune_config=tune.TuneConfig(max_concurrent_trials=workers),
                run_config=tune.RunConfig(storage_path=storage, name=name, verbose=0),
            )
        grid = tuner.fit()
        errors = [r.error for r in grid if r.error is not None]
        if errors:
            raise RuntimeError(f"{len(errors)} Ray trial(s) failed; first: {errors[0]}")
    finally:
        if started_here:
            ray.shutdown()
    # Results are read back from the trials' folders: one source of truth for both backends.
    return [run_trial(t, out_dir) for t in trials]
