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


def test_a_part_at_depth_beside_the_hole_is_not_inserted():
    from pydrake.math import RigidTransform

    from precise_insert.envs.episode import check_termination

    common = dict(F_true=np.zeros(6), insertion_depth=15e-3, force_limit=50.0,
                  workspace_radius=0.12, workspace_height=0.2, jammed=False,
                  bore_half_width=11.5e-3)  # frame_insert: 10 mm part + 1.5 mm clearance
    in_bore = RigidTransform([1.2e-3, -0.8e-3, -16e-3])
    beside = RigidTransform([0.068, 0.0, -16e-3])  # past the 45 mm frame edge, as measured
    assert check_termination(X_HE=in_bore, **common) == "inserted"
    assert check_termination(X_HE=beside, **common) is None, (
        "a part pushed down 68 mm off the axis, beside the frame, counted as inserted")


def test_the_insertion_env_passes_its_bore_to_the_success_check(monkeypatch):
    from precise_insert.configs.envs import InsertionEnvConfig
    from precise_insert.envs import insertion

    seen = []
    real = insertion.check_termination

    def spy(**kwargs):
        seen.append(kwargs["bore_half_width"])
        return real(**kwargs)

    monkeypatch.setattr(insertion, "check_termination", spy)
    env = insertion.InsertionEnv(InsertionEnvConfig(max_episode_steps=2))
    env.reset(seed=0)
    env.step(np.zeros(3, np.float32))
    sc = env.scenario
    assert seen == [sc.peg.radius + sc.hole.clearance], seen
