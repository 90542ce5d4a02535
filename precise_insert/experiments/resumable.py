"""Trials that resume mid-run: the core's checkpoints plus a per-episode side record.

A sweep resumes by finished trial (:mod:`.sweep`); a trial that trains for
hours would still start over when its process ends (a session's end, a
reboot). :func:`learn_resumably` trains through the core's checkpoints
(``LoopConfig.checkpoint_every``): rerun in the same folder, it restores the
newest checkpoint and goes on, so the result equals an uninterrupted run's
(the core's resume is exact; see :mod:`precise_insert.learning.checkpoint`).

What a trial records beside the trainer (seed 004's mean Q per episode, seed
000's action log) lives in an :class:`EpisodeRecord`: one JSON entry per
finished training episode, written at each episode end *before* the core
checkpoints, and cut back on resume to the episodes the checkpoint holds.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from precise_insert.atomic import write_text_atomically

__all__ = ["EpisodeRecord", "learn_resumably"]


class EpisodeRecord:
    """A list of per-episode entries kept in ``path`` (JSON, written atomically).

    Args:
        path: the record's file.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.entries: list[Any] = []

    def append(self, entry: Any) -> None:
        """Add the entry of the episode that just ended and write the file."""
        self.entries.append(entry)
        write_text_atomically(self.path, json.dumps(self.entries))

    def restore(self, episodes: int) -> None:
        """Load the first ``episodes`` entries (a resumed run's episode count).

        Raises:
            ValueError: the file holds fewer entries than the checkpoint's episodes
                (it was written after every episode, so it cannot lag the checkpoint).
        """
        stored = json.loads(self.path.read_text()) if episodes else []
        if len(stored) < episodes:
            raise ValueError(f"{str(self.path)!r} holds {len(stored)} episodes, the "
                             f"checkpoint {episodes}: the record was lost")
        self.entries = stored[:episodes]


def learn_resumably(run, out_dir: str | Path, total_steps: int, *,
                    callbacks: Sequence[Callable] = (),
                    on_resume: Callable[[Any], None] | None = None,
                    finished: Callable[[Any], bool] | None = None):
    """Train ``run`` into ``out_dir``, resuming from its newest checkpoint if it has one.

    Args:
        run: a built run (:func:`precise_insert.learning.runs.build_run`) whose
            ``LoopConfig.checkpoint_every`` is > 0.
        total_steps: the run's env-step budget (as ``learn``).
        callbacks: the trainer's callbacks.
        on_resume: called with the trainer after a checkpoint was restored (restore
            the side records to ``trainer.counters.episodes`` there).
        finished: True when a restored trainer has nothing left to do (a run stopped
            by a callback, not by the step budget); ``learn`` is then not called and
            ``OUT/final`` is written from the checkpoint. A finished ``OUT/final``
            (by ``finished``, or by the step budget without it) is restored instead
            of the newest checkpoint: a run cut after training resumes without
            training again.

    Returns:
        The trainer.

    Raises:
        ValueError: ``checkpoint_every`` is 0 (the run could not resume).
    """
    from precise_insert.learning.checkpoint import checkpoints, load_checkpoint, save_checkpoint

    if not run.loop.checkpoint_every:
        raise ValueError("learn_resumably needs loop.checkpoint_every > 0, got 0")
    trainer = run.trainer(out_dir, overwrite=True, callbacks=callbacks)
    done = finished or (lambda t: t.counters.steps >= total_steps)
    if _restore_final(trainer, Path(out_dir), on_resume, done):
        return trainer  # trained to the end before; cut short after it (in the evaluation)
    rows = None
    if checkpoints(out_dir):
        rows = load_checkpoint(trainer, out_dir)
        if on_resume is not None:
            on_resume(trainer)
        if finished is not None and finished(trainer):
            save_checkpoint(trainer, out_dir, final=True)  # as learn ends: OUT/final
            return trainer
    trainer.learn(total_steps, resumed_rows=rows)
    return trainer


def _restore_final(trainer, out_dir: Path, on_resume, finished) -> bool:
    """Load ``OUT/final`` into ``trainer`` when it holds a finished run; True if it did.

    ``finished`` is asked first on a trainer built from the final's state
    alone, so an unfinished or damaged final leaves ``trainer`` untouched
    (False): the newest checkpoint then resumes the run as usual.
    """
    from precise_insert.learning.checkpoint import CheckpointError, load_learner, read_state
    from precise_insert.learning.core import Counters

    final = out_dir / "final"
    if not (final / "state.json").exists():
        return False
    try:
        state = read_state(final)
        done = finished(SimpleNamespace(counters=Counters(**state["trainer"]["counters"])))
        if not done:
            return False
        state = load_learner(trainer.learner, final, restore_rng=True)
    except (CheckpointError, KeyError, TypeError):
        return False
    trainer.load_state(state["trainer"])
    if on_resume is not None:
        on_resume(trainer)
    return True
