"""Seed 000 Fig. 7(b): the action correctness rate of a DQfD training run.

Seed 000 (§ IV-B, Fig. 7(b)): "the ratio of correct actions among all
actions excluding exploration ones", a correct action being one that gets a
positive reward, "computed over all recorded historical actions after each
step". :class:`ActionRecorder` wraps an ε-greedy learner for training and
records, per env step, whether the action was exploratory and its reward;
:func:`correctness_rate` turns the record into the running rate.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from precise_insert.atomic import write_text_atomically

__all__ = ["ActionRecorder", "correctness_rate", "read_action_log"]

COLUMNS = ("step", "episode", "explored", "reward", "correct", "correctness_rate")


def correctness_rate(explored, rewards) -> np.ndarray:
    """Running ratio of positive-reward actions among the greedy (non-exploratory) ones.

    Args:
        explored: (T,) bool, True where step t's action was exploratory.
        rewards: (T,) reward of step t.

    Returns:
        (T,) rate after each step t: (greedy actions with reward > 0 among
        steps 1..t) / (greedy actions among steps 1..t); NaN while no greedy
        action has been taken.
    """
    e = np.asarray(explored, dtype=bool).reshape(-1)
    r = np.asarray(rewards, dtype=float).reshape(-1)
    if e.shape != r.shape:
        raise ValueError(f"explored and rewards must have the same length, got {e.size} "
                         f"and {r.size}")
    greedy = ~e
    n = np.cumsum(greedy)
    good = np.cumsum(greedy & (r > 0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, good / np.maximum(n, 1), np.nan)


class ActionRecorder:
    """Delegates to an ε-greedy learner and records each training step's exploration flag.

    The learner must draw ``rng.random() < learner.epsilon(step)`` first in
    ``act(…, explore=True)`` and explore when it holds (DQfD's ε-greedy). The
    recorder peeks at that draw on a copy of the generator's state and puts
    the state back, so the learner's actions and the run's random stream are
    unchanged. A step whose action did not come from ``act`` (the loop's
    uniform ``random_steps``) counts as exploratory.

    Args:
        learner: the wrapped learner (every other attribute is the learner's).
    """

    def __init__(self, learner) -> None:
        if not callable(getattr(learner, "epsilon", None)):
            raise TypeError(f"learner must have an epsilon(step) schedule, got {learner!r}")
        self._inner = learner
        self.steps: list[tuple[int, bool, float]] = []  # (episode, explored, reward)
        self._episode = -1
        self._pending: bool | None = None

    def __getattr__(self, name):
        if name == "_inner":
            raise AttributeError(name)
        return getattr(self._inner, name)

    def start_episode(self, info: dict | None = None) -> None:
        self._episode += 1
        self._pending = None
        self._inner.start_episode(info)

    def act(self, obs, *, explore, step, rng):
        if explore:
            state = rng.bit_generator.state
            u = rng.random()
            rng.bit_generator.state = state
            self._pending = bool(u < self._inner.epsilon(step))
        return self._inner.act(obs, explore=explore, step=step, rng=rng)

    def observe(self, action, reward, info) -> None:
        explored = True if self._pending is None else self._pending
        self.steps.append((self._episode, explored, float(reward)))
        self._pending = None
        self._inner.observe(action, reward, info)

    def episode_steps(self, episode: int) -> list[list]:
        """``[explored, reward]`` of each step of the newest ``episode`` (a side record)."""
        rows = []
        for ep, explored, r in reversed(self.steps):
            if ep != episode:
                break
            rows.append([explored, r])
        return rows[::-1]

    def restore(self, episodes: list[list[list]]) -> None:
        """Restart the record from finished episodes' :meth:`episode_steps` (a resume)."""
        self.steps = [(ep, bool(explored), float(r))
                      for ep, rows in enumerate(episodes) for explored, r in rows]
        self._episode = len(episodes) - 1
        self._pending = None

    def write(self, path: str | Path) -> float | None:
        """Write the record as CSV (:data:`COLUMNS`) atomically; returns the final rate."""
        rate = correctness_rate([s[1] for s in self.steps], [s[2] for s in self.steps])
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(COLUMNS)
        for t, ((ep, explored, r), q) in enumerate(zip(self.steps, rate, strict=True)):
            w.writerow([t + 1, ep, int(explored), repr(r), int(r > 0),
                        "" if np.isnan(q) else repr(float(q))])
        write_text_atomically(Path(path), buf.getvalue())
        return None if not rate.size or np.isnan(rate[-1]) else float(rate[-1])


def read_action_log(path: str | Path) -> dict[str, np.ndarray]:
    """Columns of an action log written by :meth:`ActionRecorder.write` (NaN for empty cells)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {c: np.array([float(r[c]) if r[c] != "" else np.nan for r in rows]) for c in COLUMNS}
