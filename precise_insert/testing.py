"""Small gymnasium environments with known answers, for testing learners.

Public (``precise_insert.testing``) so that whoever adds a learner can check
it on the tasks ours are checked on; seed 004's Fig. 2 experiment
(:mod:`precise_insert.experiments.s004_fig2`) draws its data from here too.
Imports gymnasium, numpy and scipy only (no torch, nothing of the package).

* :class:`ChainEnv` — seed 004's Fig. 2 chain: ``n`` states leading to the
  terminal state 0, −1 per transition and 0 for the one into the goal, a
  continuous action in [−1, 1] that moves along the chain (a zero action
  stays, when zero actions are on).
* :class:`CueGoalEnv` — a partially observed goal task: the goal side shows
  only in the first observation. With memory the success rate is 1; any
  memoryless policy succeeds with probability at most 1/2 (proof in the
  class docstring).
* :class:`DiscreteChainEnv` — a discrete chain with the goal inside it and a
  state-dependent optimal policy (walk towards the goal), for DQfD tests.
* :class:`LinearQuadraticEnv` — a 1-D discounted linear-quadratic regulator
  whose optimal gain and value come from :func:`scipy.linalg.solve_discrete_are`,
  for NAF tests.

No environment is registered with gymnasium (no side effects at import).
Every environment draws its randomness from ``reset(seed=...)``. Actions
outside the action space raise ``ValueError``: nothing is clipped silently.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import scipy.linalg
from gymnasium import spaces


def _box_action(action: Any, space: spaces.Box) -> np.ndarray:
    a = np.asarray(action, dtype=np.float64).reshape(-1)
    if a.shape != space.shape:
        raise ValueError(
            f"action must have shape {space.shape}, got {np.shape(action)}: {action!r}"
        )
    if not np.all(np.isfinite(a)):
        raise ValueError(f"action must be finite, got {action!r}")
    if np.any(a < space.low) or np.any(a > space.high):
        raise ValueError(f"action must lie in [{space.low}, {space.high}], got {action!r}")
    return a


def _positive_int(name: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an int >= {minimum}, got {value!r}")
    return int(value)


class ChainEnv(gym.Env):
    """Seed 004's Fig. 2 chain: states ``n_states .. 1`` lead to terminal state 0.

    The action ``a`` in [−1, 1] (shape (1,)) moves one state towards the goal
    for ``a < −dead_band``, one away for ``a > dead_band`` (the far end is a
    wall: moving away there stays), and stays otherwise. With
    ``zero_actions=False`` there is no dead band: ``a < 0`` moves towards the
    goal, ``a >= 0`` away, so no action leaves an inner state unchanged.

    Reward: 0 for the transition into the goal, −1 for every other one
    (seed 004's sparse reward; it makes Q(1→0) = 0, as the paper states).
    Observation: ``[state / n_states]`` (float32, shape (1,)). The episode
    terminates at state 0 and is truncated after ``max_episode_steps``.
    ``info["state"]`` is the state index; with zero actions
    ``info["zero_action"]`` is the action that stays (zeros, shape (1,)).

    Known answers: walking straight to the goal from state k returns
    −(k − 1) undiscounted; :func:`chain_q_star` gives Q*.

    Args:
        n_states: number of non-terminal states (seed 004: 100).
        zero_actions: whether small actions stay.
        dead_band: half-width of the staying band (only with zero actions).
        max_episode_steps: truncation limit.
        start_state: state of every reset (default ``n_states``, the far
            end); ``reset(options={"state": k})`` overrides it once.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        n_states: int = 100,
        *,
        zero_actions: bool = True,
        dead_band: float = 1.0 / 3.0,
        max_episode_steps: int | None = None,
        start_state: int | None = None,
    ) -> None:
        self.n_states = _positive_int("n_states", n_states)
        if not 0.0 < dead_band < 1.0:
            raise ValueError(f"dead_band must lie in (0, 1), got {dead_band!r}")
        self.zero_actions = bool(zero_actions)
        self.dead_band = float(dead_band)
        limit = 4 * self.n_states if max_episode_steps is None else max_episode_steps
        self.max_episode_steps = _positive_int("max_episode_steps", limit)
        start = self.n_states if start_state is None else start_state
        self.start_state = self._check_state(start)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._state = self.start_state
        self._t = 0

    def _check_state(self, k: Any) -> int:
        is_int = isinstance(k, (int, np.integer)) and not isinstance(k, bool)
        if not is_int or not 1 <= k <= self.n_states:
            raise ValueError(f"state must be an int in [1, {self.n_states}], got {k!r}")
        return int(k)

    def move(self, action: Any) -> int:
        """State change (−1, 0, +1) that ``action`` causes at an inner state."""
        a = float(_box_action(action, self.action_space)[0])
        if self.zero_actions:
            return -1 if a < -self.dead_band else (1 if a > self.dead_band else 0)
        return -1 if a < 0.0 else 1

    def _obs(self) -> np.ndarray:
        return np.array([self._state / self.n_states], dtype=np.float32)

    def _info(self) -> dict[str, Any]:
        info: dict[str, Any] = {"state": self._state}
        if self.zero_actions:
            info["zero_action"] = np.zeros(1, dtype=np.float32)
        return info

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        state = (options or {}).get("state", self.start_state)
        self._state = self._check_state(state)
        self._t = 0
        return self._obs(), self._info()

    def step(self, action: Any):
        if self._state == 0:
            raise ValueError("step called on a terminated episode: call reset first")
        self._state = min(self.n_states, self._state + self.move(action))
        self._t += 1
        terminated = self._state == 0
        reward = 0.0 if terminated else -1.0
        truncated = not terminated and self._t >= self.max_episode_steps
        return self._obs(), reward, terminated, truncated, self._info()


def chain_q_star(n_states: int, gamma: float) -> dict[str, np.ndarray]:
    """Optimal Q of :class:`ChainEnv` per effective move, for states 1..n.

    With ``V*(k) = −(1 − γ^(k−1)) / (1 − γ)`` (walk to the goal):
    ``toward[k−1] = V*(k)``, ``stay[k−1] = −1 + γ V*(k)``,
    ``away[k−1] = −1 + γ V*(min(n, k + 1))``. Arrays of shape (n,).
    """
    k = np.arange(1, n_states + 1)
    v = -(1.0 - gamma ** (k - 1)) / (1.0 - gamma)
    v_away = v[np.minimum(k, n_states - 1)]
    return {"toward": v, "stay": -1.0 + gamma * v, "away": -1.0 + gamma * v_away}


def fig2_transitions(n_states: int = 100, *, zero_actions: bool) -> dict[str, np.ndarray]:
    """Seed 004 Fig. 2 data set: the chain transitions k→k−1, plus self-loops.

    Returns a dict of arrays over M transitions (M = n, or 2n with the
    zero-action self-loops): ``state`` and ``next_state`` (int, (M,)),
    ``obs`` and ``next_obs`` (float32, (M, 1), as :class:`ChainEnv` observes),
    ``action`` (float32, (M, 1): −1 moves, 0 stays), ``reward`` ((M,)),
    ``terminated`` (bool, (M,)).
    """
    n = _positive_int("n_states", n_states)
    k = np.arange(n, 0, -1)
    state, nxt, act = [k], [k - 1], [np.full(n, -1.0)]
    if zero_actions:
        state.append(k)
        nxt.append(k)
        act.append(np.zeros(n))
    s, s2 = np.concatenate(state), np.concatenate(nxt)
    return {
        "state": s,
        "next_state": s2,
        "obs": (s / n).astype(np.float32)[:, None],
        "next_obs": (s2 / n).astype(np.float32)[:, None],
        "action": np.concatenate(act).astype(np.float32)[:, None],
        "reward": np.where(s2 == 0, 0.0, -1.0),
        "terminated": s2 == 0,
    }


class CueGoalEnv(gym.Env):
    """Partially observed goal: the goal side is shown only in the first observation.

    At reset a goal side ``g`` in {−1, +1} is drawn uniformly; the position
    starts at ``x = 0``. Observation ``[x, cue]`` (float32, shape (2,)) with
    ``cue = g`` in the first observation and 0 afterwards. The first action is
    ignored (the agent reads the cue); afterwards ``x += step_size · a`` for
    ``a`` in [−1, 1]. The episode terminates when ``|x| >= 1``: reward
    ``+goal_reward`` if ``sign(x) = g``, ``−goal_reward`` otherwise; every
    other step costs ``−step_cost``. Truncated after ``max_episode_steps``.

    Analytic answers (defaults: step 0.5, goal 10, cost 0.1):

    * With memory (remember the cue, push ``a = g``): success rate 1, return
      ``−2·0.1 + 10 = 9.8``.
    * Any memoryless policy ``π(a | obs)``: after the ignored first step the
      observations are ``[x, 0]`` whatever ``g`` is, so the law of the
      trajectory does not depend on ``g``; an end is the right one with
      probability 1/2. Success rate ``<= 1/2`` (equality for going straight
      to either end), expected terminal reward 0, best expected return
      ``−0.2`` (end as soon as possible).

    ``info["goal"]`` holds ``g`` and, at the end, ``info["success"]``.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        *,
        step_size: float = 0.5,
        goal_reward: float = 10.0,
        step_cost: float = 0.1,
        max_episode_steps: int = 10,
    ) -> None:
        if not 0.0 < step_size <= 1.0:
            raise ValueError(f"step_size must lie in (0, 1], got {step_size!r}")
        if not goal_reward > 0.0:
            raise ValueError(f"goal_reward must be > 0, got {goal_reward!r}")
        if not step_cost >= 0.0:
            raise ValueError(f"step_cost must be >= 0, got {step_cost!r}")
        self.step_size, self.goal_reward, self.step_cost = step_size, goal_reward, step_cost
        self.max_episode_steps = _positive_int("max_episode_steps", max_episode_steps, 2)
        self.observation_space = spaces.Box(
            np.array([-1.0 - step_size, -1.0], np.float32),
            np.array([1.0 + step_size, 1.0], np.float32),
            dtype=np.float32,
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._goal, self._x, self._t = 1, 0.0, 0

    def optimal_return(self) -> float:
        """Return of the remembering policy (push towards the cue)."""
        n_moves = math.ceil(1.0 / self.step_size - 1e-12)
        return -self.step_cost * n_moves + self.goal_reward

    def best_memoryless_return(self) -> float:
        """Highest expected return of any memoryless policy (see class docstring)."""
        return -self.step_cost * math.ceil(1.0 / self.step_size - 1e-12)

    def _obs(self) -> np.ndarray:
        cue = float(self._goal) if self._t == 0 else 0.0
        return np.array([self._x, cue], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        goal = (options or {}).get("goal")
        if goal is None:
            goal = 1 if self.np_random.random() < 0.5 else -1
        if goal not in (-1, 1):
            raise ValueError(f"options['goal'] must be -1 or +1, got {goal!r}")
        self._goal, self._x, self._t = int(goal), 0.0, 0
        return self._obs(), {"goal": self._goal}

    def step(self, action: Any):
        a = float(_box_action(action, self.action_space)[0])
        if abs(self._x) >= 1.0:
            raise ValueError("step called on a terminated episode: call reset first")
        if self._t > 0:
            self._x += self.step_size * a
        self._t += 1
        info: dict[str, Any] = {"goal": self._goal}
        terminated = abs(self._x) >= 1.0 - 1e-12
        if terminated:
            success = (self._x > 0) == (self._goal > 0)
            reward = self.goal_reward if success else -self.goal_reward
            info["success"] = success
        else:
            reward = -self.step_cost
        truncated = not terminated and self._t >= self.max_episode_steps
        if truncated:
            info["success"] = False
        return self._obs(), reward, terminated, truncated, info


class DiscreteChainEnv(gym.Env):
    """Discrete chain MDP with the goal inside it: the optimal action depends on the state.

    States ``0 .. n_states−1``; the goal state ``goal`` is terminal. Action 0
    moves left, 1 moves right (the ends are walls). Reward 0 for the step into
    the goal, −1 for every other step. Observation: one-hot of the state
    (float32, shape (n_states,)). Resets start uniformly among the non-goal
    states (``reset(options={"state": s})`` picks one). Truncated after
    ``max_episode_steps``. ``info["state"]`` is the state index.

    Known answers: :meth:`optimal_action` (towards the goal) and
    :meth:`q_star` (closed form, see there).
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, n_states: int = 8, goal: int = 5, *, max_episode_steps: int = 50) -> None:
        self.n_states = _positive_int("n_states", n_states, 2)
        if isinstance(goal, bool) or not isinstance(goal, (int, np.integer)):
            raise ValueError(f"goal must be an int, got {goal!r}")
        if not 0 <= goal < self.n_states:
            raise ValueError(f"goal must lie in [0, {self.n_states}), got {goal!r}")
        self.goal = int(goal)
        self.max_episode_steps = _positive_int("max_episode_steps", max_episode_steps)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(self.n_states,), dtype=np.float32)
        self.action_space = spaces.Discrete(2)
        self._state, self._t = 0 if self.goal else 1, 0

    def optimal_action(self, state: int) -> int:
        """0 (left) above the goal, 1 (right) below it."""
        return 0 if state > self.goal else 1

    def q_star(self, gamma: float) -> np.ndarray:
        """Optimal Q, shape (n_states, 2); the goal row is 0.

        With ``d`` steps from the state to the goal, ``V*(d) = −(1 − γ^(d−1))/(1 − γ)``
        (0 for d = 1). A move towards the goal is worth ``V*(d)``; a move away
        (or into a wall) is worth ``−1 + γ V*(d')`` with ``d'`` the distance
        after it.
        """
        def v(d: int) -> float:
            return -(1.0 - gamma ** (d - 1)) / (1.0 - gamma) if d > 0 else 0.0

        q = np.zeros((self.n_states, 2))
        for s in range(self.n_states):
            if s == self.goal:
                continue
            for a in (0, 1):
                s2 = self._next(s, a)
                q[s, a] = 0.0 if s2 == self.goal else -1.0 + gamma * v(abs(s2 - self.goal))
        return q

    def _next(self, s: int, a: int) -> int:
        return min(self.n_states - 1, max(0, s + (1 if a == 1 else -1)))

    def _obs(self) -> np.ndarray:
        obs = np.zeros(self.n_states, dtype=np.float32)
        obs[self._state] = 1.0
        return obs

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        state = (options or {}).get("state")
        if state is None:
            state = int(self.np_random.integers(self.n_states - 1))
            state += state >= self.goal
        if isinstance(state, bool) or not isinstance(state, (int, np.integer)):
            raise ValueError(f"options['state'] must be an int, got {state!r}")
        if not 0 <= state < self.n_states or state == self.goal:
            raise ValueError(f"options['state'] must be a non-goal state, got {state!r}")
        self._state, self._t = int(state), 0
        return self._obs(), {"state": self._state}

    def step(self, action: Any):
        if isinstance(action, np.ndarray) and action.shape == ():
            action = action.item()
        if isinstance(action, bool) or not isinstance(action, (int, np.integer)) or action not in (
            0,
            1,
        ):
            raise ValueError(f"action must be 0 or 1, got {action!r}")
        if self._state == self.goal:
            raise ValueError("step called on a terminated episode: call reset first")
        self._state = self._next(self._state, int(action))
        self._t += 1
        terminated = self._state == self.goal
        reward = 0.0 if terminated else -1.0
        truncated = not terminated and self._t >= self.max_episode_steps
        return self._obs(), reward, terminated, truncated, {"state": self._state}


class LinearQuadraticEnv(gym.Env):
    """1-D discounted linear-quadratic regulator.

    Dynamics ``x' = a·x + b·u``, reward ``−(q·x² + r·u²)`` (observation ``[x]``,
    action ``[u]`` with ``|u| <= u_max``, float32 arrays of shape (1,)). No
    termination (ending early would pay off with negative rewards, spoiling
    the LQR answer); truncated after ``max_episode_steps``. Resets draw
    ``x0 ~ U(−x0_max, x0_max)`` (``reset(options={"x": x0})`` sets it).

    Known answer (:meth:`lqr`): the discounted problem is the undiscounted one
    with ``(√γ a, √γ b)``, so ``P = solve_discrete_are(√γ a, √γ b, q, r)``,
    ``K = γ a b P / (r + γ b² P)``, optimal ``u = −K x``, ``V*(x) = −P x²`` and
    ``Q*(x, u) = −(q x² + r u²) − γ P (a x + b u)²``. The defaults keep
    ``|K x0| <= u_max`` so the bound on u never binds along optimal paths.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        *,
        a: float = 1.2,
        b: float = 1.0,
        q: float = 1.0,
        r: float = 0.5,
        u_max: float = 4.0,
        x0_max: float = 1.0,
        max_episode_steps: int = 100,
    ) -> None:
        named = {"a": a, "b": b, "q": q, "r": r, "u_max": u_max, "x0_max": x0_max}
        for name, val in named.items():
            if not math.isfinite(val):
                raise ValueError(f"{name} must be finite, got {val!r}")
        if b == 0.0:
            raise ValueError(f"b must be non-zero (the system must be controllable), got {b!r}")
        if q < 0.0 or r <= 0.0:
            raise ValueError(f"need q >= 0 and r > 0, got q={q!r}, r={r!r}")
        if u_max <= 0.0 or x0_max < 0.0:
            raise ValueError(f"need u_max > 0 and x0_max >= 0, got {u_max!r}, {x0_max!r}")
        self.a, self.b, self.q, self.r = float(a), float(b), float(q), float(r)
        self.x0_max = float(x0_max)
        self.max_episode_steps = _positive_int("max_episode_steps", max_episode_steps)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Box(-u_max, u_max, shape=(1,), dtype=np.float32)
        self._x, self._t = 0.0, 0

    def lqr(self, gamma: float) -> tuple[float, float]:
        """Optimal gain ``K`` (u = −K x) and value coefficient ``P`` (V* = −P x²)."""
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma must lie in (0, 1], got {gamma!r}")
        sg = math.sqrt(gamma)
        P = scipy.linalg.solve_discrete_are(
            [[sg * self.a]], [[sg * self.b]], [[self.q]], [[self.r]]
        )
        P = float(P[0, 0])
        K = gamma * self.a * self.b * P / (self.r + gamma * self.b**2 * P)
        return K, P

    def q_star(self, x: Any, u: Any, gamma: float) -> np.ndarray:
        """Optimal Q at states ``x`` and actions ``u`` (broadcast arrays)."""
        _, P = self.lqr(gamma)
        x, u = np.asarray(x, float), np.asarray(u, float)
        return -(self.q * x**2 + self.r * u**2) - gamma * P * (self.a * x + self.b * u) ** 2

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        x = (options or {}).get("x")
        if x is None:
            x = float(self.np_random.uniform(-self.x0_max, self.x0_max))
        if not math.isfinite(float(x)):
            raise ValueError(f"options['x'] must be finite, got {x!r}")
        self._x, self._t = float(x), 0
        return np.array([self._x], dtype=np.float32), {}

    def step(self, action: Any):
        u = float(_box_action(action, self.action_space)[0])
        reward = -(self.q * self._x**2 + self.r * u**2)
        self._x = self.a * self._x + self.b * u
        self._t += 1
        truncated = self._t >= self.max_episode_steps
        return np.array([self._x], dtype=np.float32), reward, False, truncated, {}
