"""The envs' seeded trajectories, pinned: sha256 fingerprints recorded before issue 28 item 2.

Issue 28 item 2 rebuilt Insertion-v0 / DiscreteInsertion-v0 on
:func:`precise_insert.envs.learned_controller.add_learned_controller`'s wiring
(the base policy and the residual sum moved from env Python into Drake
systems). The trajectories were to stay the same, bitwise: each case below
runs a few seeded episodes with seeded random actions and hashes every
observation, reward, termination/truncation flag, info entry and the plant's
(q, v) after reset and after each step.

The values in :data:`RECORDED` were printed on the base commit 59520d7 (the
env wiring before the change) on this project's CPU machine by::

    PYTHONPATH=. python tests/envs/test_env_fingerprints.py

(which prints the table). The digests are bitwise CPU figures: a different CPU
or Drake/numpy build may round differently (numpy's SIMD kernels differ between
processors). So each case also records three sums of the same episodes
(:data:`SUMS`: the rewards, ‖(q, v)‖ and the observations over every step,
recorded with the digests' code, bitwise equal to 59520d7's), which a
machine whose digest differs must match to 1e-6 relative: rounding moves
them by ~1e-12, a changed trajectory by far more. A change of the env's
physics or observation needs both tables anew (say so in the commit).
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

# the GMR of tests/envs/test_base_policies.py: a = [0, 0, −20 µm] + B·f, B = diag(−g, −g, g)
_A_FREE, _GAIN = np.array([0.0, 0.0, -20e-6]), 1e-5


def _linear_gmr():
    from precise_insert.policies.gmr import GmrPolicy

    B = np.diag([-_GAIN, -_GAIN, _GAIN])
    cov = np.block([[B @ B.T + 1e-14 * np.eye(3), B], [B.T, np.eye(3)]])
    return GmrPolicy.from_mixture(weights=[1.0], means=[np.concatenate([_A_FREE, np.zeros(3)])],
                                  covariances=[cov], dim_a=3)


def _insertion(**settings):
    from precise_insert.configs.envs import InsertionEnvConfig
    from precise_insert.envs.insertion import InsertionEnv

    gmr = _linear_gmr() if settings.get("base_policy") == "gmr" else None
    return InsertionEnv(InsertionEnvConfig(**settings), gmr_policy=gmr)


def _s002(overrides=(), **env):
    from precise_insert.envs.insertion import InsertionEnv
    from precise_insert.experiments.s002 import PAPER_TASK, paper_env_config

    return InsertionEnv(paper_env_config([*PAPER_TASK, *overrides], env=env))


def _discrete(**settings):
    from precise_insert.configs.envs import DiscreteEnvConfig
    from precise_insert.envs.discrete import DiscreteInsertionEnv

    return DiscreteInsertionEnv(DiscreteEnvConfig(**settings))


SENSED = "estimation.wrench_source=sensed"
NEAR = ["robot.standoff=5e-5", "insertion_depth=3e-4"]  # the stage cases touch within ~5 steps
# name: (env factory, reset seeds, steps per episode at most)
CASES = {
    "blend_frame_insert": (lambda: _insertion(max_episode_steps=6), (3, 8), 6),
    "blend_no_decay_estimated": (lambda: _insertion(max_episode_steps=5, scenario_overrides=[
        "controller.blend.decay=false", "estimation.wrench_source=estimated"]), (5,), 5),
    "blend_s002_start_above_goal": (lambda: _s002(max_episode_steps=6), (2, 7), 6),
    "blend_s002_start_above_goal_sensed": (lambda: _s002([SENSED], max_episode_steps=4), (4,), 4),
    "hybrid_shaft_bearing": (lambda: _insertion(base_policy="hybrid", max_episode_steps=8),
                             (1, 6), 8),
    "gmr_pin_header_sensed": (lambda: _insertion(base_policy="gmr", max_episode_steps=12,
                                                 scenario_overrides=[SENSED, *NEAR]), (2,), 12),
    "discrete_micro_peg": (lambda: _discrete(max_episode_steps=8, scenario_overrides=NEAR),
                           (1, 9), 8),
    "discrete_micro_peg_pose_reward_modulated": (
        lambda: _discrete(max_episode_steps=7, reward="pose", scenario_overrides=NEAR), (3,), 7),
}


def _feed(h, value) -> None:
    """Hash ``value`` with its type and shape, so that no two layouts collide."""
    if isinstance(value, dict):
        for key in sorted(value):
            h.update(f"<{key}>".encode())
            _feed(h, value[key])
    elif isinstance(value, str):
        h.update(b"s" + value.encode())
    elif value is None:
        h.update(b"N")
    else:
        a = np.asarray(value)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())


def fingerprint(name: str) -> tuple[str, int, tuple[float, float, float]]:
    """(sha256 hex of the case's episodes, steps taken, (Σ reward, Σ ‖(q, v)‖, Σ obs))."""
    make, seeds, steps = CASES[name]
    env = make()
    h = hashlib.sha256()
    plant = env.sim.handles.plant
    taken = 0
    sums = np.zeros(3)

    def plant_state():
        return plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(env.sim.context))

    for seed in seeds:
        rng = np.random.default_rng(seed)
        obs, info = env.reset(seed=seed)
        _feed(h, {"obs": obs, "info": info, "x": plant_state()})
        for _ in range(steps):
            if hasattr(env.action_space, "n"):
                action = int(rng.integers(env.action_space.n))
            else:
                action = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            taken += 1
            x = plant_state()
            _feed(h, {"obs": obs, "r": reward, "te": terminated, "tr": truncated, "info": info,
                      "x": x})
            sums += (float(reward), float(np.linalg.norm(x)),
                     float(np.sum(np.asarray(obs, dtype=float))))
            if terminated or truncated:
                break
    env.close()
    return h.hexdigest(), taken, tuple(float(v) for v in sums)


RECORDED = {
    "blend_frame_insert":
        ("5c2b816bef7181e3bb32f8a167557ee56bae2a5b1173193a6631c0601890aab7", 12),
    "blend_no_decay_estimated":
        ("77e7e36378cbd9f3f4202c31062a434463ea454440c944708199f3ba28f31537", 5),
    "blend_s002_start_above_goal":
        ("7a6728b74f6ac322cd321feb03ab4dbddfec2d6baa668c9dda55281beb25a878", 12),
    "blend_s002_start_above_goal_sensed":
        ("5fe2d3db02ee6a7d58ada55c78b8c6acd377a78bd263dcf631739daa6dacfb75", 4),
    "hybrid_shaft_bearing":
        ("a447ea095efceadad9f4787c939a2714a0e74235d914ea50b089fa21c16612a0", 16),
    "gmr_pin_header_sensed":
        ("5d041edc5e8c7fd5c8147f092f1211c45257dfe36042da63963f7d5fba67c4e7", 12),
    "discrete_micro_peg":
        ("fb27b8356dd791072cdd53a989c40f32ce55d998ffe19c14e1499b02d23ef4f7", 15),
    "discrete_micro_peg_pose_reward_modulated":
        ("60ace0d0fc1ce1893fe5b03701ef8221f16d216d6049eef6fea5bbd7f868abe1", 7),
}


SUMS = {  # (Σ reward, Σ ‖(q, v)‖, Σ obs) printed beside the digests above (same episodes)
    "blend_frame_insert": (-12.0, 43.41842309274785, -2.6809480759548023),
    "blend_no_decay_estimated": (-5.0, 18.141855755800485, -1.6309216722729616),
    "blend_s002_start_above_goal": (-12.0, 42.292770626371855, -32.838280748343095),
    "blend_s002_start_above_goal_sensed": (-4.0, 14.197830795305356, -10.744698305297788),
    "hybrid_shaft_bearing": (85.0, 58.27193565235752, 25.56259147272749),
    "gmr_pin_header_sensed": (-12.0, 0.16475695702370893, -0.4668546413486183),
    "discrete_micro_peg": (3.211005776741248, 0.33091765019610214, 0.8377838628657628),
    "discrete_micro_peg_pose_reward_modulated": (-0.12714287719471373, 0.10934905021335346,
                                                 0.02404973903321661),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_env_trajectory_matches_the_recorded_fingerprint(name):
    digest, taken, sums = fingerprint(name)
    want, want_steps = RECORDED[name]
    assert taken == want_steps, f"{name}: {taken} steps, recorded {want_steps}"
    if digest == want:
        return
    np.testing.assert_allclose(sums, SUMS[name], rtol=1e-6, err_msg=(
        f"{name}: the seeded episodes changed (sha256 {digest}, recorded {want}, and the sums "
        "(reward, |(q, v)|, obs) differ beyond rounding); the env's trajectory is no longer "
        "the base commit's"))


if __name__ == "__main__":
    for case in CASES:
        digest, steps, sums = fingerprint(case)
        print(f'    "{case}":\n        ("{digest}", {steps}), {sums!r}', flush=True)
