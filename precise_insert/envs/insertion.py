"""InsertionEnv: continuous residual actions over a base policy (seeds 001, 002, 004).

One step = one policy period (default 15 Hz → 67 ms, i.e. 67 ticks of the
1 kHz controller). The action in [−1, 1]ⁿ is scaled by
``config.residual_limit`` and added to the base policy's action (see
:mod:`precise_insert.envs.base_policies`).

Diagram: the env's is the one :func:`~precise_insert.envs.learned_controller.add_learned_controller`
builds around a trained policy (:func:`~precise_insert.envs.learned_controller.add_env_wiring`:
controller, wrench source, the base action in ``TaskSignals``, base + residual
in ``ResidualCommand``), with an ``ActionSource`` in the policy's place: the
env fixes the scaled residual on its input before each advance. What stays
in Python is what a gym env is: the reset's generator, the observation
history, the reward, the termination checks and the info.

Observation (float32, each frame scaled by ``config.observation``, the
newest frame last when ``history`` > 1): the contact wrench on the part from
``scenario.estimation.wrench_source`` (true, sensed or EKF-estimated), in W;
the pose error P_gc − P_t to the *assumed* goal, in W; the depth of the tip.

Reward: seed 002's sparse reward, ``step_reward`` per step and
``success_reward`` on the inserting step (``rewards.sparse_reward``), and
``failure_reward`` (default ``step_reward``) on a step that ends the episode
by a failure (a termination, or with ``safety_stops="truncate"`` a truncation
named by the failure); or another seed's by ``config.reward``
(:mod:`precise_insert.envs.reward_choice`). With
``failure_remaining_step_reward`` a failure also pays that for each step it
cuts off.

Info: ``base_action`` — the base action at the returned state, in action
units (residual learners add it; physical units in ``base_action_si``);
``base_action_applied`` — the one used for the step just taken;
``depth`` (m), ``contact_force`` (|f| of the true contact force, N),
``f_radial`` (‖(f_x, f_y)‖ of the observed contact force in H's axes, N — the radial
force the seeds' rewards read; also in the reset info), ``d_z`` (axial feed
realised by the step: depth gained, m, < 0 when backing out — the feed the
fuzzy reward reads), ``is_success``, and ``termination_reason`` /
``truncation_reason`` when the episode ends (see
:mod:`precise_insert.envs.episode`). With the GMR base (stage steps) also
``feed_commanded`` and ``feed_base``: the commanded axial feed along the
insertion direction −z_H of the executed step (base + residual) and of the
base action alone, m (seed 001's a_t and a_in along the feed, for eq 26).
"""

import copy
import math

import gymnasium as gym
import numpy as np

from precise_insert.configs.envs import InsertionEnvConfig
from precise_insert.envs._core import load_env_scenario, policy_period
from precise_insert.envs.base_policies import make_base
from precise_insert.envs.episode import JamDetector, check_action, check_termination
from precise_insert.envs.learned_controller import build_env_sim
from precise_insert.envs.observation import (
    History,
    PolicyFrame,
    frame_size,
    observation_frame,
    observation_names,
)
from precise_insert.envs.reward_choice import chosen_reward, step_signals
from precise_insert.envs.spec import EpisodeLimitSpec
from precise_insert.rewards import SparseRewardParams, sparse_reward

_PAST_ANY_STEP_LIMIT = 2**31 - 1  # the step count a step-limit failure is rewarded at


class InsertionEnv(EpisodeLimitSpec, gym.Env):
    """Residual insertion environment over a Drake station (see module docstring).

    Args:
        config: InsertionEnvConfig (copied, validated).
        gmr_policy: a fitted GmrPolicy for ``base_policy="gmr"`` (else
            ``config.gmr_policy_path`` is loaded).
        render_mode: only None is supported.
    """

    metadata = {"render_modes": []}
    env_id = "precise_insert/Insertion-v0"

    def __init__(
        self, config: InsertionEnvConfig | None = None, *, gmr_policy=None, render_mode=None
    ) -> None:
        super().__init__()
        if config is not None and not isinstance(config, InsertionEnvConfig):
            raise TypeError(f"config must be an InsertionEnvConfig, got {type(config).__name__}")
        if render_mode is not None:
            raise ValueError(f"render_mode must be None, got {render_mode!r}")
        cfg = copy.deepcopy(config) if config is not None else InsertionEnvConfig()
        self.config = cfg.validate()
        scenario = load_env_scenario(cfg.scenario_name, cfg.scenario_overrides)
        self.policy_period = policy_period(cfg.policy_hz, scenario, "env.policy_hz")
        if cfg.base_policy == "blend":
            _blend_action_period(scenario, self.policy_period)
        self.scenario = scenario
        self._base = make_base(cfg, scenario, gmr_policy)
        self._sim = build_env_sim(scenario=scenario, env_config=self.config,
                                  period=self.policy_period,
                                  gmr_policy=getattr(self._base, "policy", None))
        systems = self._sim.systems
        self.policy_frame = PolicyFrame(self._sim.handles.X_WH.rotation())
        self._base.p_goal = systems.p_goal
        task_ports = systems.task.GetOutputPort
        self._base_port = task_ports("base_action_desired")
        self._error_port = task_ports("p_EG_W_estimated")
        self._reward = SparseRewardParams(step=cfg.step_reward, success=cfg.success_reward)
        self._reward.validate()
        self._failure_reward = cfg.resolved_failure_reward()
        self._reward_fn = chosen_reward(cfg.reward, "sparse")
        self._prev_depth = 0.0
        term = cfg.termination
        self._jam = JamDetector(term.jam_steps, term.jam_progress, term.jam_force)
        obs = cfg.observation
        self._history = History(obs.history)
        size = frame_size(obs) * obs.history
        self.observation_space = gym.spaces.Box(-obs.clip, obs.clip, (size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (cfg.action_size,), np.float32)
        self._steps = 0
        self._needs_reset = True
        self._last_obs = np.zeros(size, np.float32)
        self.np_random, _ = gym.utils.seeding.np_random(cfg.seed)
        self._set_default_spec(config=self.config, gmr_policy=gmr_policy)

    def episode_limit(self) -> int:
        """``config.max_episode_steps``."""
        return self.config.max_episode_steps

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Name of each observation entry (before scaling); ``name[t-k]`` with a history."""
        return tuple(observation_names(self.config.observation))

    @property
    def reward_function(self):
        """The reward callable chosen by ``config.reward`` (None = seed 002's sparse reward)."""
        return self._reward_fn

    @property
    def sim(self):
        """The StationSim (diagram, simulator, handles) behind this env."""
        return self._sim

    @property
    def p_goal(self) -> np.ndarray:
        """True goal position P_g of this episode, (3,) m in W (a copy).

        The policy sees ``info["goal_assumed"]`` (P_g plus the goal noise);
        experiments use the true goal to measure the goal error P_gc − P_g.
        """
        return self._base.p_goal.copy()

    @property
    def base_policy(self):
        """The base policy (:mod:`precise_insert.envs.base_policies`): its ``limit``, goals."""
        return self._base

    # ----------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Restore the start state, draw a new pose error and assumed goal.

        Returns:
            (observation, info) with ``info["base_action"]``.
        """
        super().reset(seed=seed)
        sim = self._sim
        sim.restore_default()
        start = sim.systems.start(sim.context, self.np_random)
        self._base.p_goal_assumed = start["goal_assumed"]
        sim.fix("action_requested", np.zeros(self.action_space.shape[0]))
        sim.simulator.Initialize()
        self._steps = 0
        self._needs_reset = False
        depth = sim.depth()
        self._jam.reset(depth)
        self._prev_depth = depth
        obs = self._history.reset(self._frame(depth))
        self._last_obs = obs
        base = self._base_action()
        info = {
            "base_action": self._policy_base(base),
            "base_action_si": base,
            "depth": depth,
            "f_radial": self._radial_force(),
            "goal_assumed": self._base.p_goal_assumed.copy(),
        }
        self._pending_base = base
        return obs, info

    def step(self, action):
        """Apply base + residual for one policy period; see the module docstring."""
        if self._needs_reset:
            raise RuntimeError("InsertionEnv.step called before reset() or after the episode ended")
        residual = check_action(action, self.action_space.shape[0])
        sim, base = self._sim, self._pending_base
        sim.fix("action_requested", residual * self._base.limit)  # ResidualCommand adds base
        failure = sim.advance(self.policy_period)
        self._steps += 1
        info = {"base_action_applied": self._policy_base(base)}
        feeds = self._base.axial_feeds(sim, base, residual)
        if failure is not None:
            self._needs_reset = True
            info.update(truncation_reason="simulator_failure", error=failure, is_success=False)
            info["base_action"] = np.zeros(self.action_space.shape, np.float32)
            return self._last_obs, float(self._reward.step), False, True, info
        X_HE, F_true = sim.X_HE(), sim.F_true()
        depth = float(-X_HE.translation()[2])
        force = float(np.linalg.norm(F_true[3:]))
        f_radial = self._radial_force()
        term = self.config.termination
        reason = check_termination(
            X_HE=X_HE,
            F_true=F_true,
            insertion_depth=self.scenario.insertion_depth,
            force_limit=term.force_limit,
            workspace_radius=term.workspace_radius,
            workspace_height=term.workspace_height,
            jammed=self._jam.update(depth, force),
            radial_force=f_radial,
            radial_force_limit=term.radial_force_limit,
            bore_half_width=self.scenario.peg.radius + self.scenario.hole.clearance,
        )
        if reason is None and term.step_limit_failure and (
                self._steps >= self.config.max_episode_steps):
            reason = "step_limit"
        success = reason == "inserted"
        failed = reason is not None and not success
        d_z = depth - self._prev_depth
        if self._reward_fn is None:
            reward = self._failure_reward if failed else float(sparse_reward(success, self._reward))
        else:
            # a step-limit failure is rewarded as a step past any step limit (seed 001 eq 21:
            # k > k_max gives -1, whatever the reward's own k_max; rewards that ignore k give
            # their usual value)
            k = _PAST_ANY_STEP_LIMIT if reason == "step_limit" else self._steps
            signals = step_signals(sim, success=success, steps=k, d_z=d_z)
            reward = float(self._reward_fn(signals))
        rest = self.config.failure_remaining_step_reward
        if failed and rest is not None:  # the steps the stop cuts off, at the given rate
            reward += rest * max(self.config.max_episode_steps - self._steps, 0)
        self._prev_depth = depth
        stop = failed and self.config.safety_stops == "truncate"
        terminated = reason is not None and not stop
        truncated = stop or (not terminated and self._steps >= self.config.max_episode_steps)
        obs = self._history.push(self._frame(depth))
        self._last_obs = obs
        next_base = self._base_action()
        self._pending_base = next_base
        info.update(
            base_action=self._policy_base(next_base),
            base_action_si=next_base,
            depth=depth,
            contact_force=force,
            f_radial=f_radial,
            d_z=d_z,
            is_success=success,
        )
        if feeds is not None:
            info.update(feed_commanded=feeds[0], feed_base=feeds[1])
        if terminated:
            info["termination_reason"] = reason
        if truncated:
            info["truncation_reason"] = reason if stop else "time_limit"
        self._needs_reset = terminated or truncated
        return obs, reward, terminated, truncated, info

    # ----------------------------------------------------------------- helpers
    def _base_action(self) -> np.ndarray:
        """The base action at the current state, SI (TaskSignals' ``base_action_desired``)."""
        return np.array(self._sim.eval(self._base_port), dtype=float)

    def _policy_base(self, base: np.ndarray) -> np.ndarray:
        """The base action as the policy sees it: in units of the limit, the blend's step in H."""
        if self.config.base_policy == "blend":
            base = self.policy_frame.to_H(base)
        return self._base.normalised(base)

    def _radial_force(self) -> float:
        """‖(f_x, f_y)‖ of the observed contact force in H's axes, N (radial to the hole axis)."""
        F = self.policy_frame.wrench_to_H(self._sim.F_observed())
        return math.hypot(F[3], F[4])

    def _frame(self, depth: float) -> np.ndarray:
        cfg = self.config.observation
        frame = self.policy_frame
        wrench = frame.wrench_to_H(self._sim.F_observed()) if cfg.wrench else np.zeros(6)
        error = frame.to_H(np.array(self._sim.eval(self._error_port), dtype=float))  # m
        return observation_frame(cfg, wrench, error, depth)


def _blend_action_period(scenario, period: float) -> None:
    """Fill ``controller.blend.action_period`` of the env's own scenario with ``period``.

    An explicit value must equal the env's policy period (else λ would not
    step with the actions).

    Raises:
        ValueError: an explicit ``action_period`` differs from ``period``.
    """
    blend = scenario.controller.blend
    if blend.action_period == 0.0:
        blend.action_period = period
    elif abs(blend.action_period - period) > 1e-9:
        raise ValueError(
            f"controller.blend.action_period must be 0 (the env's policy period) or equal "
            f"the policy period {period!r} s, got {blend.action_period!r}"
        )
