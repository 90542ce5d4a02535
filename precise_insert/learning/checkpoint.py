"""Atomic checkpoint directories: networks, optimisers, replay + priorities, RNG states, counters.

Layout under a run folder ``OUT``::

    OUT/checkpoints/step_000001200/   one complete checkpoint
        learner.pt    state_dicts of every module and optimiser of the learner,
                      torch's global RNG state
        replay.npz    the replay arrays (used slots), counters and priorities
        state.json    algorithm name and config, observation/action shapes, loop
                      counters, numpy generator states (actions, replay, env),
                      progress.csv row count, the learner's extra state
    OUT/checkpoints/latest            name of the newest complete checkpoint
    OUT/final/                        the same files at the end of ``learn``
                                      (no replay; for ``evaluate``)

A checkpoint is written into a temporary folder, its files fsynced, and the
folder renamed into place; ``latest`` is then replaced atomically and older
checkpoints removed. A process killed at any moment leaves ``latest`` naming
a complete checkpoint (or no ``latest`` at all before the first one).
"""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import torch

from precise_insert.atomic import write_atomically, write_text_atomically

__all__ = ["latest_checkpoint", "load_checkpoint", "load_learner", "read_state", "save_checkpoint"]


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_files(trainer, folder: Path, include_replay: bool) -> None:
    learner = trainer.learner
    tensors = {name: m.state_dict() for name, m in learner.modules().items()}
    tensors["__torch_rng__"] = torch.get_rng_state()
    write_atomically(folder / "learner.pt", lambda f: torch.save(tensors, f))
    if include_replay:
        arrays = trainer.buffer.state_dict()
        write_atomically(folder / "replay.npz", lambda f: np.savez(f, **arrays))
    state = {
        "algorithm": learner.name,
        "learner_config": learner.config(),
        "learner_extra": learner.extra_state(),
        "obs_shape": list(trainer.buffer.obs_shape),
        "action_shape": list(trainer.buffer.action_shape),
        "trainer": trainer.state(),
    }
    write_text_atomically(folder / "state.json", json.dumps(state, indent=1, default=_json))


def _json(value: Any):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot store {type(value).__name__} in state.json")


def save_checkpoint(trainer, out_dir: str | Path, *, final: bool = False) -> Path:
    """Write the trainer's complete state (see the module docstring); returns its folder.

    Args:
        trainer: an :class:`~precise_insert.learning.core.OffPolicyTrainer`.
        out_dir: run folder (exists).
        final: write ``OUT/final`` (no replay) instead of a resumable checkpoint.
    """
    out = Path(out_dir)
    root = out if final else out / "checkpoints"
    root.mkdir(parents=True, exist_ok=True)
    name = "final" if final else f"step_{trainer.counters.steps:09d}"
    for stale in [*root.glob(".tmp-*"), *root.glob(".old-*")]:  # left by a killed writer
        shutil.rmtree(stale, ignore_errors=True)
    tmp = root / f".tmp-{name}-{os.getpid()}"
    tmp.mkdir()
    _write_files(trainer, tmp, include_replay=not final)
    _fsync_dir(tmp)
    target = root / name
    if target.exists():  # same step written again (e.g. resume at a checkpoint): replace it
        trash = root / f".old-{name}-{os.getpid()}"
        os.replace(target, trash)
        os.replace(tmp, target)
        shutil.rmtree(trash)
    else:
        os.replace(tmp, target)
    _fsync_dir(root)
    if not final:
        write_text_atomically(root / "latest", name + "\n")
        for old in root.glob("step_*"):
            if old.name != name and old.is_dir():
                shutil.rmtree(old)
    return target


def latest_checkpoint(out_dir: str | Path) -> Path | None:
    """Folder of the newest complete checkpoint of a run, None when there is none."""
    latest = Path(out_dir) / "checkpoints" / "latest"
    if not latest.exists():
        return None
    folder = latest.parent / latest.read_text().strip()
    return folder if folder.is_dir() else None


def read_state(folder: str | Path) -> dict[str, Any]:
    """The parsed ``state.json`` of a checkpoint folder."""
    path = Path(folder) / "state.json"
    if not path.exists():
        raise ValueError(f"{str(folder)!r} is not a checkpoint (no state.json)")
    return json.loads(path.read_text())


def _check_compatible(state: dict, learner, buffer) -> None:
    if state["algorithm"] != learner.name:
        raise ValueError(
            f"checkpoint is of algorithm {state['algorithm']!r}, not {learner.name!r}"
        )
    if buffer is not None and tuple(state["obs_shape"]) != tuple(buffer.obs_shape):
        raise ValueError(
            f"checkpoint observation size {tuple(state['obs_shape'])} differs from the "
            f"env's {tuple(buffer.obs_shape)}"
        )


def load_learner(learner, folder: str | Path, *, restore_rng: bool = False) -> dict[str, Any]:
    """Load a checkpoint's module and optimiser states into ``learner``; returns state.json."""
    folder = Path(folder)
    state = read_state(folder)
    _check_compatible(state, learner, None)
    with open(folder / "learner.pt", "rb") as f:
        tensors = torch.load(io.BytesIO(f.read()), weights_only=False)
    for name, module in learner.modules().items():
        if name not in tensors:
            raise ValueError(f"checkpoint {str(folder)!r} has no state for {name!r}")
        module.load_state_dict(tensors[name])
    learner.load_extra_state(state["learner_extra"])
    if restore_rng:
        torch.set_rng_state(tensors["__torch_rng__"])
    return state


def load_checkpoint(trainer, out_dir: str | Path) -> int:
    """Restore the newest checkpoint of ``out_dir`` into ``trainer``.

    Returns:
        The number of progress.csv rows the checkpoint had (pass it to ``learn``).

    Raises:
        ValueError: no checkpoint, or one of another algorithm or observation size.
    """
    folder = latest_checkpoint(out_dir)
    if folder is None:
        raise ValueError(f"no checkpoint to resume in {str(out_dir)!r}")
    state = read_state(folder)
    _check_compatible(state, trainer.learner, trainer.buffer)
    load_learner(trainer.learner, folder, restore_rng=True)
    with np.load(folder / "replay.npz") as arrays:
        trainer.buffer.load_state_dict(dict(arrays))
    trainer.load_state(state["trainer"])
    return int(state["trainer"]["progress_rows"])
