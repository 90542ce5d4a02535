"""Data graph, Qgraph lower bounds, a-priori bounds and zero actions (seed 004 §III-C).

Seed 004 (after Hoppe & Toussaint's Qgraph-bounded Q-learning) views the
replay data as a graph: stored states are nodes and transitions are edges.
Within an episode a transition's next state and the following transition's
state are the same node, so :meth:`QGraph.add_transition` keys nodes by
``(episode_id, step)``; :meth:`QGraph.add_edge` takes any hashable node keys
(a discrete toy whose states can be recognised again, for instance).

Reading chosen here (the paper gives no algorithm):

* **Graph values.** Under deterministic dynamics, every edge ``e = (u -> v)``
  with reward ``r`` has ``Q*(u, e) = r + γ V*(v)``, and ``V*(v)`` is at least the
  value of any action the data holds at ``v``. The graph value
  ``V_G(v) = max_{e' out of v} (r' + γ V_G(dst e'))`` (0 at terminal nodes) is
  therefore a lower bound on ``V*(v)``. A *loose end* (a non-terminal node
  with no outgoing edge, e.g. where an episode timed out) gets the a-priori
  lower bound ``r_min / (1 − γ)``. The lower bound on ``Q(u, e)`` is
  ``r + γ V_G(v)``; it never exceeds the true Q in a deterministic MDP.
* **Qgraph.** The subgraph whose values are exact under the completeness
  assumption (the data holds every action) is the set of edges whose target
  cannot reach a loose end: :meth:`QGraph.qgraph_mask`. On it the lower bound
  equals the exact Q of the graph MDP, and equals the true Q* wherever the
  data does hold every action from the target on.
* **A-priori bounds.** ``r_min/(1−γ) <= Q <= r_max/(1−γ)``. Knowing an edge's
  reward tightens its upper bound to ``r + γ r_max/(1−γ)`` (``r`` if it
  terminates); this holds for any dynamics with that reward.
* **Zero actions.** If a known action leaves the state unchanged with reward
  ``ρ`` (``zero_action_reward``), every non-terminal node gets a self-loop edge
  with that reward. Staying forever is then worth ``ρ/(1−γ)``, so loose ends
  disappear and time-out ends get that value (tighter than the a-priori bound
  when ``ρ > r_min``). Where staying earns a state-dependent reward (seed
  004's dense pose reward of the state reached), pass it per node
  (``next_stay_reward``). The self-loops are edges with ids of their own
  (:meth:`QGraph.zero_action_edge`) so that a learner can also train on the
  zero-action transitions, as seed 004's Fig. 2 does.

Incremental update: values only ever rise as edges arrive, and every value
held is the result of Bellman backups of valid lower bounds, so it stays a
lower bound at all times. A new edge raises its source's value; the rise is
propagated backwards over incoming edges while it exceeds ``tolerance``
(relative to the bound scale). Within an episode chain this is one pass back
over the episode when it reaches its goal, and nothing otherwise under a
sparse reward. Self-loops are solved in closed form and never propagated.

The graph outlives the replay memory: it keeps every edge ever added, and
edge ids stay valid forever.

The lower bounds are guaranteed for deterministic dynamics only (seed 004
uses them on a real, mildly stochastic robot, as an empirical choice); the
a-priori bounds hold for any dynamics. Cost (shared 2-core machine, medians):
``add_transition`` about 8 µs, a goal reached after 1000 steps one backward
pass of about 1 ms, ``bounds`` for a batch of 64 about 40 µs
(:mod:`precise_insert.benchmarks.qgraph_timing`).
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from typing import Any

import numpy as np

from precise_insert.learning.qgraph_storage import GrowingArray


def _finite_float(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return out


def _checked_args(
    gamma: Any, reward_range: Any, zero_action_reward: Any, tolerance: Any
) -> tuple[float, tuple[float, float], float | None, float]:
    """Validate QGraph's arguments (ValueError/TypeError quoting the bad value)."""
    gamma = _finite_float("gamma", gamma)
    if not 0.0 < gamma < 1.0:
        raise ValueError(f"gamma must lie in (0, 1), got {gamma!r}")
    try:
        r_min, r_max = reward_range
    except (TypeError, ValueError):
        raise TypeError(
            f"reward_range must be a pair (r_min, r_max), got {reward_range!r}"
        ) from None
    r_min = _finite_float("reward_range[0]", r_min)
    r_max = _finite_float("reward_range[1]", r_max)
    if r_min > r_max:
        raise ValueError(f"reward_range must have r_min <= r_max, got {reward_range!r}")
    if zero_action_reward is not None:
        zero_action_reward = _finite_float("zero_action_reward", zero_action_reward)
        if not r_min <= zero_action_reward <= r_max:
            raise ValueError(
                f"zero_action_reward must lie in reward_range {reward_range!r}, "
                f"got {zero_action_reward!r}"
            )
    tolerance = _finite_float("tolerance", tolerance)
    if tolerance < 0.0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance!r}")
    return gamma, (r_min, r_max), zero_action_reward, tolerance


class QGraph:
    """Data graph with Qgraph lower bounds, a-priori bounds and zero actions.

    Args:
        gamma: discount factor, 0 < γ < 1.
        reward_range: ``(r_min, r_max)``, the range of every reward (SI-free,
            the task's reward unit); rewards outside it are rejected.
        zero_action_reward: reward ``ρ`` of the zero action (a zero residual:
            the state does not change); ``None`` when no zero action is known.
            Must lie in ``reward_range``.
        tolerance: relative size below which a value rise is not propagated
            further (only matters on graphs with cycles longer than one edge).

    Raises:
        ValueError, TypeError: a bad argument, quoted.
    """

    def __init__(
        self,
        gamma: float,
        reward_range: tuple[float, float],
        zero_action_reward: float | None = None,
        *,
        tolerance: float = 1e-12,
    ) -> None:
        gamma, (r_min, r_max), zero_action_reward, tolerance = _checked_args(
            gamma, reward_range, zero_action_reward, tolerance
        )
        self.gamma = gamma
        self.reward_range = (r_min, r_max)
        self.zero_action_reward = zero_action_reward
        self.q_min = r_min / (1.0 - gamma)
        self.q_max = r_max / (1.0 - gamma)
        self._tol = tolerance * max(1.0, abs(self.q_min), abs(self.q_max))
        self._node_of: dict[Hashable, int] = {}
        # Python lists are the truth (cheap appends and scalar access in the
        # propagation loop); numpy mirrors serve the vectorised look-ups and
        # are brought up to date lazily by _sync().
        self._value: list[float] = []  # V_G per node
        self._terminal: list[bool] = []
        self._out_degree: list[int] = []  # self-loops included
        self._zero_edge: list[int] = []  # -1: none
        self._in_edges: list[list[int]] = []
        self._src: list[int] = []
        self._dst: list[int] = []
        self._reward: list[float] = []
        self._episode_steps: set[tuple[Hashable, int]] = set()
        self._np_value = GrowingArray(np.float64)
        self._np_terminal = GrowingArray(np.bool_)
        self._np_dst = GrowingArray(np.int64)
        self._np_reward = GrowingArray(np.float64)
        self._dirty: set[int] = set()  # nodes whose value rose since the last sync

    # ------------------------------------------------------------------ sizes
    @property
    def num_nodes(self) -> int:
        """Number of stored states."""
        return len(self._value)

    @property
    def num_edges(self) -> int:
        """Number of edges, zero-action self-loops included."""
        return len(self._src)

    # ------------------------------------------------------------------ adding
    def add_transition(
        self,
        episode_id: Hashable,
        step: int,
        reward: float,
        terminated: bool,
        *,
        stay_reward: float | None = None,
        next_stay_reward: float | None = None,
    ) -> int:
        """Add the transition taken at ``step`` of episode ``episode_id``.

        It goes from node ``(episode_id, step)`` to ``(episode_id, step + 1)``.

        Args:
            episode_id: any hashable episode label (an int in the replay).
            step: index of the transition within its episode, >= 0.
            reward: the reward received, within ``reward_range``.
            terminated: whether the next state is terminal (a time-out is
                not a termination: pass False and simply stop adding).
            stay_reward, next_stay_reward: reward of the zero action at this
                step's state and at the next state, where it depends on the
                state (a dense reward computed from the state reached: pass
                ``next_stay_reward=reward``); None means the constructor's
                ``zero_action_reward``. See :meth:`add_edge`.

        Returns:
            The new edge's id (int, dense from 0), to be stored with the
            transition (the replay's ``graph_edge`` field).

        Raises:
            ValueError: a step already added for this episode, a step after a
                terminal state, a reward out of range.
        """
        if isinstance(step, bool) or not isinstance(step, (int, np.integer)):
            raise TypeError(f"step must be an int, got {step!r}")
        step = int(step)
        if step < 0:
            raise ValueError(f"step must be >= 0, got {step!r}")
        key = (episode_id, step)
        if key in self._episode_steps:
            raise ValueError(f"transition {step!r} of episode {episode_id!r} was already added")
        edge = self.add_edge(
            key, (episode_id, step + 1), reward, terminated,
            source_stay_reward=stay_reward, target_stay_reward=next_stay_reward,
        )
        self._episode_steps.add(key)
        return edge

    def add_edge(
        self,
        source: Hashable,
        target: Hashable,
        reward: float,
        terminated: bool,
        *,
        source_stay_reward: float | None = None,
        target_stay_reward: float | None = None,
    ) -> int:
        """Add a transition between two nodes given by arbitrary hashable keys.

        Args:
            source: key of the state the transition starts from.
            target: key of the state it reaches (``source`` itself for a stay).
            reward: the reward received, within ``reward_range``.
            terminated: whether ``target`` is terminal.
            source_stay_reward, target_stay_reward: reward of the zero action
                (self-loop) at that node, used when the node is new (None: the
                constructor's ``zero_action_reward``); ignored at a terminal
                target. Needs zero actions to be configured.

        Returns:
            The new edge's id.

        Raises:
            ValueError: leaving a terminal node, reaching a node both as
                terminal and as non-terminal, a reward out of range, a stay
                reward without zero actions or differing from the one the node
                already has. Nothing is changed when it raises.
        """
        reward = self._checked_reward("reward", reward)
        source_stay = self._given_stay("source_stay_reward", source_stay_reward)
        target_stay = self._given_stay("target_stay_reward", target_stay_reward)
        if not isinstance(terminated, (bool, np.bool_)):
            raise TypeError(f"terminated must be a bool, got {terminated!r}")
        terminated = bool(terminated)
        u = self._node_of.get(source)
        if u is not None and self._terminal[u]:
            raise ValueError(f"node {source!r} is terminal: no transition can leave it")
        v = self._node_of.get(target)
        if v is not None and bool(self._terminal[v]) != terminated:
            was = "terminal" if self._terminal[v] else "non-terminal"
            raise ValueError(
                f"node {target!r} was reached before as {was}, now with terminated={terminated!r}"
            )
        if terminated and source == target:
            raise ValueError(f"a terminating transition cannot stay at node {source!r}")
        if source == target:
            if None not in (source_stay, target_stay) and source_stay != target_stay:
                raise ValueError(
                    f"node {source!r} given two stay rewards: {source_stay!r}, {target_stay!r}"
                )
            source_stay = target_stay = source_stay if source_stay is not None else target_stay
        self._check_stay(source, u, source_stay)
        if not terminated:
            self._check_stay(target, v, target_stay)
        default = self.zero_action_reward
        if u is None:
            u = self._new_node(
                source, terminal=False, stay=default if source_stay is None else source_stay
            )
        v = self._node_of.get(target)  # source == target: the node just made
        if v is None:
            v = self._new_node(
                target, terminal=terminated, stay=default if target_stay is None else target_stay
            )
        edge = self._new_edge(u, v, reward)
        if u == v:
            self._raise(u, reward / (1.0 - self.gamma))
        else:
            self._raise(u, reward + self.gamma * self._value[v])
        return edge

    def _checked_reward(self, name: str, value: Any) -> float:
        value = _finite_float(name, value)
        r_min, r_max = self.reward_range
        if not r_min <= value <= r_max:
            raise ValueError(
                f"{name} must lie in reward_range {self.reward_range!r}, got {value!r}"
            )
        return value

    def _given_stay(self, name: str, value: float | None) -> float | None:
        """A stay reward passed by the caller, checked (None: not given)."""
        if value is None:
            return None
        if self.zero_action_reward is None:
            raise ValueError(f"{name}={value!r} given, but no zero action is configured")
        return self._checked_reward(name, value)

    def _check_stay(self, key: Hashable, node: int | None, stay: float | None) -> None:
        """A stay reward given for an existing node must be the one it has."""
        if node is None or stay is None:
            return
        edge = self._zero_edge[node]
        if edge >= 0 and self._reward[edge] != stay:
            raise ValueError(
                f"node {key!r} already has stay reward {self._reward[edge]!r}, got {stay!r}"
            )

    def _new_node(self, key: Hashable, *, terminal: bool, stay: float | None) -> int:
        node = len(self._value)
        self._node_of[key] = node
        if terminal:
            value = 0.0
        else:
            value = self.q_min if stay is None else stay / (1.0 - self.gamma)
        self._value.append(value)
        self._terminal.append(terminal)
        self._out_degree.append(0)
        self._zero_edge.append(-1)
        self._in_edges.append([])
        if not terminal and stay is not None:
            self._zero_edge[node] = self._new_edge(node, node, stay)
        return node

    def _new_edge(self, u: int, v: int, reward: float) -> int:
        edge = len(self._src)
        self._src.append(u)
        self._dst.append(v)
        self._reward.append(reward)
        self._out_degree[u] += 1
        self._in_edges[v].append(edge)
        return edge

    def _raise(self, node: int, candidate: float) -> None:
        """Raise V_G(node) to ``candidate`` if higher and propagate backwards."""
        value, dirty = self._value, self._dirty
        if not candidate > value[node] + self._tol:
            return
        value[node] = candidate
        dirty.add(node)
        src, rew, in_edges = self._src, self._reward, self._in_edges
        gamma, tol = self.gamma, self._tol
        stack = [node]
        while stack:
            x = stack.pop()
            vx = value[x]
            for e in in_edges[x]:
                w = src[e]
                if w == x:
                    continue  # a self-loop never raises its own node above r/(1-γ)
                q = rew[e] + gamma * vx
                if q > value[w] + tol:
                    value[w] = q
                    dirty.add(w)
                    stack.append(w)

    def _sync(self) -> None:
        """Bring the numpy mirrors up to date with the lists."""
        n_nodes, n_edges = len(self._np_value), len(self._np_dst)
        if self._dirty:
            old = [x for x in self._dirty if x < n_nodes]
            if old:
                self._np_value.data[old] = [self._value[x] for x in old]
            self._dirty.clear()
        if n_nodes < len(self._value):
            self._np_value.extend(self._value[n_nodes:])
            self._np_terminal.extend(self._terminal[n_nodes:])
        if n_edges < len(self._dst):
            self._np_dst.extend(self._dst[n_edges:])
            self._np_reward.extend(self._reward[n_edges:])

    # ------------------------------------------------------------------ lookup
    def node(self, key: Hashable) -> int:
        """Dense index of the node with this key (KeyError naming it if absent)."""
        try:
            return self._node_of[key]
        except KeyError:
            raise KeyError(f"no node {key!r} in the graph") from None

    def node_value(self, key: Hashable) -> float:
        """Lower bound V_G on the state value of node ``key``."""
        return float(self._value[self.node(key)])

    def zero_action_edge(self, key: Hashable) -> int:
        """Edge id of the zero-action self-loop at node ``key``.

        Raises:
            ValueError: no zero action is configured, or the node is terminal.
        """
        edge = int(self._zero_edge[self.node(key)])
        if edge < 0:
            why = "it is terminal" if self.zero_action_reward is not None else "no zero action"
            raise ValueError(f"node {key!r} has no zero-action edge ({why})")
        return edge

    def zero_action_edge_at(self, episode_id: Hashable, step: int) -> int:
        """Zero-action self-loop at the state of ``step`` in ``episode_id``."""
        return self.zero_action_edge((episode_id, step))

    def _check_edges(self, edge_ids: Any) -> np.ndarray:
        ids = np.asarray(edge_ids)
        if ids.dtype.kind not in "iu":
            raise TypeError(f"edge_ids must be integers, got dtype {ids.dtype} ({edge_ids!r})")
        if ids.size and (ids.min() < 0 or ids.max() >= self.num_edges):
            bad = ids[(ids < 0) | (ids >= self.num_edges)]
            raise ValueError(
                f"edge_ids must lie in [0, {self.num_edges}), got {bad[:5].tolist()!r}"
            )
        return ids.astype(np.int64, copy=False)

    def bounds(self, edge_ids: Any) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds on Q(s, a) for the given edges.

        Args:
            edge_ids: integer array of any shape, ids from :meth:`add_edge`.

        Returns:
            ``(lower, upper)``, float64 arrays shaped like ``edge_ids``:
            ``lower = r + γ V_G(target)`` (``r`` for a terminating edge) and
            ``upper = r + γ r_max/(1−γ)`` (``r`` for a terminating edge).
        """
        ids = self._check_edges(edge_ids)
        self._sync()
        dst = self._np_dst.data[ids]
        reward = self._np_reward.data[ids]
        terminal = self._np_terminal.data[dst]
        lower = reward + self.gamma * self._np_value.data[dst]
        upper = np.where(terminal, reward, reward + self.gamma * self.q_max)
        return lower, upper

    def torch_bounds_hook(self, batch: Any) -> tuple[Any, Any]:
        """TD-target bounds hook for the actor-critic core (``td_target_bounds``).

        Args:
            batch: any object with an ``extras`` dict holding ``"graph_edge"``,
                an integer torch tensor of shape (B,) or (B, 1).

        Returns:
            ``(lower, upper)``, float32 tensors shaped like ``graph_edge`` on
            its device: bounds on Q(s_t, a_t), valid for the one-step and the
            n-step TD target alike (both estimate Q(s_t, a_t)). The core's TD3
            target y is (B,): store ``graph_edge`` as a scalar extra so that
            the bounds come back (B,) and never broadcast against y.
        """
        import torch

        extras = getattr(batch, "extras", None)
        if not isinstance(extras, dict) or "graph_edge" not in extras:
            raise ValueError(
                f"batch.extras must be a dict with a 'graph_edge' tensor, got {extras!r}"
            )
        edges = extras["graph_edge"]
        if not isinstance(edges, torch.Tensor):
            raise TypeError(f"batch.extras['graph_edge'] must be a tensor, got {type(edges)!r}")
        if not (edges.dim() == 1 or (edges.dim() == 2 and edges.shape[1] == 1)):
            raise ValueError(
                "batch.extras['graph_edge'] must have shape (B,) or (B, 1), "
                f"got {tuple(edges.shape)}"
            )
        lower, upper = self.bounds(edges.detach().cpu().numpy())
        as_tensor = {"dtype": torch.float32, "device": edges.device}
        return torch.as_tensor(lower, **as_tensor), torch.as_tensor(upper, **as_tensor)

    # ------------------------------------------------------------------ structure
    def qgraph_mask(self) -> np.ndarray:
        """Which edges belong to the Qgraph (values exact under completeness).

        An edge is in the Qgraph when it terminates or its target cannot reach
        a loose end (a non-terminal node without outgoing edges). Costs
        O(nodes + edges); meant for analysis and tests, not per update.

        Returns:
            Boolean array of shape (num_edges,).
        """
        n = self.num_nodes
        terminal = np.array(self._terminal, dtype=bool)
        bad = (~terminal) & (np.array(self._out_degree, dtype=np.int64) == 0)
        stack = np.flatnonzero(bad).tolist()
        src = self._src
        while stack:
            x = stack.pop()
            for e in self._in_edges[x]:
                w = src[e]
                if not bad[w]:
                    bad[w] = True
                    stack.append(w)
        assert bad.shape == (n,)
        return ~bad[np.array(self._dst, dtype=np.int64)]

    def edge_arrays(self) -> dict[str, np.ndarray]:
        """Copies of the edge table: ``source``, ``target`` (node indices),
        ``reward``, ``terminated`` (target terminal), ``zero_action`` (self-loop
        added as a zero action), each of shape (num_edges,)."""
        dst = np.array(self._dst, dtype=np.int64)
        zero = np.zeros(self.num_edges, dtype=bool)
        z = np.array(self._zero_edge, dtype=np.int64)
        zero[z[z >= 0]] = True
        return {
            "source": np.array(self._src, dtype=np.int64),
            "target": dst,
            "reward": np.array(self._reward, dtype=np.float64),
            "terminated": np.array(self._terminal, dtype=bool)[dst],
            "zero_action": zero,
        }
