"""One sweep runner for seeds and hyperparameter grids: a local process pool or Ray Tune.

A trial is a picklable description (:class:`Trial`) of one call
``fn(out_dir=Path, seed=int, **params) -> dict``; ``fn`` is named as
``"package.module:function"`` so that a worker process (or a Ray worker on
another machine) imports it by name. Each trial writes into its own folder
``<sweep out>/<trial name>/`` and its metrics into ``result.json`` there
(atomically), so a sweep that was interrupted resumes by running only the
trials without a result; a trial function that checkpoints into its folder
resumes mid-run too.

Backends:
- ``"local"`` (default, no extra dependency): a ``spawn`` process pool with
  one trial per worker and ``torch.set_num_threads(1)`` in each (two cores
  here: two trials at a time).
- ``"ray"``: Ray Tune (``pip install -e ".[distributed]"``): ``tune.Tuner``
  with one CPU per trial, ``tune.report`` of the metrics, and
  ``Tuner.restore`` when the sweep's Ray folder exists. ``ray_address``
  ``"local"`` starts Ray on this machine (``num_cpus`` = the worker count, no
  dashboard); any other value is a cluster address (``ray://host:10001`` or
  ``auto``), whose workers must see ``out_dir`` (shared storage).

Both backends call the same function with the same arguments, so the same
seeds give the same results whichever runs them.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import ctypes
import importlib
import json
import multiprocessing
import os
import re
import signal
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from precise_insert.atomic import write_text_atomically

BACKENDS = ("local", "ray")

_SHOW_PROGRESS = False  # set by show_progress(): a tqdm bar of finished trials on stderr


@contextlib.contextmanager
def show_progress(enabled: bool = True):
    """Within the block, local sweeps show a tqdm bar of finished trials on stderr
    (the CLI turns it on unless ``--json``/``--quiet``)."""
    global _SHOW_PROGRESS
    before, _SHOW_PROGRESS = _SHOW_PROGRESS, bool(enabled)
    try:
        yield
    finally:
        _SHOW_PROGRESS = before


def _bar(trials: list[Trial], out: Path):
    if not _SHOW_PROGRESS:
        return None
    from tqdm import tqdm

    done = sum((out / t.name / "result.json").exists() for t in trials)
    return tqdm(total=len(trials), initial=done, desc=f"trials in {out.name}", unit="trial",
                file=sys.stderr, dynamic_ncols=True)
_NAME = re.compile(r"^[A-Za-z0-9_.=+-]+(/[A-Za-z0-9_.=+-]+)*$")


@dataclass(frozen=True)
class Trial:
    """One run of a sweep.

    Attributes:
        name: folder name under the sweep's output, e.g. ``"naf/seed0"``
            (letters, digits, ``_.=+-``, ``/`` between parts).
        fn: ``"module:function"`` called as ``fn(out_dir=, seed=, **params)``.
        seed: the run's seed (every random draw of the run derives from it).
        params: JSON-serialisable keyword arguments.
    """

    name: str
    fn: str
    seed: int
    params: dict[str, Any] = field(default_factory=dict)

    def validate(self) -> Trial:
        if not isinstance(self.name, str) or not _NAME.match(self.name) or ".." in self.name:
            raise ValueError(f"trial.name must be a relative folder name, got {self.name!r}")
        if not isinstance(self.fn, str) or self.fn.count(":") != 1:
            raise ValueError(f"trial.fn must be 'module:function', got {self.fn!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"trial.seed must be an integer >= 0, got {self.seed!r}")
        try:
            json.dumps(self.params)
        except TypeError as err:
            raise TypeError(
                f"trial.params of {self.name!r} must be JSON-serialisable: {err}"
            ) from None
        return self


def resolve(fn: str):
    """Import ``"module:function"`` and return the function.

    Raises:
        ValueError: the module or the function does not exist.
    """
    module_name, _, attr = fn.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        raise ValueError(f"trial.fn {fn!r}: no module {err.name!r}") from None
    if not callable(getattr(module, attr, None)):
        raise ValueError(f"trial.fn {fn!r}: {module_name} has no function {attr!r}")
    return getattr(module, attr)


def run_trial(trial: Trial, out_dir: str | os.PathLike) -> dict[str, Any]:
    """Run one trial in this process (or return its stored result).

    Returns:
        The trial's metrics, with ``"trial"`` and ``"seed"`` added.
    """
    folder = Path(out_dir) / trial.name
    result_path = folder / "result.json"
    if result_path.exists():
        return json.loads(result_path.read_text())
    folder.mkdir(parents=True, exist_ok=True)
    metrics = resolve(trial.fn)(out_dir=folder, seed=trial.seed, **trial.params)
    if not isinstance(metrics, dict):
        raise TypeError(f"{trial.fn} must return a dict of metrics, got {type(metrics).__name__}")
    result = {"trial": trial.name, "seed": trial.seed, **metrics}
    write_text_atomically(result_path, json.dumps(result, sort_keys=True, allow_nan=False))
    return result


def finished_trials(trials: list[Trial], out_dir: str | os.PathLike) -> list[tuple[Trial, dict]]:
    """(trial, stored result) of each of ``trials`` with a ``result.json`` under ``out_dir``.

    Runs nothing: what a partial report of a running or cut sweep tabulates.
    """
    out = Path(out_dir)
    return [(t, json.loads(path.read_text())) for t in trials
            if (path := out / t.name / "result.json").exists()]


def run_sweep(
    trials: Sequence[Trial],
    *,
    out_dir: str | os.PathLike,
    backend: str = "local",
    workers: int | None = None,
    ray_address: str | None = None,
) -> list[dict[str, Any]]:
    """Run every trial and return their results in the order given.

    Args:
        trials: the runs; names must be unique.
        out_dir: the sweep's folder (created; trials with a ``result.json``
            in it are not run again).
        backend: ``"local"`` or ``"ray"``.
        workers: trials at a time (default: the CPU count, at most the number
            of trials).
        ray_address: with ``backend="ray"``: ``"local"`` or a cluster address.

    Raises:
        ValueError: bad trial, duplicate names, unknown backend, bad workers.
    """
    trials = [t.validate() for t in trials]
    names = [t.name for t in trials]
    if len(set(names)) != len(names):
        raise ValueError(f"trial names must be unique, got {names!r}")
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    for t in trials:
        resolve(t.fn)  # fail now, not in a worker
    if workers is None:
        workers = max(1, min(os.cpu_count() or 1, len(trials)))
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    if not trials:
        return []
    if backend == "ray":
        from precise_insert.experiments._ray_backend import run_with_ray

        return run_with_ray(trials, out_dir=out, workers=workers, address=ray_address or "local")
    return _run_local(trials, out, workers)


def _init_worker(parent_pid: int | None = None) -> None:
    if parent_pid is not None:
        _exit_with_parent(parent_pid)
    try:
        import torch
    except ImportError:  # torch-free trials need no thread cap
        return
    torch.set_num_threads(1)


def _exit_with_parent(parent_pid: int) -> None:
    """Have the kernel SIGTERM this worker when the sweep's process dies (Linux).

    A pool worker only notices a dead parent when it asks for its next trial,
    so a killed sweep would leave each worker running its trial to the end.
    Finished trials are on disk (``result.json``), so rerunning resumes.
    """
    if not sys.platform.startswith("linux"):
        return
    pr_set_pdeathsig = 1
    try:
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)
    except (OSError, AttributeError):  # no prctl: workers outlive a killed parent
        return
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)


def _run_local(trials: list[Trial], out: Path, workers: int) -> list[dict[str, Any]]:
    bar = _bar(trials, out)
    try:
        if workers == 1:
            _init_worker()
            results = []
            for t in trials:
                stored = (out / t.name / "result.json").exists()
                results.append(run_trial(t, out))
                if bar is not None and not stored:
                    bar.update(1)
            return results
        # spawn: Drake and torch hold threads and locks that fork would copy half-taken.
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=_init_worker,
            initargs=(os.getpid(),),
        ) as pool:
            stored = {t.name for t in trials if (out / t.name / "result.json").exists()}
            futures = {pool.submit(run_trial, t, out): t.name for t in trials}
            for future in concurrent.futures.as_completed(futures):
                if bar is not None and futures[future] not in stored:
                    bar.update(1)
            return [f.result() for f in futures]
    finally:
        if bar is not None:
            bar.close()
