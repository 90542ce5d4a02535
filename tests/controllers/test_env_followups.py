"""Controller follow-ups as the environments use them: blend goal in the Context,
OSQP determinism across resets, and seed 003's slide finding the hole on peg_skill."""

import math

import numpy as np
import pytest

from precise_insert.configs.envs import InsertionEnvConfig, SkillEnvConfig
from precise_insert.envs.insertion import InsertionEnv
from precise_insert.envs.skill import SkillEnv

_RANGES = [(-math.pi / 4, math.pi / 4), (2.5e-3, 10e-3), (1e-4, 1e-3), (1.0, 20.0)]


def slide_action(omega, v, k, F):
    """slide4 action in [−1, 1]^4 for ω (rad), v (m/s), k (m/(N·s)), F (N)."""
    return np.array(
        [
            2 * (x - lo) / (hi - lo) - 1
            for x, (lo, hi) in zip((omega, v, k, F), _RANGES, strict=True)
        ]
    )


def test_blend_env_resamples_the_goal_into_the_blend_context():
    env = InsertionEnv(InsertionEnvConfig(max_episode_steps=3))
    goals = []
    for seed in (3, 4):
        _, info = env.reset(seed=seed)
        in_ctx = env._base.goal_in_context(env.sim)
        assert np.array_equal(in_ctx, info["goal_assumed"]), (
            f"blend Context goal {in_ctx} != assumed goal {info['goal_assumed']}"
        )
        goals.append(in_ctx)
        env.step(np.zeros(3))
    assert not np.array_equal(goals[0], goals[1]), "goal not re-sampled per reset"


def test_hybrid_env_is_bitwise_reproducible_without_allocator_workaround():
    env = InsertionEnv(InsertionEnvConfig(base_policy="hybrid", max_episode_steps=4))
    allocator = env.sim.controller._allocator

    def run():
        obs, _ = env.reset(seed=9)
        out = [np.concatenate([obs, [0.0, 0.0, 0.0]])]
        for a in ([1.0, -1.0], [-1.0, 1.0], [0.5, 0.5]):
            obs, r, te, tr, _ = env.step(np.array(a))
            out.append(np.concatenate([obs, [r, te, tr]]))
            if te or tr:
                break
        return np.stack(out)

    a, b = run(), run()
    assert env.sim.controller._allocator is allocator, "env replaced the allocator"
    assert np.array_equal(a, b), f"same seed differs by {np.abs(a - b).max()}"


@pytest.mark.slow
@pytest.mark.parametrize(
    ("params", "min_found"),
    [((0.0, 5e-3, 3e-4, 10.0), 6)],
)
def test_slide_finds_the_hole_on_peg_skill_in_most_episodes(params, min_found):
    env = SkillEnv(SkillEnvConfig(action_set="slide4", max_skills=15))
    action = slide_action(*params)
    found = 0
    for seed in range(10):
        env.reset(seed=100 + seed)
        for _ in range(15):
            _, _, te, tr, info = env.step(action)
            if te or tr:
                break
        assert info.get("truncation_reason") != "simulator_failure", info
        found += info.get("termination_reason") == "inserted"
    assert found >= min_found, f"slide {params} found the hole in {found}/10 episodes"
