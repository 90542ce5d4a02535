"""``bench env --train-tier``: the tier rows run the preset's train tier, the others do not."""

import argparse

import pytest

from precise_insert.benchmarks import env as bench_env


@pytest.mark.slow
def test_train_tier_adds_a_row_at_the_tiers_step_only_where_the_preset_has_a_tier():
    args = argparse.Namespace(scenario=None, scenario_file=None, overrides=[], steps=2,
                              skill_steps=1, vector_steps=1, vector_envs=[2],
                              variants=["hybrid", "blend"], baseline_defaults=False,
                              train_tier=True, quiet=True, json=True)
    result = bench_env.run(args, None)
    rows = [(r["variant"], r["defaults"], r["plant_time_step_s"]) for r in result["envs"]]
    # shaft_bearing (hybrid) has a tier whose step is 4 ms; frame_insert (blend) has none
    assert rows[:2] == [("hybrid", "after", pytest.approx(2e-3)), ("hybrid", "train", 4e-3)], rows
    assert [r[:2] for r in rows[2:]] == [("blend", "after")], rows
    assert all(r["steps_per_s"] > 0 for r in result["envs"])


_LOOPS = 100_000  # about 5 ms of pure-Python additions


def _busy(loops: int) -> int:
    x = 0
    for _ in range(loops):  # no calls inside: all of it is this function's own time
        x += 1
    return x


def AdvanceTo(loops: int) -> int:  # noqa: N802 - named like Drake's, which the count keys on
    x = 0
    for _ in range(loops):  # its own time, as Drake's C++ is (no Python callee)
        x += 1
    return x


class _SplitEnv:
    """An env whose step does 3 units of work 'in AdvanceTo' and 1 in other Python: share 0.75."""

    action_space = argparse.Namespace(shape=(1,))

    def reset(self, seed=None):
        return None, {}

    def step(self, action):
        AdvanceTo(3 * _LOOPS)
        _busy(_LOOPS)
        return None, 0.0, False, False, {}


def test_native_share_is_advance_tos_own_time_over_the_steps_time():
    share = bench_env.native_share(_SplitEnv(), 10)
    assert share == pytest.approx(0.75, abs=0.08), f"3 of 4 work units in AdvanceTo, got {share}"


@pytest.mark.slow
def test_profile_adds_a_native_share_in_0_1_to_the_real_envs_row():
    args = argparse.Namespace(scenario=None, scenario_file=None, overrides=[], steps=3,
                              skill_steps=1, vector_steps=1, vector_envs=[2],
                              variants=["blend"], baseline_defaults=False, profile=True,
                              train_tier=False, quiet=True, json=True)
    row = bench_env.run(args, None)["envs"][0]
    assert 0.0 < row["native_share"] <= 1.0, row
