"""Atomic checkpoint directories of the stable-baselines3 runner, RNG capture and restore.

A checkpoint is a directory ``checkpoints/step_<num_timesteps>`` (named and
found as the core's, :func:`precise_insert.learning.checkpoint.checkpoint_name`) holding

- ``model.zip``: ``model.save`` (policy, critics, optimisers, SB3 counters),
- ``replay_buffer.pkl``: ``model.save_replay_buffer`` (SAC/TD3 only),
- ``state.json``: the runner's counters, the RNG states (numpy's and
  Python's global generators and torch's CPU generator, which SB3 draws from;
  the action space's generator, used for the ``learning_starts`` random
  actions; the training env's generator) and whether the checkpoint allows an
  exact resume.

It is written by :func:`precise_insert.atomic.write_folder_atomically`
(temporary folder, fsync, rename, prune: the protocol of
:mod:`precise_insert.learning.checkpoint` too), so a crash leaves either the
complete directory or none. One process writes a run directory at a time. A
checkpoint damaged afterwards raises
:class:`~precise_insert.learning.checkpoint.CheckpointError` naming the file;
the runner then resumes from the previous one with a warning.
"""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import torch

from precise_insert.atomic import complete_folders, write_folder_atomically, write_text_atomically
from precise_insert.learning.checkpoint import (
    PREFIX,
    CheckpointError,
    checkpoint_name,
    describe_error,
)


def capture_rng(model, env_rng_state: dict) -> dict:
    """JSON-ready RNG states of this process, ``model``'s action space and the env.

    Args:
        model: the SB3 algorithm.
        env_rng_state: the env's generator states to store
            (:func:`~precise_insert.learning.sb3_env.generator_states`).
    """
    kind, keys, pos, has_gauss, cached = np.random.get_state()  # noqa: NPY002 (SB3 draws from it)
    py_version, py_state, py_gauss = random.getstate()
    return {
        "numpy": [kind, np.asarray(keys).tolist(), int(pos), int(has_gauss), float(cached)],
        "python": [py_version, list(py_state), py_gauss],
        "torch": torch.get_rng_state().tolist(),
        "action_space": model.action_space.np_random.bit_generator.state,
        "env": env_rng_state,
    }


def restore_rng(rng: dict, model, env) -> None:
    """Inverse of :func:`capture_rng` (sets the env's generators in place)."""
    from precise_insert.learning.sb3_env import set_generator_states

    kind, keys, pos, has_gauss, cached = rng["numpy"]
    np.random.set_state((kind, np.asarray(keys, dtype=np.uint32), pos, has_gauss, cached))  # noqa: NPY002
    version, state, gauss = rng["python"]
    random.setstate((version, tuple(state), gauss))
    torch.set_rng_state(torch.tensor(rng["torch"], dtype=torch.uint8))
    model.action_space.np_random.bit_generator.state = rng["action_space"]
    set_generator_states(env, rng["env"])


def save_checkpoint(*, root: Path, model, state: dict, with_replay: bool, keep: int) -> Path:
    """Write ``root/step_<model.num_timesteps>`` atomically; keep the newest ``keep``.

    Args:
        root: the run's ``checkpoints`` directory (created if missing).
        model: the SB3 algorithm.
        state: JSON-ready runner state (counters, RNG states, flags).
        with_replay: also save the replay buffer (off-policy algorithms).
        keep: number of newest checkpoints to keep (≥ 1).

    Returns:
        The checkpoint directory.
    """
    name = checkpoint_name(model.num_timesteps)

    def write(tmp: Path) -> None:
        model.save(tmp / "model.zip")
        if with_replay:
            model.save_replay_buffer(tmp / "replay_buffer.pkl")
        write_text_atomically(tmp / "state.json", json.dumps(state))

    return write_folder_atomically(root, name, write, keep=keep, prefix=PREFIX)


def list_checkpoints(root: Path) -> list[Path]:
    """Complete checkpoint directories under ``root``, oldest first."""
    return complete_folders(root, PREFIX)


def latest_checkpoint(root: Path) -> Path | None:
    """The newest complete checkpoint under ``root``, or None."""
    found = list_checkpoints(root)
    return found[-1] if found else None


def read_state(checkpoint: Path) -> dict:
    """The ``state.json`` of a checkpoint directory.

    Raises:
        CheckpointError: it is missing or not JSON (the file named).
    """
    path = checkpoint / "state.json"
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise CheckpointError(path, "missing") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise CheckpointError(path, f"not readable JSON ({describe_error(err)})") from None
