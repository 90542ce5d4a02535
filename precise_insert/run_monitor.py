"""One termination monitor and one runner for a simulated insertion (demo and benchmarks).

:class:`InsertionMonitor` is a Simulator monitor: every ``stride`` plant
steps it reads the part pose ``X_WE`` and the true contact spatial force
``F_E_W_true`` (about Eo, in W, Drake order [τ; f], N·m / N) from the
station's ports and ends the run on a non-finite state ("non_finite"), a
contact force above the limit ("force_limit"), once the part has been
``insertion_depth`` deep for ``settle_time`` (``settled_reason``), or, with a
``time_limit``, at that time before insertion ("time_limit").
:func:`run_monitored` installs it, initialises and advances the simulator.
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.systems.framework import EventStatus

from precise_insert import checks

__all__ = ["MONITOR_STRIDE", "InsertionMonitor", "run_monitored"]

#: The monitor checks depth and force every this many plant steps.
MONITOR_STRIDE = 10


class InsertionMonitor:
    """Ends a station simulation on insertion, force limit, non-finite state or time.

    Args:
        diagram: the root diagram (the termination's reporter).
        handles: StationHandles of its station (ports ``X_WE``, ``F_E_W_true``; ``X_WH``).
        insertion_depth: depth of the tip below the hole's top face that counts
            as inserted, m.
        force_limit: bound on ‖f‖ of ``F_E_W_true``, N.
        settle_time: time to stay inserted before stopping, s.
        stop_when_inserted: stop ``settle_time`` after insertion (else run on).
        settled_reason: the reason reported for that stop.
        time_limit: stop at this simulated time if not inserted yet, s; None = never.
        stride: check every this many monitor calls (plant steps).

    Attributes:
        reason: "time_limit" until the monitor ends the run, then its reason.
        inserted_at: simulated time of the first inserted check, s; None before.
    """

    def __init__(
        self,
        *,
        diagram,
        handles,
        insertion_depth: float,
        force_limit: float,
        settle_time: float,
        stop_when_inserted: bool = True,
        settled_reason: str = "inserted",
        time_limit: float | None = None,
        stride: int = MONITOR_STRIDE,
    ) -> None:
        checks.positive("insertion_depth", insertion_depth)
        checks.positive("force_limit", force_limit)
        checks.non_negative("settle_time", settle_time)
        checks.int_at_least("stride", stride, 1)
        if time_limit is not None:
            checks.positive("time_limit", time_limit)
        self._diagram = diagram
        self._X_port = handles.ports["X_WE"]
        self._F_port = handles.ports["F_E_W_true"]
        self._X_HW = handles.X_WH.inverse()
        self._depth = float(insertion_depth)
        self._force_limit = float(force_limit)
        self._settle = float(settle_time)
        self._stop_when_inserted = bool(stop_when_inserted)
        self._settled_reason = settled_reason
        self._time_limit = time_limit
        self._stride = stride
        self._calls = 0
        self.reason = "time_limit"
        self.inserted_at: float | None = None

    def _stop(self, reason: str):
        self.reason = reason
        return EventStatus.ReachedTermination(self._diagram, reason)

    def __call__(self, root):
        """The Simulator monitor: EventStatus for the root context ``root``."""
        self._calls += 1
        if self._calls % self._stride:
            return EventStatus.Succeeded()
        X_WE = self._X_port.Eval(self._X_port.get_system().GetMyContextFromRoot(root))
        X_HE = (self._X_HW @ X_WE).GetAsMatrix4()
        F = self._F_port.Eval(self._F_port.get_system().GetMyContextFromRoot(root))
        if not (np.all(np.isfinite(X_HE)) and np.all(np.isfinite(F))):
            return self._stop("non_finite")
        if np.linalg.norm(F[3:]) > self._force_limit:
            return self._stop("force_limit")
        t = root.get_time()
        if self.inserted_at is None and -X_HE[2, 3] >= self._depth:
            self.inserted_at = t
        if self._stop_when_inserted and self.inserted_at is not None:
            if t - self.inserted_at >= self._settle:
                return self._stop(self._settled_reason)
            return EventStatus.Succeeded()
        if self._time_limit is not None and t >= self._time_limit:
            return self._stop("time_limit")
        return EventStatus.Succeeded()


def run_monitored(simulator, monitor: InsertionMonitor, end_time: float) -> float:
    """Install ``monitor``, initialise and advance ``simulator`` to ``end_time`` (s).

    Returns:
        Wall-clock time of the advance, s (initialisation excluded).
    """
    checks.number("end_time", end_time)
    simulator.set_monitor(monitor)
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(end_time)
    return time.perf_counter() - start
