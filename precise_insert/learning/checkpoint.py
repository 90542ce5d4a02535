"""Atomic checkpoint directories: networks, optimisers, replay + priorities, RNG states, counters.

Layout under a run folder ``OUT``::

    OUT/checkpoints/step_000001200/   one complete checkpoint (the two newest are kept)
        learner.pt    state_dicts of every module and optimiser of the learner,
                      torch's global RNG state
        replay.npz    the replay arrays (used slots), counters and priorities
        state.json    algorithm name and config, observation/action shapes, loop
                      counters, numpy generator states (actions, replay, env),
                      progress.csv row count, the learner's extra state
    OUT/checkpoints/latest            name of the newest checkpoint written
    OUT/final/                        the same files at the end of ``learn``
                                      (no replay; for ``evaluate``)

Each folder is written by :func:`precise_insert.atomic.write_folder_atomically`
(temporary folder, fsync, rename, prune), the protocol the SB3 checkpoints use
too. A process killed at any moment leaves complete checkpoint folders only.
The newest is found by listing ``step_*`` folders (``latest`` is kept for
readers that wait on it). A checkpoint damaged afterwards (a truncated
``learner.pt``, half a ``state.json``) raises :class:`CheckpointError` naming
the file and what is wrong with it; :func:`load_checkpoint` then falls back to
the previous checkpoint with a warning.
"""

from __future__ import annotations

import io
import json
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from precise_insert.atomic import (
    complete_folders,
    write_atomically,
    write_folder_atomically,
    write_npz_atomically,
    write_text_atomically,
)

__all__ = [
    "KEEP_CHECKPOINTS",
    "CheckpointError",
    "checkpoint_name",
    "checkpoints",
    "describe_error",
    "first_readable",
    "latest_checkpoint",
    "load_checkpoint",
    "load_learner",
    "read_state",
    "save_checkpoint",
]

KEEP_CHECKPOINTS = 2
"""Newest resumable checkpoints kept on disk: one to resume, one to fall back to."""

PREFIX = "step_"
"""Name prefix of a resumable checkpoint folder, ``step_<env steps>`` (every learner)."""
_STATE_KEYS = ("algorithm", "learner_config", "learner_extra", "obs_shape", "action_shape",
               "trainer")


class CheckpointError(ValueError):
    """A checkpoint file that is missing or cannot be read.

    Attributes:
        path: the damaged file.
        problem: what is wrong with it (one line).
    """

    def __init__(self, path: str | Path, problem: str):
        self.path, self.problem = Path(path), problem
        super().__init__(f"damaged checkpoint file {str(path)!r}: {problem}")


def describe_error(err: BaseException) -> str:
    """``'TypeName: first line of the message'`` of an exception (for one-line errors)."""
    text = str(err).strip().splitlines()
    return f"{type(err).__name__}: {text[0] if text else ''}".rstrip(": ")


def checkpoint_name(steps: int) -> str:
    """The folder name of the checkpoint at ``steps`` env steps (every learner's)."""
    return f"{PREFIX}{int(steps):09d}"


def _write_files(trainer, folder: Path, include_replay: bool) -> None:
    learner = trainer.learner
    tensors = {name: m.state_dict() for name, m in learner.modules().items()}
    tensors["__torch_rng__"] = torch.get_rng_state()
    write_atomically(folder / "learner.pt", lambda f: torch.save(tensors, f))
    if include_replay:
        write_npz_atomically(folder / "replay.npz", trainer.buffer.state_dict())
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
    if final:
        return write_folder_atomically(
            out, "final", lambda tmp: _write_files(trainer, tmp, include_replay=False)
        )
    root = out / "checkpoints"
    name = checkpoint_name(trainer.counters.steps)
    folder = write_folder_atomically(
        root, name, lambda tmp: _write_files(trainer, tmp, include_replay=True),
        keep=KEEP_CHECKPOINTS, prefix=PREFIX,
    )
    write_text_atomically(root / "latest", name + "\n")
    return folder


def checkpoints(out_dir: str | Path) -> list[Path]:
    """The resumable checkpoint folders of a run, newest first ([] when none)."""
    return complete_folders(Path(out_dir) / "checkpoints", PREFIX)[::-1]


def latest_checkpoint(out_dir: str | Path) -> Path | None:
    """Folder of the newest complete checkpoint of a run, None when there is none."""
    found = checkpoints(out_dir)
    return found[0] if found else None


def read_state(folder: str | Path) -> dict[str, Any]:
    """The parsed ``state.json`` of a checkpoint folder.

    Raises:
        ValueError: ``folder`` holds no ``state.json``.
        CheckpointError: ``state.json`` is not JSON or lacks a key.
    """
    path = Path(folder) / "state.json"
    if not path.exists():
        raise ValueError(f"{str(folder)!r} is not a checkpoint (no state.json)")
    try:
        state = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(path, f"not readable JSON ({describe_error(err)})") from None
    if not isinstance(state, dict):
        raise CheckpointError(path, f"holds {type(state).__name__}, not an object")
    missing = [k for k in _STATE_KEYS if k not in state]
    if missing:
        raise CheckpointError(path, f"has no {', '.join(map(repr, missing))}")
    return state


def _read_tensors(folder: Path, module_names) -> dict[str, Any]:
    path = folder / "learner.pt"
    try:
        with open(path, "rb") as f:
            tensors = torch.load(io.BytesIO(f.read()), weights_only=False)
    except FileNotFoundError:
        raise CheckpointError(path, "missing") from None
    except Exception as err:  # torch raises RuntimeError, EOFError, UnpicklingError, …
        raise CheckpointError(path, f"torch.load failed ({describe_error(err)})") from None
    if not isinstance(tensors, dict):
        raise CheckpointError(path, f"holds {type(tensors).__name__}, not a dict of states")
    for name in [*module_names, "__torch_rng__"]:
        if name not in tensors:
            raise CheckpointError(path, f"has no state for {name!r}")
    return tensors


def _read_replay(folder: Path) -> dict[str, np.ndarray]:
    path = folder / "replay.npz"
    try:
        with np.load(path) as arrays:
            return dict(arrays)
    except FileNotFoundError:
        raise CheckpointError(path, "missing") from None
    except Exception as err:  # BadZipFile, EOFError, ValueError, …
        raise CheckpointError(path, f"numpy.load failed ({describe_error(err)})") from None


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


def _apply_learner(learner, state: dict, tensors: dict, restore_rng: bool) -> None:
    for name, module in learner.modules().items():
        module.load_state_dict(tensors[name])
    learner.load_extra_state(state["learner_extra"])
    if restore_rng:
        torch.set_rng_state(tensors["__torch_rng__"])


def load_learner(learner, folder: str | Path, *, restore_rng: bool = False) -> dict[str, Any]:
    """Load a checkpoint's module and optimiser states into ``learner``; returns state.json.

    Every file is read and checked before anything is loaded into ``learner``.

    Raises:
        CheckpointError: a file of the checkpoint is missing or damaged (named).
        ValueError: a checkpoint of another algorithm.
    """
    folder = Path(folder)
    state = read_state(folder)
    _check_compatible(state, learner, None)
    tensors = _read_tensors(folder, learner.modules())
    _apply_learner(learner, state, tensors, restore_rng)
    return state


def first_readable(candidates, load: Callable[[Path], Any], *,
                   warn: Callable[[str], None] | None = None, fallback: bool = True):
    """``(folder, load(folder))`` of the first of ``candidates`` (newest first) that loads.

    The one fallback rule of both checkpoint paths: a :class:`CheckpointError`
    passes over to the next candidate, and when one loads after a damaged one
    ``warn`` gets one line naming every damaged file and the folder used
    (default :func:`warnings.warn`).

    Raises:
        CheckpointError: every candidate is damaged (the newest one's file
            named first), or the first one with ``fallback=False``.
    """
    damaged: list[CheckpointError] = []
    for folder in candidates:
        try:
            loaded = load(folder)
        except CheckpointError as err:
            if not fallback:
                raise
            damaged.append(err)
            continue
        if damaged:
            message = (
                "; ".join(str(e) for e in damaged)
                + f"; resuming from the previous checkpoint {str(folder)!r}"
            )
            (warn or (lambda m: warnings.warn(m, stacklevel=4)))(message)
        return folder, loaded
    if len(damaged) == 1:
        raise damaged[0]
    raise CheckpointError(
        damaged[0].path,
        damaged[0].problem + "; no earlier checkpoint is readable either ("
        + "; ".join(str(e) for e in damaged[1:]) + ")",
    )


def load_checkpoint(
    trainer, out_dir: str | Path, *, fallback: bool = True,
    warn: Callable[[str], None] | None = None,
) -> int:
    """Restore the newest readable checkpoint of ``out_dir`` into ``trainer``.

    Every file of a checkpoint is read and checked before any state is
    restored, so a damaged checkpoint leaves ``trainer`` untouched.

    Args:
        trainer: an :class:`~precise_insert.learning.core.OffPolicyTrainer`.
        out_dir: run folder.
        fallback: on a damaged newest checkpoint, use the previous one (with a
            warning, :func:`first_readable`); False raises on the first damaged one.
        warn: receives the one-line warning (default :func:`warnings.warn`).

    Returns:
        The number of progress.csv rows the checkpoint had (pass it to ``learn``).

    Raises:
        ValueError: no checkpoint, or one of another algorithm or observation size.
        CheckpointError: every checkpoint is damaged (the newest one's file named).
    """
    found = checkpoints(out_dir)
    if not found:
        raise ValueError(f"no checkpoint to resume in {str(out_dir)!r}")

    def read(folder: Path):
        state = read_state(folder)
        _check_compatible(state, trainer.learner, trainer.buffer)
        return state, _read_tensors(folder, trainer.learner.modules()), _read_replay(folder)

    _, (state, tensors, arrays) = first_readable(found, read, warn=warn, fallback=fallback)
    _apply_learner(trainer.learner, state, tensors, restore_rng=True)
    trainer.buffer.load_state_dict(arrays)
    trainer.load_state(state["trainer"])
    return int(state["trainer"]["progress_rows"])
