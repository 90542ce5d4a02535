"""envs.episode.end_reason: the one reading of why an episode ended."""

import subprocess
import sys

import numpy as np

from precise_insert.envs.episode import end_reason


def test_termination_reason_wins_over_truncation():
    info = {"termination_reason": "inserted", "truncation_reason": "time_limit"}
    assert end_reason(info) == "inserted"


def test_truncation_reason_when_not_terminated():
    assert end_reason({"truncation_reason": "time_limit"}) == "time_limit"


def test_default_when_neither_is_reported():
    assert end_reason({}) == ""
    assert end_reason({"termination_reason": None}, default="ended") == "ended"


def test_module_imports_without_pydrake():
    # learning/core.py imports it at module level; the learners' import must stay light.
    code = ("import sys, precise_insert.envs.episode; "
            "print([m for m in ('pydrake', 'torch', 'gymnasium') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", f"envs.episode pulled in heavy modules: {out.stdout}"


def test_radial_force_stop_is_off_by_default_and_wins_over_success():
    from pydrake.math import RigidTransform

    from precise_insert.envs.episode import check_termination

    deep = RigidTransform([0.0, 0.0, -3e-3])  # past a 2 mm insertion depth
    common = dict(X_HE=deep, F_true=np.zeros(6), insertion_depth=2e-3, force_limit=50.0,
                  workspace_radius=0.05, workspace_height=0.05, jammed=False)
    assert check_termination(**common, radial_force=0.04) == "inserted"
    assert check_termination(**common, radial_force=0.04, radial_force_limit=0.03) == (
        "radial_force")
    assert check_termination(**common, radial_force=0.03, radial_force_limit=0.03) == "inserted"
