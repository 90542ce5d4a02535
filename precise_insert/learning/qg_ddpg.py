"""Qgraph-bounded DDPG with zero actions (seed 004 §III-C) on the core's TD3/DDPG.

DDPG is :class:`~precise_insert.learning.td3.DDPG` (one critic, no target smoothing, no delay).
QG-DDPG adds the data graph (:class:`~precise_insert.learning.qgraph.QGraph`):
every env step goes into the graph (``add_transition``) and its edge id is
stored with the transition as the replay extra ``"graph_edge"`` (a scalar
per row); the TD target is clipped to the graph's bounds through TD3's
``td_target_bounds`` hook. The graph keeps every edge ever added, so it
outlives seed 004's 300-transition replay memory.

Zero actions (a zero residual leaves the robot where it is, seed 004's
assumption for its static contact): with ``zero_actions`` each stored state
also gets a zero-action transition (s, 0, ρ, s) in the replay, with the id of
its self-loop in the graph; the time-out end of an episode (the state
reached by the last, truncated step) gets one too, so no loose end remains.
Under the sparse reward ρ is the step reward (−1); under a dense reward ρ is
the reward of the state (``next_stay_reward``: the reward of the transition
that reached it). A dense episode's first state has no known stay reward:
its graph self-loop takes the conservative ``reward_range[0]`` (still a lower
bound) and it gets no zero-action replay row (its reward would be a guess).
Zero-action rows are stored under episode id −2 − episode so that they never
count as a neighbour of the real transitions (n-step and windows stay intact).

A-priori bounds come from ``reward_range``: r_min/(1 − γ) <= Q <= r_max/(1 − γ).

Seed 004's hyperparameters (the defaults): actor and critic with two hidden
layers of 100, critic lr 1e-3 with the actor at one tenth, no target networks
(τ = 1: the target is the online net of the previous update), γ = 0.99,
training every 20 steps (a cycle) with 10 iterations; Gaussian exploration
0.1 (the paper does not state its exploration noise for DDPG).

Checkpoints keep the graph as the log of its insertions (replayed on load).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from precise_insert.learning.qgraph import QGraph
from precise_insert.learning.td3 import DDPG, DDPGConfig

__all__ = ["QGDDPG", "QGDDPGConfig", "seed004_ddpg_config"]


def seed004_ddpg_config(**kwargs) -> DDPGConfig:
    """Seed 004's DDPG settings with ``kwargs`` over them: :class:`DDPGConfig` (kept as a
    name for old callers; DDPGConfig's defaults are seed 004's).

    Raises:
        ValueError: ``kwargs`` sets one of the switches that make it DDPG.
    """
    return DDPGConfig(**kwargs)


@dataclass(frozen=True)
class QGDDPGConfig(DDPGConfig):
    """DDPG hyperparameters plus the Qgraph settings.

    Attributes:
        bounds: clip the TD target to the graph's bounds (False: plain DDPG
            that still builds the graph, e.g. to log the bounds).
        zero_actions: add zero-action self-loops and their replay rows.
        reward_range: (r_min, r_max) of the env's reward (sparse and the
            dense pose reward alike: (−1, 0)).
        dense: the reward depends on the state reached (stay reward =
            the reward of the step that reached the state); False: the
            stay reward is ``stay_reward``.
        stay_reward: ρ of the zero action under a state-independent reward.
    """

    bounds: bool = True
    zero_actions: bool = True
    reward_range: tuple[float, float] = (-1.0, 0.0)
    dense: bool = False
    stay_reward: float = -1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        lo, hi = (float(v) for v in self.reward_range)
        if not lo < hi:
            raise ValueError(f"reward_range must be (r_min, r_max), r_min < r_max, got "
                             f"{self.reward_range!r}")
        if not lo <= self.stay_reward <= hi:
            raise ValueError(f"stay_reward must lie in reward_range {self.reward_range!r}, "
                             f"got {self.stay_reward!r}")

    def new_graph(self) -> QGraph:
        """An empty graph for these settings."""
        rho = None
        if self.zero_actions:
            rho = float(self.reward_range[0]) if self.dense else float(self.stay_reward)
        return QGraph(self.gamma, tuple(float(v) for v in self.reward_range),
                      zero_action_reward=rho)


class QGDDPG(DDPG):
    """DDPG whose TD target is clipped to the Qgraph bounds (module docstring).

    Args:
        obs_dim: observation size D.
        action_low, action_high: (A,) bounds of the stored (residual) action;
            the zero action must lie inside them.
        config: :class:`QGDDPGConfig`.

    The replay buffer must have the scalar extra ``graph_edge`` (np.int64).
    """

    name = "qg-ddpg"

    def __init__(self, obs_dim, action_low, action_high, config=None) -> None:
        cfg = config or QGDDPGConfig()
        if not isinstance(cfg, QGDDPGConfig):
            raise TypeError(f"config must be a QGDDPGConfig, got {type(cfg).__name__}")
        self.graph = cfg.new_graph()
        hook = self.graph.torch_bounds_hook if cfg.bounds else None
        super().__init__(obs_dim, action_low, action_high, cfg, td_target_bounds=hook)
        self.zero_action = np.zeros_like(self.low)
        if not np.all((self.low <= 0.0) & (0.0 <= self.high)):
            raise ValueError(f"the zero action must lie in the action box, got "
                             f"{self.low!r}..{self.high!r}")
        self._log: list[list] = []  # graph insertions, for checkpoints
        self._reached_reward = float(cfg.stay_reward)

    def _add(self, episode: int, step: int, reward: float, terminated: bool) -> int:
        stay = reward if (self.cfg.dense and self.cfg.zero_actions and not terminated) else None
        edge = self.graph.add_transition(episode, step, reward, terminated, next_stay_reward=stay)
        self._log.append([episode, step, reward, terminated])
        return edge

    def store(self, buffer, obs, action, reward, next_obs, terminated, truncated, *,
              episode_id, step_in_episode) -> None:
        edge = self._add(int(episode_id), int(step_in_episode), float(reward), bool(terminated))
        buffer.add(obs, action, reward, next_obs, terminated, truncated, episode_id=episode_id,
                   step_in_episode=step_in_episode, extras={"graph_edge": np.int64(edge)})
        if self.cfg.zero_actions:
            za_id = -2 - int(episode_id)
            if not self.cfg.dense:
                self._store_stay(buffer, obs, episode_id, step_in_episode, za_id,
                                 self.cfg.stay_reward)
            elif step_in_episode > 0:  # dense: ρ = reward of the step that reached s_t
                self._store_stay(buffer, obs, episode_id, step_in_episode, za_id,
                                 self._reached_reward)
            if truncated and not terminated:  # the time-out end: no loose end
                rho = float(reward) if self.cfg.dense else self.cfg.stay_reward
                self._store_stay(buffer, next_obs, episode_id, step_in_episode + 1, za_id, rho)
        self._reached_reward = float(reward)

    def _store_stay(self, buffer, obs, episode_id, step, za_id, rho) -> None:
        edge = self.graph.zero_action_edge_at(int(episode_id), int(step))
        buffer.add(obs, self.zero_action, float(rho), obs, False, False, episode_id=za_id,
                   step_in_episode=int(step), extras={"graph_edge": np.int64(edge)})

    def config(self):
        return {"obs_dim": self.obs_dim, **asdict(self.cfg)}

    def extra_state(self):
        return {**super().extra_state(), "graph_log": self._log}

    def load_extra_state(self, state):
        super().load_extra_state(state)
        self.graph = self.cfg.new_graph()
        self._log = []
        for episode, step, reward, terminated in state["graph_log"]:
            self._add(int(episode), int(step), float(reward), bool(terminated))
        if self.td_target_bounds is not None:
            self.td_target_bounds = self.graph.torch_bounds_hook
