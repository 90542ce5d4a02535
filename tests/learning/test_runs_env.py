"""RunSpec.env: env config overrides reach the env over the seed defaults; bad ones are named."""

import pytest

from precise_insert.learning.runs import RunSpec, env_config


def test_env_override_reaches_the_config_over_the_seed_defaults():
    cfg = env_config(RunSpec(algorithm="td3-recurrent", env={"failure_reward": -100.0}))
    assert cfg.base_policy == "blend", "seed 002's blend base was lost under the override"
    assert cfg.resolved_failure_reward() == -100.0, (
        f"failure_reward -100 expected, got {cfg.resolved_failure_reward()}"
    )
    default = env_config(RunSpec(algorithm="td3-recurrent"))
    assert default.resolved_failure_reward() == default.step_reward == -1.0


def test_nested_override_replaces_only_the_given_field_and_the_seed004_default_yields():
    cfg = env_config(RunSpec(algorithm="ddpg", env={"termination": {"force_limit": 80.0}}))
    assert cfg.termination.force_limit == 80.0, f"got {cfg.termination.force_limit}"
    assert cfg.base_policy == "hybrid" and cfg.failure_reward == -1.0
    assert env_config(RunSpec(algorithm="ddpg")).termination.force_limit == 100.0
    other = env_config(RunSpec(algorithm="ddpg", env={"termination": {"jam_steps": 5}}))
    assert (other.termination.jam_steps, other.termination.force_limit) == (5, 100.0), (
        "a nested override must keep seed 004's 100 N force limit, got "
        f"{other.termination.force_limit}"
    )


def test_env_override_builds_the_env_with_it():
    from precise_insert.learning.runs import build_run

    run = build_run(RunSpec(algorithm="td3", max_episode_steps=3,
                            env={"failure_reward": -7.0, "policy_hz": 10.0}), with_buffer=False)
    cfg = run.env.unwrapped.config
    assert (cfg.failure_reward, cfg.policy_hz, cfg.max_episode_steps) == (-7.0, 10.0, 3)
    run.env.close()


def test_discrete_env_override():
    cfg = env_config(RunSpec(algorithm="dqfd", env={"modulate": False, "force_limit": 5.0}))
    assert (cfg.modulate, cfg.force_limit, cfg.scenario) == (False, 5.0, "micro_peg")


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"algorithm": "td3", "env": {"failure_rewrd": -1}}, ValueError,
         r"unknown InsertionEnvConfig settings \['failure_rewrd'\]"),
        ({"algorithm": "td3", "env": {"reward": "pose"}}, ValueError, "RunSpec fields"),
        ({"algorithm": "td3", "env_id": "Pendulum-v1", "env": {"policy_hz": 5}}, ValueError,
         "'Pendulum-v1'"),
        ({"algorithm": "qg-ddpg", "env": {"failure_reward": -100}}, ValueError,
         r"env.failure_reward in \[-1, 0\].*-100"),
        ({"algorithm": "qg-ddpg", "reward": "sparse", "env": {"success_reward": 1}}, ValueError,
         r"env.success_reward in \[-1, 0\]"),
        ({"algorithm": "td3", "env": [("policy_hz", 5)]}, TypeError, "env must be a dict"),
    ],
)
def test_bad_env_settings_are_rejected_naming_them(kwargs, error, match):
    with pytest.raises(error, match=match):
        RunSpec(**kwargs)


def test_unknown_nested_key_is_named():
    with pytest.raises(ValueError, match=r"env.termination settings \['force'\]"):
        env_config(RunSpec(algorithm="td3", env={"termination": {"force": 1.0}}))


def test_bad_value_is_named_by_the_env_validation():
    from precise_insert.learning.runs import build_run

    with pytest.raises((ValueError, TypeError), match="failure_reward"):
        build_run(RunSpec(algorithm="td3", env={"failure_reward": "lots"}), with_buffer=False)


def _cli(*args):
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(root), OMP_NUM_THREADS="1")
    return subprocess.run([sys.executable, "-m", "precise_insert.cli", *args], cwd=root,
                          env=env, capture_output=True, text=True, timeout=300)


def test_train_set_env_reaches_run_json_and_a_typo_is_a_one_line_error(tmp_path):
    import json

    out = _cli("train", "td3", "--steps", "2", "--max-episode-steps", "2", "--learning-starts",
               "10", "--set", "env.failure_reward=-100", "--out", str(tmp_path / "run"))
    assert out.returncode == 0, out.stderr
    spec = json.loads((tmp_path / "run" / "run.json").read_text())
    assert spec["env"] == {"failure_reward": -100}, f"run.json env: {spec.get('env')!r}"
    bad = _cli("train", "td3", "--steps", "2", "--set", "env.failure_rewrd=-1",
               "--out", str(tmp_path / "bad"))
    lines = bad.stderr.strip().splitlines()
    assert bad.returncode == 2 and len(lines) == 1 and "failure_rewrd" in lines[0], bad.stderr
