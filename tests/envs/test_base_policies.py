"""GMR and hybrid base policies, and the sensed / estimated wrench sources."""

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from precise_insert.configs.envs import InsertionEnvConfig
from precise_insert.envs.insertion import InsertionEnv
from precise_insert.policies.gmr import GmrPolicy

A_FREE = np.array([0.0, 0.0, -20e-6])  # GMR step at zero force, m
GAIN = 1e-5  # m/N: d_x = -GAIN·f_x by construction of the mixture


def _linear_gmr() -> GmrPolicy:
    """One Gaussian over [a, s] whose conditional mean is a = A_FREE + B·s."""
    B = np.diag([-GAIN, -GAIN, GAIN])
    S_ss = np.eye(3)
    cov = np.block([[B @ S_ss @ B.T + 1e-14 * np.eye(3), B @ S_ss], [S_ss @ B.T, S_ss]])
    return GmrPolicy.from_mixture(
        weights=[1.0], means=[np.concatenate([A_FREE, np.zeros(3)])], covariances=[cov], dim_a=3
    )


@pytest.fixture(scope="module")
def gmr_env():
    return InsertionEnv(
        InsertionEnvConfig(base_policy="gmr", max_episode_steps=4), gmr_policy=_linear_gmr()
    )


def test_check_env_gmr(gmr_env):
    check_env(gmr_env, skip_render_check=True)


def test_gmr_step_moves_stage_target_by_base_plus_residual(gmr_env):
    _, info = gmr_env.reset(seed=0)
    assert np.allclose(info["base_action_si"], A_FREE, atol=1e-12), info["base_action_si"]
    q0 = np.array(gmr_env.sim.commands["stage_position_desired"].Eval(gmr_env.sim.context))
    residual = np.array([0.5, -1.0, 0.25])
    gmr_env.step(residual)
    q1 = np.array(gmr_env.sim.commands["stage_position_desired"].Eval(gmr_env.sim.context))
    limit = np.array(gmr_env.config.gmr_step_limit)
    expected = A_FREE + residual * limit
    assert np.allclose(q1[:3] - q0[:3], expected, atol=1e-15), f"{q1[:3] - q0[:3]} != {expected}"
    assert np.array_equal(q1[3:], q0[3:]), "rotary targets must not move"


def test_gmr_step_info_has_radial_force_realised_and_commanded_feeds(gmr_env):
    _, info = gmr_env.reset(seed=1)
    F = gmr_env.sim.F_observed()
    assert info["f_radial"] == np.hypot(F[3], F[4]), "reset info f_radial is not |(f_x, f_y)|"
    depth0 = info["depth"]
    residual = np.array([0.5, -1.0, 0.25])
    _, _, _, _, info = gmr_env.step(residual)
    limit = np.array(gmr_env.config.gmr_step_limit)
    down = -gmr_env.sim.handles.X_WH.rotation().matrix()[:, 2]  # insertion direction -z_H in W
    assert info["feed_base"] == pytest.approx(down @ A_FREE, abs=1e-18)
    assert info["feed_base"] == pytest.approx(20e-6, abs=1e-12), "A_FREE feeds 20 µm down"
    assert info["feed_commanded"] == pytest.approx(down @ (A_FREE + residual * limit), abs=1e-18)
    assert info["d_z"] == pytest.approx(info["depth"] - depth0, abs=1e-15)
    F = gmr_env.sim.F_observed()
    assert info["f_radial"] == pytest.approx(np.hypot(F[3], F[4]), abs=1e-15)


def test_hybrid_residual_is_fed_forward_as_tool_torque():
    env = InsertionEnv(InsertionEnvConfig(base_policy="hybrid", max_episode_steps=3))
    check_env(env, skip_render_check=True)
    _, info = env.reset(seed=0)
    assert np.array_equal(info["base_action"], np.zeros(2, np.float32))
    env.step(np.array([0.5, -1.0]))
    tau = np.array(env.sim.commands["F_E_E_desired"].Eval(env.sim.context))
    limit = env.scenario.controller.hybrid.residual_torque_limit
    assert np.allclose(tau, [0.5 * limit, -limit, 0, 0, 0, 0]), tau


def _pressing_env(source: str) -> InsertionEnv:
    # At the preset's own 5 ms step: since issue 24 the observers run at the plant
    # step (a 1 ms observer on the 5 ms plant was ~1.7 N off laterally here).
    overrides = [
        f"estimation.wrench_source={source}",
        "estimation.sensor.noise_enabled=false",
        "estimation.sensor.drift_enabled=false",
        "estimation.sensor.quantization_enabled=false",
        "hole.clearance=0.0001",
    ]
    return InsertionEnv(
        InsertionEnvConfig(goal_noise_std=[0.0, 0.0, 0.0], scenario_overrides=overrides)
    )


@pytest.mark.parametrize("source", ["sensed", "estimated"])
def test_wrench_sources_track_the_true_contact_force(source):
    env = _pressing_env(source)
    env.reset(seed=0)
    at_rest = env.sim.F_observed()
    assert np.all(np.abs(at_rest[3:]) < 0.05), f"{source} reads {at_rest} N before any contact"
    pressing = np.array([0.0, 0.0, -1.0])
    for _ in range(40):
        env.step(pressing)
        if np.linalg.norm(env.sim.F_true()[3:]) > 3.0:
            break
    for _ in range(3):  # let the filter settle on a steady push
        env.step(pressing)
    f_true, f_obs = env.sim.F_true()[3:], env.sim.F_observed()[3:]
    assert np.linalg.norm(f_true) > 2.0, f"no steady contact reached: {f_true}"
    err = np.linalg.norm(f_obs - f_true)
    assert err < 0.15 * np.linalg.norm(f_true) + 0.3, f"{source} {f_obs} vs true {f_true} N"


def test_sensor_noise_differs_between_episodes_and_repeats_with_the_seed():
    env = InsertionEnv(
        InsertionEnvConfig(
            goal_noise_std=[0.0, 0.0, 0.0],
            scenario_overrides=["estimation.wrench_source=sensed"],
        )
    )

    def noise_trace():
        readings = []
        for _ in range(3):
            env.step(np.zeros(3))
            readings.append(env.sim.F_observed().copy())
        return np.array(readings)

    env.reset(seed=5)
    first = noise_trace()
    env.reset()  # the next episode of the same generator
    second = noise_trace()
    env.reset(seed=5)
    again = noise_trace()
    np.testing.assert_array_equal(first, again, err_msg="same seed must give the same noise")
    assert np.max(np.abs(first - second)) > 1e-6, "two episodes repeated one noise sequence"
