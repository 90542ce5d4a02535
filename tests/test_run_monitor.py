"""InsertionMonitor: the one termination monitor of the demo and the sim benchmark."""

import numpy as np
import pytest
from pydrake.math import RigidTransform
from pydrake.systems.framework import EventStatus, LeafSystem

from precise_insert.run_monitor import InsertionMonitor


class _Port:
    """Stands in for a station output port; the test sets its value."""

    def __init__(self, value):
        self.value = value
        self.reads = 0

    def get_system(self):
        return self

    def GetMyContextFromRoot(self, root):
        return root

    def Eval(self, context):
        self.reads += 1
        return self.value


class _Root:
    def __init__(self, t):
        self.t = t

    def get_time(self):
        return self.t


class _Handles:
    def __init__(self, X_WH):
        self.X_WH = X_WH
        self.ports = {"X_WE": _Port(RigidTransform()), "F_E_W_true": _Port(np.zeros(6))}


def _monitor(**kwargs):
    X_WH = RigidTransform([0.5, 0.0, 0.1])
    h = _Handles(X_WH)
    args = dict(
        diagram=LeafSystem(),
        handles=h,
        insertion_depth=1e-3,
        force_limit=20.0,
        settle_time=0.05,
        stride=1,
    )
    args.update(kwargs)
    h.ports["X_WE"].value = _at_depth(X_WH, -0.01)  # 10 mm above the hole
    return InsertionMonitor(**args), h, X_WH


def _at_depth(X_WH, depth):
    return X_WH @ RigidTransform([0.0, 0.0, -depth])


def _stopped(status):
    return status.severity() == EventStatus.Severity.kReachedTermination


def test_stride_skips_reads():
    monitor, h, _ = _monitor(stride=10)
    for _ in range(9):
        assert not _stopped(monitor(_Root(0.0)))
    assert h.ports["F_E_W_true"].reads == 0, "read the ports between strides"
    monitor(_Root(0.0))
    assert h.ports["F_E_W_true"].reads == 1


@pytest.mark.parametrize(
    ("F", "reason"),
    [([0, 0, 0, 0, 0, np.nan], "non_finite"), ([0, 0, 0, 12.0, 0, -17.0], "force_limit")],
)
def test_non_finite_and_force_limit_stop(F, reason):
    monitor, h, _ = _monitor()
    h.ports["F_E_W_true"].value = np.array(F, dtype=float)  # |(12, 0, -17)| = 20.8 N > 20 N
    assert _stopped(monitor(_Root(0.01)))
    assert monitor.reason == reason, monitor.reason


def test_stops_settle_time_after_insertion_with_its_reason():
    monitor, h, X_WH = _monitor(settled_reason="settled")
    h.ports["X_WE"].value = _at_depth(X_WH, 0.9e-3)
    assert not _stopped(monitor(_Root(0.10))) and monitor.inserted_at is None
    h.ports["X_WE"].value = _at_depth(X_WH, 1.0e-3)
    assert not _stopped(monitor(_Root(0.12)))
    assert monitor.inserted_at == pytest.approx(0.12)
    assert not _stopped(monitor(_Root(0.16))), "stopped before the settle time"
    assert _stopped(monitor(_Root(0.17))) and monitor.reason == "settled"


def test_time_limit_only_before_insertion_and_only_when_given():
    monitor, _, _ = _monitor(time_limit=0.5)
    assert not _stopped(monitor(_Root(0.49)))
    assert _stopped(monitor(_Root(0.5))) and monitor.reason == "time_limit"
    open_ended, _, _ = _monitor()
    assert not _stopped(open_ended(_Root(100.0)))
    inserted, h, X_WH = _monitor(time_limit=0.5, stop_when_inserted=False)
    h.ports["X_WE"].value = _at_depth(X_WH, 2e-3)
    assert not _stopped(inserted(_Root(0.4)))
    assert _stopped(inserted(_Root(0.6))), "stop_when_inserted=False still ends at the limit"


def test_bad_arguments_name_the_field():
    with pytest.raises(ValueError, match="force_limit"):
        _monitor(force_limit=0.0)
    with pytest.raises(TypeError, match="stride"):
        _monitor(stride=True)
