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
