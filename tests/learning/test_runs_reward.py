"""RunSpec.reward reaches the env; a dense reward puts qg-ddpg's Qgraph in dense mode."""

import pytest

from precise_insert.learning.runs import RunSpec, build_run


def test_dense_pose_reward_reaches_the_env_and_sets_the_qgraph_dense_mode():
    spec = RunSpec(algorithm="qg-ddpg", reward="pose", max_episode_steps=5)
    assert spec.learner["dense"] is True, "a dense reward must switch the Qgraph to dense mode"
    run = build_run(spec)
    assert run.env.unwrapped.config.reward == "pose", "the env kept its default reward"
    assert run.learner.cfg.dense, "the learner did not get dense=True"
    limit = run.env.unwrapped.config.termination.force_limit
    assert limit == 100.0, f"seed 004 env: force termination 100 N expected, got {limit}"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"algorithm": "td3", "env_id": "Pendulum-v1", "reward": "pose"}, "precise_insert envs"),
        ({"algorithm": "ddpg", "reward": "fancy"}, "reward must be one of"),
        ({"algorithm": "qg-ddpg", "reward": "pose", "learner": {"dense": False}},
         "needs learner.dense=true"),
    ],
)
def test_bad_reward_settings_are_rejected_naming_them(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RunSpec(**kwargs)
