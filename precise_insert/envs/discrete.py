"""DiscreteInsertionEnv: seed 000's five stage actions with optional K = e^r modulation.

One step = one action of :class:`~precise_insert.controllers.discrete_actions.DiscreteActionSet`
(an increment of the stage targets [x, y, z, rx, ry]), tracked for one
policy period by the stage admittance controller. With modulation on, the
insertion step d_z is scaled by K = clip(e^r) with r the reward of the
previous step.

Diagram: the one :func:`~precise_insert.envs.learned_controller.add_learned_controller`
builds around a trained policy (:func:`~precise_insert.envs.learned_controller.add_env_wiring`:
stage admittance, wrench source, ``DiscreteStageCommand`` forming the
modulated stage targets), with an ``ActionSource`` in the policy's place
fed the action index before each advance; with another seed's reward
(``config.reward``) and modulation on, the env also feeds that reward to the
command's ``reward_measured``.

State (seed 000): s = [F_x, F_y, F_z, M_x, M_y, M_z, P_z] — the contact
wrench on the part (``scenario.estimation.wrench_source``) in W, N and N·m,
and the depth of the tip below the hole's top face, m — rescaled linearly by
``config.state_scale`` and returned as float32 in [−10, 10].

Reward (unless ``config.reward`` picks another seed's, see
:mod:`precise_insert.envs.reward_choice`): seed 000 eq 8,
``rewards.log_ratio_force_reward`` of the
radial force √(F_x² + F_y²) of the observed wrench.

Terminations: "inserted" at ``insertion_depth`` (with
``require_bottom_force`` only once F_z exceeds 0.8 N there, the paper's
criterion), "force_limit" on |f| of the true contact force above
``force_limit``, "jammed" after ``jam_steps`` pressing steps without depth
progress; truncations "time_limit" and "simulator_failure".
"""

import copy
import math

import gymnasium as gym
import numpy as np

from precise_insert.configs.envs import DiscreteEnvConfig
from precise_insert.controllers.discrete_actions import NUM_ACTIONS, DiscreteActionSet
from precise_insert.envs._core import load_env_scenario, policy_period
from precise_insert.envs.episode import JamDetector
from precise_insert.envs.learned_controller import build_env_sim
from precise_insert.envs.observation import (
    DISCRETE_OBS_CLIP,
    DISCRETE_STATE_NAMES,
    discrete_state,
    scaled_discrete_state,
)
from precise_insert.envs.reward_choice import chosen_reward, step_signals
from precise_insert.envs.spec import EpisodeLimitSpec
from precise_insert.rewards import log_ratio_force_reward

_OBS_CLIP = DISCRETE_OBS_CLIP


class DiscreteInsertionEnv(EpisodeLimitSpec, gym.Env):
    """Seed 000's discrete-action insertion on the micro stage (see module docstring).

    Args:
        config: DiscreteEnvConfig (copied, validated).
        render_mode: only None is supported.
    """

    metadata = {"render_modes": []}
    env_id = "precise_insert/DiscreteInsertion-v0"

    def __init__(self, config: DiscreteEnvConfig | None = None, *, render_mode=None) -> None:
        super().__init__()
        if config is not None and not isinstance(config, DiscreteEnvConfig):
            raise TypeError(f"config must be a DiscreteEnvConfig, got {type(config).__name__}")
        if render_mode is not None:
            raise ValueError(f"render_mode must be None, got {render_mode!r}")
        cfg = copy.deepcopy(config) if config is not None else DiscreteEnvConfig()
        self.config = cfg.validate()
        scenario = load_env_scenario(cfg.scenario, cfg.scenario_overrides)
        self.scenario = scenario
        discrete = copy.deepcopy(scenario.controller.discrete)
        discrete.modulate = cfg.modulate
        self.actions = DiscreteActionSet(discrete)
        self.policy_period = policy_period(cfg.policy_hz, scenario, "env.policy_hz")
        self._reward_fn = chosen_reward(cfg.reward, "log_ratio")
        # the command forms seed 000's eq 8 itself; another reward it is fed
        self._feed_reward = bool(cfg.modulate and self._reward_fn is not None)
        self._sim = build_env_sim(scenario=scenario, env_config=self.config,
                                  period=self.policy_period, reward_input=self._feed_reward)
        self._scale = np.asarray(cfg.state_scale, dtype=float)
        self._jam = JamDetector(cfg.jam_steps, 1e-6, cfg.jam_force)
        self.observation_space = gym.spaces.Box(-_OBS_CLIP, _OBS_CLIP, (7,), np.float32)
        self.action_space = gym.spaces.Discrete(NUM_ACTIONS)
        self._last_reward: float | None = None
        self._last_obs = np.zeros(7, np.float32)
        self._steps = 0
        self._needs_reset = True
        self.np_random, _ = gym.utils.seeding.np_random(cfg.seed)
        self._prev_depth = 0.0
        self._set_default_spec(config=self.config)

    def episode_limit(self) -> int:
        """``config.max_episode_steps``."""
        return self.config.max_episode_steps

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Name of each state entry (before division by ``state_scale``)."""
        return DISCRETE_STATE_NAMES

    @property
    def sim(self):
        """The StationSim behind this env."""
        return self._sim

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Restore the start state with a fresh pose-error draw."""
        super().reset(seed=seed)
        sim = self._sim
        sim.restore_default()
        sim.systems.start(sim.context, self.np_random)
        sim.fix("action_requested", [0.0])
        if self._feed_reward:
            sim.fix("reward_measured", [math.nan])  # step 0 reads none (K = 1)
        sim.simulator.Initialize()
        self._steps, self._last_reward, self._needs_reset = 0, None, False
        state = self._state()
        self._jam.reset(state[6])
        self._prev_depth = float(state[6])
        self._last_obs = self._scaled(state)
        return self._last_obs, {"state": state, "modulation": 1.0}

    def step(self, action):
        """Apply one of the five actions for one policy period."""
        if self._needs_reset:
            raise RuntimeError(
                "DiscreteInsertionEnv.step called before reset() or after the episode ended"
            )
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action.item()
        valid = isinstance(action, (int, np.integer)) and not isinstance(action, bool)
        if not valid or not 0 <= action < NUM_ACTIONS:
            raise ValueError(f"action must be an int in [0, {NUM_ACTIONS}), got {action!r}")
        index = int(action)
        modulation = self.actions.modulation(self._last_reward)
        sim = self._sim
        # DiscreteStageCommand moves the targets by stage_delta(index, last reward)
        sim.fix("action_requested", [float(index)])
        failure = sim.advance(self.policy_period)
        self._steps += 1
        info = {"modulation": modulation}
        if failure is not None:
            self._needs_reset = True
            info.update(truncation_reason="simulator_failure", error=failure, is_success=False)
            return self._last_obs, -1.0, False, True, info
        state = self._state()
        force = float(np.linalg.norm(sim.F_true()[3:]))
        reason = self._termination(state, force)
        if self._reward_fn is None:
            reward = float(log_ratio_force_reward(np.hypot(state[0], state[1])))
        else:
            success, d_z = reason == "inserted", state[6] - self._prev_depth
            signals = step_signals(sim, success=success, steps=self._steps, d_z=d_z)
            reward = float(self._reward_fn(signals))
        self._last_reward = reward
        if self._feed_reward:
            sim.fix("reward_measured", [reward])
        self._prev_depth = float(state[6])
        terminated = reason is not None
        truncated = not terminated and self._steps >= self.config.max_episode_steps
        self._last_obs = self._scaled(state)
        info.update(state=state, contact_force=force, is_success=reason == "inserted")
        if terminated:
            info["termination_reason"] = reason
        if truncated:
            info["truncation_reason"] = "time_limit"
        self._needs_reset = terminated or truncated
        return self._last_obs, reward, terminated, truncated, info

    # ----------------------------------------------------------------- helpers
    def _state(self) -> np.ndarray:
        """s = [F_x, F_y, F_z, M_x, M_y, M_z, P_z] (N, N·m, m)."""
        return discrete_state(self._sim.F_observed(), self._sim.depth())

    def _scaled(self, state: np.ndarray) -> np.ndarray:
        return scaled_discrete_state(state, self._scale)

    def _termination(self, state: np.ndarray, force: float) -> str | None:
        cfg = self.config
        depth = state[6]
        if force > cfg.force_limit:
            return "force_limit"
        if depth >= self.scenario.insertion_depth:
            if not cfg.require_bottom_force or state[2] > cfg.inserted_force:
                return "inserted"
        if self._jam.update(depth, force):
            return "jammed"
        return None
