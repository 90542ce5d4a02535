"""The demonstrations container and its ``.npz`` file format (no pickles).

:func:`save_demonstrations` writes atomically; :func:`load_demonstrations`
validates every field and raises ValueError naming the file and the field.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from precise_insert.atomic import write_npz_atomically

__all__ = [
    "ALL_FIELDS",
    "EPISODE_FIELDS",
    "TRANSITION_FIELDS",
    "FORMAT_VERSION",
    "Demonstrations",
    "load_demonstrations",
    "save_demonstrations",
    "validated",
]

FORMAT_VERSION = 1
TRANSITION_FIELDS = (
    "observations",
    "actions",
    "rewards",
    "next_observations",
    "terminated",
    "truncated",
    "episode_index",
    "forces",
    "next_forces",
    "stage_steps",
)
EPISODE_FIELDS = ("episode_seeds", "episode_lengths", "episode_success", "episode_end_reason")
_META_STR = (
    "env_id",
    "scenario",
    "package_version",
    "action_kind",
    "demonstrator",
    "demonstrator_params",
    "env_config",
)
_META_LIST = ("scenario_overrides", "observation_names", "action_names")
_META_INT = ("format_version", "seed")
ALL_FIELDS = TRANSITION_FIELDS + EPISODE_FIELDS + _META_STR + _META_LIST + _META_INT


@dataclass(frozen=True)
class Demonstrations:
    """Recorded demonstrations: N transitions over E episodes, plus metadata.

    Attributes:
        observations: s, (N, D) float32, as the env returned it.
        actions: a as the env took it: (N, A) float32 in [−1, 1] (InsertionEnv,
            units of the residual limit) or (N,) int64 (discrete index).
        rewards: r, (N,) float64.
        next_observations: s', (N, D) float32.
        terminated: (N,) bool.
        truncated: (N,) bool (bootstrap on these).
        episode_index: (N,) int64, episode of each transition, 0..E−1 in order.
        forces: contact force on the part at s, [f_x, f_y, f_z] in W, (N, 3), N.
        next_forces: the same at s', (N, 3), N.
        stage_steps: stage target step [d_x, d_y, d_z] the action commanded
            (base + residual; for the discrete env with its K), (N, 3), m.
        episode_seeds: seed of each episode's ``reset``, (E,) int64.
        episode_lengths: transitions per episode, (E,) int64, summing to N.
        episode_success: (E,) bool, the last step's ``is_success``.
        episode_end_reason: termination or truncation reason, (E,) str.
        meta: the rest, by field name: env_id, scenario, package_version,
            action_kind ("continuous" | "discrete"), demonstrator,
            demonstrator_params and env_config (JSON), scenario_overrides,
            observation_names (D), action_names (A, or 1 for an index),
            format_version, seed (of episode 0).
    """

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_observations: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    episode_index: np.ndarray
    forces: np.ndarray
    next_forces: np.ndarray
    stage_steps: np.ndarray
    episode_seeds: np.ndarray
    episode_lengths: np.ndarray
    episode_success: np.ndarray
    episode_end_reason: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def num_transitions(self) -> int:
        """N."""
        return int(self.rewards.shape[0])

    @property
    def num_episodes(self) -> int:
        """E."""
        return int(self.episode_lengths.shape[0])

    def radial_force_max(self) -> np.ndarray:
        """Largest radial force √(f_x² + f_y²) per episode over s and s', (E,), N."""
        f_r = np.maximum(
            np.hypot(self.forces[:, 0], self.forces[:, 1]),
            np.hypot(self.next_forces[:, 0], self.next_forces[:, 1]),
        )
        out = np.zeros(self.num_episodes)
        np.maximum.at(out, self.episode_index, f_r)
        return out

    def gmr_data(self) -> tuple[np.ndarray, np.ndarray]:
        """Seed 001's GMM/GMR samples: (states (N, 3) forces in N, actions (N, 3) steps in m)."""
        return self.forces.copy(), self.stage_steps.copy()

    def summary(self) -> dict[str, Any]:
        """Episodes, successes, mean steps, max radial force (N), transitions."""
        success = self.episode_success
        return {
            "env_id": self.meta["env_id"],
            "scenario": self.meta["scenario"],
            "seed": int(self.meta["seed"]),
            "episodes": self.num_episodes,
            "successes": int(success.sum()),
            "success_rate": float(success.mean()) if self.num_episodes else 0.0,
            "mean_steps": float(self.episode_lengths.mean()),
            "mean_steps_successful": (
                float(self.episode_lengths[success].mean()) if success.any() else None
            ),
            "max_radial_force_N": float(self.radial_force_max().max()),
            "transitions": self.num_transitions,
            "end_reasons": [str(r) for r in self.episode_end_reason],
        }

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Every field as a numpy array, by its name in the file."""
        out = {name: getattr(self, name) for name in TRANSITION_FIELDS + EPISODE_FIELDS}
        for name in _META_STR:
            out[name] = np.array(str(self.meta[name]))
        for name in _META_LIST:
            out[name] = np.array([str(v) for v in self.meta[name]], dtype=str)
        for name in _META_INT:
            out[name] = np.array(int(self.meta[name]), dtype=np.int64)
        return out


def _fail(source: str, name: str, message: str) -> ValueError:
    return ValueError(f"{source}: field {name!r} {message}")


def _check(arrays: dict, source: str, name: str, kind: str, shape: tuple) -> np.ndarray:
    """One array: dtype kind ('f32', 'f64', 'i', 'b', 'U') and shape (None = any)."""
    value = np.asarray(arrays[name])
    dtype_ok = {
        "f32": value.dtype == np.float32,
        "f64": value.dtype == np.float64,
        "i": np.issubdtype(value.dtype, np.integer),
        "b": value.dtype == np.bool_,
        "U": value.dtype.kind == "U",
    }[kind]
    if not dtype_ok:
        raise _fail(source, name, f"must have dtype {kind}, got {value.dtype}")
    if len(shape) != value.ndim or any(
        s is not None and s != v for s, v in zip(shape, value.shape, strict=False)
    ):
        want = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
        raise _fail(source, name, f"must have shape {want}, got {value.shape}")
    if kind in ("f32", "f64") and not np.all(np.isfinite(value)):
        raise _fail(source, name, "must be finite")
    return value


def validated(arrays: dict, source: str) -> Demonstrations:
    """Check every field and their consistency; raise ValueError naming ``source`` and field."""
    for name in ALL_FIELDS:
        if name not in arrays:
            raise ValueError(f"{source}: missing field {name!r}")
    version = _check(arrays, source, "format_version", "i", ())
    if int(version) != FORMAT_VERSION:
        raise _fail(source, "format_version", f"must be {FORMAT_VERSION}, got {int(version)}")
    kind = str(_check(arrays, source, "action_kind", "U", ()))
    if kind not in ("continuous", "discrete"):
        raise _fail(source, "action_kind", f"must be 'continuous' or 'discrete', got {kind!r}")
    n = np.asarray(arrays["rewards"]).shape[0] if np.asarray(arrays["rewards"]).ndim else -1
    if n < 1:
        raise _fail(
            source,
            "rewards",
            f"must have shape (N,) with N >= 1, got {np.shape(arrays['rewards'])}",
        )
    obs = _check(arrays, source, "observations", "f32", (n, None))
    d = obs.shape[1]
    v = {
        "observations": obs,
        "next_observations": _check(arrays, source, "next_observations", "f32", (n, d)),
    }
    if kind == "discrete":
        v["actions"] = _check(arrays, source, "actions", "i", (n,)).astype(np.int64)
        n_act = 1
    else:
        v["actions"] = _check(arrays, source, "actions", "f32", (n, None))
        n_act = v["actions"].shape[1]
    v["rewards"] = _check(arrays, source, "rewards", "f64", (n,))
    for name in ("terminated", "truncated"):
        v[name] = _check(arrays, source, name, "b", (n,))
    v["episode_index"] = _check(arrays, source, "episode_index", "i", (n,)).astype(np.int64)
    for name in ("forces", "next_forces", "stage_steps"):
        v[name] = _check(arrays, source, name, "f64", (n, 3))
    lengths = _check(arrays, source, "episode_lengths", "i", (None,)).astype(np.int64)
    e = lengths.shape[0]
    v["episode_lengths"] = lengths
    v["episode_seeds"] = _check(arrays, source, "episode_seeds", "i", (e,)).astype(np.int64)
    v["episode_success"] = _check(arrays, source, "episode_success", "b", (e,))
    v["episode_end_reason"] = _check(arrays, source, "episode_end_reason", "U", (e,))
    meta = {name: str(_check(arrays, source, name, "U", ())) for name in _META_STR}
    meta["scenario_overrides"] = [
        str(s) for s in _check(arrays, source, "scenario_overrides", "U", (None,))
    ]
    meta["observation_names"] = [
        str(s) for s in _check(arrays, source, "observation_names", "U", (d,))
    ]
    meta["action_names"] = [str(s) for s in _check(arrays, source, "action_names", "U", (n_act,))]
    meta["format_version"] = int(version)
    meta["seed"] = int(_check(arrays, source, "seed", "i", ()))
    _check_episodes(v, source)
    return Demonstrations(**v, meta=meta)


def _check_episodes(v: dict, source: str) -> None:
    """Episode bookkeeping: lengths, indices, ends, and s'_t = s_{t+1} inside episodes."""
    lengths = v["episode_lengths"]
    n = v["rewards"].shape[0]
    if np.any(lengths < 1) or int(lengths.sum()) != n:
        raise _fail(source, "episode_lengths", f"must be >= 1 and sum to N = {n}, got {lengths!r}")
    expected = np.repeat(np.arange(lengths.shape[0]), lengths)
    if not np.array_equal(v["episode_index"], expected):
        raise _fail(source, "episode_index", "must number the transitions by episode, in order")
    ends = np.cumsum(lengths) - 1
    done = v["terminated"] | v["truncated"]
    last = np.zeros(n, bool)
    last[ends] = True
    if np.any(v["terminated"] & v["truncated"]) or np.any(done[~last]):
        raise _fail(source, "terminated", "must end episodes only at their last transition")
    inner = ~last[:-1]
    obs, nxt = v["observations"], v["next_observations"]
    if not np.array_equal(nxt[:-1][inner], obs[1:][inner]):
        raise _fail(
            source, "next_observations", "must equal the next observation within an episode"
        )


def save_demonstrations(demos: Demonstrations, path: str | os.PathLike) -> Path:
    """Write ``demos`` to ``path`` (.npz, no pickles) atomically: temp file, fsync, rename.

    Returns:
        The path written.
    """
    if not isinstance(demos, Demonstrations):
        raise TypeError(f"demos must be Demonstrations, got {type(demos).__name__}")
    target = Path(path)
    if target.suffix != ".npz":
        raise ValueError(f"path must end in .npz, got {str(target)!r}")
    if not target.parent.is_dir():
        raise ValueError(f"path: directory {str(target.parent)!r} does not exist")
    arrays = demos.to_arrays()
    validated(arrays, str(target))
    write_npz_atomically(target, arrays)
    return target


def load_demonstrations(path: str | os.PathLike) -> Demonstrations:
    """Read and validate a file written by :func:`save_demonstrations`.

    Raises:
        FileNotFoundError: no such file.
        ValueError: not an .npz archive, or a field missing, of the wrong
            dtype or shape, non-finite, or inconsistent; the message names
            the file and the field.
    """
    target = Path(path)
    try:
        with np.load(target, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise
    except (OSError, ValueError, EOFError) as err:
        raise ValueError(f"{target}: not a readable .npz file ({err})") from err
    return validated(arrays, str(target))
