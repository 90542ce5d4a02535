"""Scripted force-guided demonstrations (seeds 000 and 001) and their ``.npz`` format.

The demonstrators stand in for the human demonstrators of seed 000 (micro
peg, five discrete stage actions) and seed 001 (pin header, continuous stage
steps). Both read nothing but the environment's observation and info, and
both are pure state feedback on the contact force on the part, in W:

- :class:`StageStepDemonstrator` (seed 001, :class:`~precise_insert.envs.InsertionEnv`
  with base policy "gmr"): steps down while the radial force is small,
  slows and stops descending as it grows, moves laterally *along* the measured
  lateral force (the force the hole exerts on the part points away from the
  wall it presses on, so moving along it relieves it), and backs off on a
  large axial force.
- :class:`DiscreteDemonstrator` (seed 000, :class:`~precise_insert.envs.DiscreteInsertionEnv`):
  a discrete admittance over the coupled actions: each action's sign vector
  [d_x, d_y, θ_x, θ_y] is scored against the normalised wrench [F_x/F_T,
  F_y/F_T, M_x/M_T, M_y/M_T] (translate along the lateral force, rotate along
  the moment), and the best action is taken when it scores above 1, else
  action 0 (straight down). The moments dominate under the 1° start tilt, so
  it mostly removes tilt. All five actions of seed 000 descend, so it cannot
  back off.

:func:`record_demonstrations` runs a demonstrator for seeded episodes and
returns :class:`Demonstrations`: the transitions (s, a, r, s', terminated,
truncated) exactly as the environment produced and consumed them (for the
discrete env the action is the index), plus the force states and stage steps
in SI units that seed 001's GMM/GMR fits (s = [f_x, f_y, f_z] in N, a =
[d_x, d_y, d_z] in m), and metadata. :func:`save_demonstrations` writes them
atomically; :func:`load_demonstrations` validates every field and raises
ValueError naming the file and the field.

For InsertionEnv the recorded action is the residual over the env's base
policy, in units of the residual limit: ``make_demo_env`` uses a zero GMR base
(a mixture whose conditional mean is identically 0) so that the residual is
the whole stage step.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from precise_insert.atomic import write_npz_atomically

__all__ = [
    "CONTINUOUS_ENV_ID",
    "DISCRETE_ENV_ID",
    "FORMAT_VERSION",
    "DiscreteDemoParams",
    "DiscreteDemonstrator",
    "Demonstrations",
    "StageStepDemoParams",
    "StageStepDemonstrator",
    "depth_from_observation",
    "forces_from_observation",
    "load_demonstrations",
    "make_demo_env",
    "observation_names",
    "record_demonstrations",
    "save_demonstrations",
    "zero_gmr_policy",
]

FORMAT_VERSION = 1
CONTINUOUS_ENV_ID = "precise_insert/Insertion-v0"
DISCRETE_ENV_ID = "precise_insert/DiscreteInsertion-v0"
DISCRETE_STATE_NAMES = ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z", "P_z")
# Wrench entries of an InsertionEnv frame per ObservationConfig.wrench_axes
# (the order documented there: Drake order, or seed 004's [fx, fy, τx, τy]).
_WRENCH_NAMES = {
    "all": ("tau_x", "tau_y", "tau_z", "f_x", "f_y", "f_z"),
    "force": ("f_x", "f_y", "f_z"),
    "xy": ("f_x", "f_y", "tau_x", "tau_y"),
}


def _positive(name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return float(value)


def _force3(force: object) -> np.ndarray:
    f = np.asarray(force, dtype=float)
    if f.shape != (3,) or not np.all(np.isfinite(f)):
        raise ValueError(f"force must be 3 finite values [f_x, f_y, f_z] in N, got {force!r}")
    return f


# ----------------------------------------------------------------------------
# demonstrators
# ----------------------------------------------------------------------------


@dataclass
class StageStepDemoParams:
    """Gains of :class:`StageStepDemonstrator` (SI units).

    Attributes:
        step_down: descent per policy step while the radial force is below
            ``radial_force_low``, m (seed 001's d_z range is [0, 400] µm).
        radial_force_low: radial force up to which it descends at full step, N.
        radial_force_high: radial force from which it stops descending, N;
            in between the descent falls linearly.
        lateral_gain: lateral step per newton of lateral force, along it, m/N.
        lateral_step_max: bound on the length of the lateral step, m.
        axial_force_backoff: axial contact force f_z on the part above which
            it backs off instead of descending, N.
        backoff_step: rise per step when backing off, m.
        approach_step: descent per step (instead of ``step_down``) while the
            tip is within the approach zone around the hole's top face, where
            first contact with the chamfers happens, m.
        approach_above: the zone starts this far above the top face, m.
        approach_below: and ends this deep below it, m.
    """

    step_down: float = 40e-6
    radial_force_low: float = 4e-3
    radial_force_high: float = 16e-3
    lateral_gain: float = 5e-4
    lateral_step_max: float = 15e-6
    axial_force_backoff: float = 0.3
    backoff_step: float = 10e-6
    approach_step: float = 15e-6
    approach_above: float = 60e-6
    approach_below: float = 150e-6

    def validate(self, prefix: str = "demonstrator") -> StageStepDemoParams:
        """Raise ValueError/TypeError naming the field; returns self."""
        for f in fields(self):
            _positive(f"{prefix}.{f.name}", getattr(self, f.name))
        if self.radial_force_high <= self.radial_force_low:
            raise ValueError(
                f"{prefix}.radial_force_high must exceed radial_force_low "
                f"{self.radial_force_low!r}, got {self.radial_force_high!r}"
            )
        return self


class StageStepDemonstrator:
    """Seed 001's scripted demonstrator: force state → stage step (see module docstring).

    Args:
        params: gains (validated, copied).
    """

    name = "stage_step_force_guided"

    def __init__(self, params: StageStepDemoParams | None = None) -> None:
        p = StageStepDemoParams() if params is None else params
        if not isinstance(p, StageStepDemoParams):
            raise TypeError(f"params must be StageStepDemoParams, got {type(p).__name__}")
        self.params = StageStepDemoParams(**asdict(p)).validate()

    def act(self, force: np.ndarray, depth: float | None = None) -> np.ndarray:
        """The stage step for one policy period.

        Args:
            force: (3,) contact force on the part [f_x, f_y, f_z] in W, N.
            depth: depth of the tip below the hole's top face, m; None (not
                observed) = no approach zone.

        Returns:
            (3,) stage target step [d_x, d_y, d_z] in W, m (d_z < 0 descends).
        """
        p = self.params
        f = _force3(force)
        f_r = math.hypot(f[0], f[1])
        span = p.radial_force_high - p.radial_force_low
        descent = min(1.0, max(0.0, (p.radial_force_high - f_r) / span))
        step = p.step_down
        if depth is not None and -p.approach_above <= depth <= p.approach_below:
            step = min(step, p.approach_step)
        d_z = p.backoff_step if f[2] > p.axial_force_backoff else -step * descent
        lateral = p.lateral_gain * f[:2]
        length = math.hypot(lateral[0], lateral[1])
        if length > p.lateral_step_max:
            lateral *= p.lateral_step_max / length
        return np.array([lateral[0], lateral[1], d_z])


# Signs of [d_x, d_y, θ_x, θ_y] of the five actions of seed 000 (the table of
# precise_insert.controllers.discrete_actions); every action also descends.
_DISCRETE_SIGNS = np.array(
    [[0, 0, 0, 0], [1, 0, -1, 0], [-1, 0, 1, 0], [0, 1, 0, -1], [0, -1, 0, 1]], dtype=float
)


@dataclass
class DiscreteDemoParams:
    """Scales of :class:`DiscreteDemonstrator` (SI units).

    Attributes:
        radial_force_threshold: lateral force that counts as one unit of
            "correct me" along x or y, N.
        moment_threshold: moment M_x or M_y that counts as one unit of
            "correct me" about x or y, N·m.
    """

    radial_force_threshold: float = 0.03
    moment_threshold: float = 5e-4

    def validate(self, prefix: str = "demonstrator") -> DiscreteDemoParams:
        """Raise ValueError/TypeError naming the field; returns self."""
        _positive(f"{prefix}.radial_force_threshold", self.radial_force_threshold)
        _positive(f"{prefix}.moment_threshold", self.moment_threshold)
        return self


class DiscreteDemonstrator:
    """Seed 000's scripted demonstrator over the five actions (see module docstring).

    Action table (seed 000, [x, y, θ_x, θ_y], each with the insertion step
    −K d_z): 0 straight down, 1 [+d_x, −θ_x], 2 [−d_x, +θ_x], 3 [+d_y, −θ_y],
    4 [−d_y, +θ_y].

    The rule is a discrete admittance: the wrench on the part, normalised as
    g = [F_x/F_T, F_y/F_T, M_x/M_T, M_y/M_T], says which way to move to relieve
    it (translate along the lateral force, rotate along the moment — a tilted
    peg is pushed back towards the hole axis by the wall it presses on). Each
    action's score is the dot product of its sign vector with g; the best
    action is taken when its score exceeds 1, otherwise action 0. Under a 1°
    start tilt the moments dominate, so it mostly corrects the tilt, which is
    what lets a 5 µm-clearance peg enter.

    Args:
        params: scales (validated, copied).
    """

    name = "discrete_force_guided"

    def __init__(self, params: DiscreteDemoParams | None = None) -> None:
        p = DiscreteDemoParams() if params is None else params
        if not isinstance(p, DiscreteDemoParams):
            raise TypeError(f"params must be DiscreteDemoParams, got {type(p).__name__}")
        self.params = DiscreteDemoParams(**asdict(p)).validate()

    def scores(self, force: np.ndarray, moment: np.ndarray | None = None) -> np.ndarray:
        """(5,) scores of the actions, dimensionless (action 0 scores 0).

        Args:
            force: (3,) contact force on the part [F_x, F_y, F_z] in W, N.
            moment: (2,) contact moment on the part [M_x, M_y] in W, N·m;
                None = not observed (zero).
        """
        f = _force3(force)
        m = np.zeros(2) if moment is None else np.asarray(moment, dtype=float)
        if m.shape != (2,) or not np.all(np.isfinite(m)):
            raise ValueError(f"moment must be 2 finite values [M_x, M_y] in N·m, got {moment!r}")
        p = self.params
        g = np.concatenate([f[:2] / p.radial_force_threshold, m / p.moment_threshold])
        return _DISCRETE_SIGNS @ g

    def act(
        self, force: np.ndarray, depth: float | None = None, moment: np.ndarray | None = None
    ) -> int:
        """The action index for the wrench on the part.

        Args:
            force: (3,) contact force on the part [F_x, F_y, F_z] in W, N.
            depth: accepted for symmetry with :class:`StageStepDemonstrator`,
                m; not used (every action descends by the same step).
            moment: (2,) contact moment [M_x, M_y] in W, N·m; None = zero.
        """
        score = self.scores(force, moment)
        best = int(np.argmax(score))
        return best if score[best] > 1.0 else 0


# ----------------------------------------------------------------------------
# environments
# ----------------------------------------------------------------------------


def zero_gmr_policy():
    """A GmrPolicy whose action is identically zero (3 actions over 3 forces).

    One Gaussian with zero mean and identity covariance: the cross-covariance
    of a and s is zero, so the GMR gain is zero and E[a | s] = 0 for every s.
    """
    from precise_insert.learning.gmm_gmr import GmrPolicy

    return GmrPolicy.from_mixture(
        weights=[1.0], means=[np.zeros(6)], covariances=[np.eye(6)], dim_a=3
    )


def make_demo_env(
    env_id: str,
    *,
    scenario: str,
    scenario_overrides: list[str] | tuple[str, ...] = (),
    max_episode_steps: int | None = None,
):
    """An environment set up for recording demonstrations on a stage scenario.

    ``CONTINUOUS_ENV_ID``: InsertionEnv with base policy "gmr" over
    :func:`zero_gmr_policy` and ``residual_limit = gmr_step_limit``, so the
    action is the whole stage step in units of the GMR step bound.
    ``DISCRETE_ENV_ID``: DiscreteInsertionEnv. Other ids raise ValueError.

    Args:
        env_id: one of the two ids above.
        scenario: scenario preset name (a stage task, e.g. pin_header, micro_peg).
        scenario_overrides: ``dotted.key=value`` assignments.
        max_episode_steps: policy steps before truncation; None = env default.
    """
    from precise_insert.configs.envs import DiscreteEnvConfig, InsertionEnvConfig
    from precise_insert.envs import make_env

    overrides = list(scenario_overrides)
    extra = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
    if env_id == CONTINUOUS_ENV_ID:
        cfg = InsertionEnvConfig(
            base_policy="gmr", scenario=scenario, scenario_overrides=overrides, **extra
        )
        cfg.residual_limit = list(cfg.gmr_step_limit)
        return make_env(env_id, cfg, gmr_policy=zero_gmr_policy())
    if env_id == DISCRETE_ENV_ID:
        return make_env(
            env_id, DiscreteEnvConfig(scenario=scenario, scenario_overrides=overrides, **extra)
        )
    raise ValueError(
        f"env_id must be {CONTINUOUS_ENV_ID!r} or {DISCRETE_ENV_ID!r} for demonstrations, "
        f"got {env_id!r}"
    )


def _is_discrete(env) -> bool:
    import gymnasium as gym

    return isinstance(env.action_space, gym.spaces.Discrete)


def observation_names(env) -> list[str]:
    """Names of the observation entries of ``env`` (InsertionEnv or DiscreteInsertionEnv).

    InsertionEnv frames: the selected wrench entries (about Eo, in W), the
    pose error ``e_x, e_y, e_z`` (P_gc − P_t, W) and ``depth``, each divided
    by its scale; with a history of h frames, ``name[t-k]``, oldest first.
    DiscreteInsertionEnv: ``F_x … P_z`` divided by ``state_scale``.
    """
    if _is_discrete(env):
        return list(DISCRETE_STATE_NAMES)
    obs = env.unwrapped.config.observation
    frame = list(_WRENCH_NAMES[obs.wrench_axes]) if obs.wrench else []
    frame += ["e_x", "e_y", "e_z"] if obs.pose_error else []
    frame += ["depth"] if obs.depth else []
    if obs.history == 1:
        return frame
    return [f"{n}[t-{obs.history - 1 - i}]" for i in range(obs.history) for n in frame]


def forces_from_observation(observation: np.ndarray, obs_config) -> np.ndarray:
    """The contact force on the part in W, N, (3,), from an InsertionEnv observation.

    Undoes the scaling of the newest frame (the last one of the history).
    Precision is that of the float32 observation; values beyond the
    observation clip saturate.

    Raises:
        ValueError: the layout holds no [f_x, f_y, f_z] (wrench off or "xy").
    """
    if not obs_config.wrench or obs_config.wrench_axes == "xy":
        raise ValueError(
            "env.observation must include the force [f_x, f_y, f_z] (wrench true, wrench_axes "
            f"'all' or 'force'), got wrench={obs_config.wrench!r}, "
            f"wrench_axes={obs_config.wrench_axes!r}"
        )
    names = _WRENCH_NAMES[obs_config.wrench_axes]
    size = len(names) + 3 * obs_config.pose_error + obs_config.depth
    frame = np.asarray(observation, dtype=float).reshape(-1)[-size:]
    start = names.index("f_x")
    return frame[start : start + 3] * obs_config.force_scale


def depth_from_observation(observation: np.ndarray, obs_config) -> float | None:
    """Depth of the tip below the hole's top face, m, from an InsertionEnv observation.

    None when the layout has no depth entry (the last entry of each frame).
    """
    if not obs_config.depth:
        return None
    return float(np.asarray(observation, dtype=float).reshape(-1)[-1]) * obs_config.position_scale


class _Adapter:
    """Reads forces from one env's observation/info and maps a demonstrator's choice."""

    def __init__(self, env, demonstrator) -> None:
        self.env = env.unwrapped
        self.discrete = _is_discrete(env)
        wanted = DiscreteDemonstrator if self.discrete else StageStepDemonstrator
        if not isinstance(demonstrator, wanted):
            raise TypeError(
                f"demonstrator for {'a discrete' if self.discrete else 'a continuous'} env must "
                f"be a {wanted.__name__}, got {type(demonstrator).__name__}"
            )
        if not self.discrete:
            cfg = self.env.config
            if cfg.base_policy != "gmr":
                raise ValueError(
                    f"env.base_policy must be 'gmr' (stage steps) for demonstrations, "
                    f"got {cfg.base_policy!r}"
                )
            forces_from_observation(np.zeros(env.observation_space.shape), cfg.observation)
            self.scale = np.asarray(cfg.residual_limit or cfg.gmr_step_limit, dtype=float)
        self.demonstrator = demonstrator

    def force(self, obs: np.ndarray, info: dict) -> np.ndarray:
        if self.discrete:
            return np.asarray(info["state"][:3], dtype=float)
        return forces_from_observation(obs, self.env.config.observation)

    def depth(self, obs: np.ndarray, info: dict) -> float | None:
        if self.discrete:
            return float(info["state"][6])
        return depth_from_observation(obs, self.env.config.observation)

    def action(self, force: np.ndarray, depth: float | None, info: dict):
        """(env action, stage step (3,) m that it commands; None for the discrete env)."""
        if self.discrete:
            moment = np.asarray(info["state"][3:5], dtype=float)
            return self.demonstrator.act(force, depth, moment=moment), None
        base = np.asarray(info["base_action_si"], dtype=float)
        step = self.demonstrator.act(force, depth)
        action = np.clip((step - base) / self.scale, -1.0, 1.0).astype(np.float32)
        return action, base + action.astype(float) * self.scale

    def discrete_step(self, index: int, info: dict) -> np.ndarray:
        """Translation [d_x, d_y, d_z] (m) the discrete env applied, with its K."""
        a = self.env.actions.action_vector(index)
        return np.array([a[0], a[1], a[2] * float(info["modulation"])])


# ----------------------------------------------------------------------------
# the container and its file format
# ----------------------------------------------------------------------------

_TRANSITION_FIELDS = (
    "observations",
    "actions",
    "rewards",
    "next_observations",
    "terminated",
    "truncated",
    "episode_index",
    "forces",
    "next_forces",
    "stage_steps",
)
_EPISODE_FIELDS = ("episode_seeds", "episode_lengths", "episode_success", "episode_end_reason")
_META_STR = (
    "env_id",
    "scenario",
    "package_version",
    "action_kind",
    "demonstrator",
    "demonstrator_params",
    "env_config",
)
_META_LIST = ("scenario_overrides", "observation_names", "action_names")
_META_INT = ("format_version", "seed")
ALL_FIELDS = _TRANSITION_FIELDS + _EPISODE_FIELDS + _META_STR + _META_LIST + _META_INT


@dataclass(frozen=True)
class Demonstrations:
    """Recorded demonstrations: N transitions over E episodes, plus metadata.

    Attributes:
        observations: s, (N, D) float32, as the env returned it.
        actions: a as the env took it: (N, A) float32 in [−1, 1] (InsertionEnv,
            units of the residual limit) or (N,) int64 (discrete index).
        rewards: r, (N,) float64.
        next_observations: s', (N, D) float32.
        terminated: (N,) bool.
        truncated: (N,) bool (bootstrap on these).
        episode_index: (N,) int64, episode of each transition, 0..E−1 in order.
        forces: contact force on the part at s, [f_x, f_y, f_z] in W, (N, 3), N.
        next_forces: the same at s', (N, 3), N.
        stage_steps: stage target step [d_x, d_y, d_z] the action commanded
            (base + residual; for the discrete env with its K), (N, 3), m.
        episode_seeds: seed of each episode's ``reset``, (E,) int64.
        episode_lengths: transitions per episode, (E,) int64, summing to N.
        episode_success: (E,) bool, the last step's ``is_success``.
        episode_end_reason: termination or truncation reason, (E,) str.
        meta: the rest, by field name: env_id, scenario, package_version,
            action_kind ("continuous" | "discrete"), demonstrator,
            demonstrator_params and env_config (JSON), scenario_overrides,
            observation_names (D), action_names (A, or 1 for an index),
            format_version, seed (of episode 0).
    """

    observations: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_observations: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    episode_index: np.ndarray
    forces: np.ndarray
    next_forces: np.ndarray
    stage_steps: np.ndarray
    episode_seeds: np.ndarray
    episode_lengths: np.ndarray
    episode_success: np.ndarray
    episode_end_reason: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def num_transitions(self) -> int:
        """N."""
        return int(self.rewards.shape[0])

    @property
    def num_episodes(self) -> int:
        """E."""
        return int(self.episode_lengths.shape[0])

    def radial_force_max(self) -> np.ndarray:
        """Largest radial force √(f_x² + f_y²) per episode over s and s', (E,), N."""
        f_r = np.maximum(
            np.hypot(self.forces[:, 0], self.forces[:, 1]),
            np.hypot(self.next_forces[:, 0], self.next_forces[:, 1]),
        )
        out = np.zeros(self.num_episodes)
        np.maximum.at(out, self.episode_index, f_r)
        return out

    def gmr_data(self) -> tuple[np.ndarray, np.ndarray]:
        """Seed 001's GMM/GMR samples: (states (N, 3) forces in N, actions (N, 3) steps in m)."""
        return self.forces.copy(), self.stage_steps.copy()

    def summary(self) -> dict[str, Any]:
        """Episodes, successes, mean steps, max radial force (N), transitions."""
        success = self.episode_success
        return {
            "env_id": self.meta["env_id"],
            "scenario": self.meta["scenario"],
            "seed": int(self.meta["seed"]),
            "episodes": self.num_episodes,
            "successes": int(success.sum()),
            "success_rate": float(success.mean()) if self.num_episodes else 0.0,
            "mean_steps": float(self.episode_lengths.mean()),
            "mean_steps_successful": (
                float(self.episode_lengths[success].mean()) if success.any() else None
            ),
            "max_radial_force_N": float(self.radial_force_max().max()),
            "transitions": self.num_transitions,
            "end_reasons": [str(r) for r in self.episode_end_reason],
        }

    def to_arrays(self) -> dict[str, np.ndarray]:
        """Every field as a numpy array, by its name in the file."""
        out = {name: getattr(self, name) for name in _TRANSITION_FIELDS + _EPISODE_FIELDS}
        for name in _META_STR:
            out[name] = np.array(str(self.meta[name]))
        for name in _META_LIST:
            out[name] = np.array([str(v) for v in self.meta[name]], dtype=str)
        for name in _META_INT:
            out[name] = np.array(int(self.meta[name]), dtype=np.int64)
        return out


def _fail(source: str, name: str, message: str) -> ValueError:
    return ValueError(f"{source}: field {name!r} {message}")


def _check(arrays: dict, source: str, name: str, kind: str, shape: tuple) -> np.ndarray:
    """One array: dtype kind ('f32', 'f64', 'i', 'b', 'U') and shape (None = any)."""
    value = np.asarray(arrays[name])
    dtype_ok = {
        "f32": value.dtype == np.float32,
        "f64": value.dtype == np.float64,
        "i": np.issubdtype(value.dtype, np.integer),
        "b": value.dtype == np.bool_,
        "U": value.dtype.kind == "U",
    }[kind]
    if not dtype_ok:
        raise _fail(source, name, f"must have dtype {kind}, got {value.dtype}")
    if len(shape) != value.ndim or any(
        s is not None and s != v for s, v in zip(shape, value.shape, strict=False)
    ):
        want = "(" + ", ".join("?" if s is None else str(s) for s in shape) + ")"
        raise _fail(source, name, f"must have shape {want}, got {value.shape}")
    if kind in ("f32", "f64") and not np.all(np.isfinite(value)):
        raise _fail(source, name, "must be finite")
    return value


def _validated(arrays: dict, source: str) -> Demonstrations:
    """Check every field and their consistency; raise ValueError naming ``source`` and field."""
    for name in ALL_FIELDS:
        if name not in arrays:
            raise ValueError(f"{source}: missing field {name!r}")
    version = _check(arrays, source, "format_version", "i", ())
    if int(version) != FORMAT_VERSION:
        raise _fail(source, "format_version", f"must be {FORMAT_VERSION}, got {int(version)}")
    kind = str(_check(arrays, source, "action_kind", "U", ()))
    if kind not in ("continuous", "discrete"):
        raise _fail(source, "action_kind", f"must be 'continuous' or 'discrete', got {kind!r}")
    n = np.asarray(arrays["rewards"]).shape[0] if np.asarray(arrays["rewards"]).ndim else -1
    if n < 1:
        raise _fail(
            source,
            "rewards",
            f"must have shape (N,) with N >= 1, got {np.shape(arrays['rewards'])}",
        )
    obs = _check(arrays, source, "observations", "f32", (n, None))
    d = obs.shape[1]
    v = {
        "observations": obs,
        "next_observations": _check(arrays, source, "next_observations", "f32", (n, d)),
    }
    if kind == "discrete":
        v["actions"] = _check(arrays, source, "actions", "i", (n,)).astype(np.int64)
        n_act = 1
    else:
        v["actions"] = _check(arrays, source, "actions", "f32", (n, None))
        n_act = v["actions"].shape[1]
    v["rewards"] = _check(arrays, source, "rewards", "f64", (n,))
    for name in ("terminated", "truncated"):
        v[name] = _check(arrays, source, name, "b", (n,))
    v["episode_index"] = _check(arrays, source, "episode_index", "i", (n,)).astype(np.int64)
    for name in ("forces", "next_forces", "stage_steps"):
        v[name] = _check(arrays, source, name, "f64", (n, 3))
    lengths = _check(arrays, source, "episode_lengths", "i", (None,)).astype(np.int64)
    e = lengths.shape[0]
    v["episode_lengths"] = lengths
    v["episode_seeds"] = _check(arrays, source, "episode_seeds", "i", (e,)).astype(np.int64)
    v["episode_success"] = _check(arrays, source, "episode_success", "b", (e,))
    v["episode_end_reason"] = _check(arrays, source, "episode_end_reason", "U", (e,))
    meta = {name: str(_check(arrays, source, name, "U", ())) for name in _META_STR}
    meta["scenario_overrides"] = [
        str(s) for s in _check(arrays, source, "scenario_overrides", "U", (None,))
    ]
    meta["observation_names"] = [
        str(s) for s in _check(arrays, source, "observation_names", "U", (d,))
    ]
    meta["action_names"] = [str(s) for s in _check(arrays, source, "action_names", "U", (n_act,))]
    meta["format_version"] = int(version)
    meta["seed"] = int(_check(arrays, source, "seed", "i", ()))
    _check_episodes(v, source)
    return Demonstrations(**v, meta=meta)


def _check_episodes(v: dict, source: str) -> None:
    """Episode bookkeeping: lengths, indices, ends, and s'_t = s_{t+1} inside episodes."""
    lengths = v["episode_lengths"]
    n = v["rewards"].shape[0]
    if np.any(lengths < 1) or int(lengths.sum()) != n:
        raise _fail(source, "episode_lengths", f"must be >= 1 and sum to N = {n}, got {lengths!r}")
    expected = np.repeat(np.arange(lengths.shape[0]), lengths)
    if not np.array_equal(v["episode_index"], expected):
        raise _fail(source, "episode_index", "must number the transitions by episode, in order")
    ends = np.cumsum(lengths) - 1
    done = v["terminated"] | v["truncated"]
    last = np.zeros(n, bool)
    last[ends] = True
    if np.any(v["terminated"] & v["truncated"]) or np.any(done[~last]):
        raise _fail(source, "terminated", "must end episodes only at their last transition")
    inner = ~last[:-1]
    obs, nxt = v["observations"], v["next_observations"]
    if not np.array_equal(nxt[:-1][inner], obs[1:][inner]):
        raise _fail(
            source, "next_observations", "must equal the next observation within an episode"
        )


def save_demonstrations(demos: Demonstrations, path: str | os.PathLike) -> Path:
    """Write ``demos`` to ``path`` (.npz, no pickles) atomically: temp file, fsync, rename.

    Returns:
        The path written.
    """
    if not isinstance(demos, Demonstrations):
        raise TypeError(f"demos must be Demonstrations, got {type(demos).__name__}")
    target = Path(path)
    if target.suffix != ".npz":
        raise ValueError(f"path must end in .npz, got {str(target)!r}")
    if not target.parent.is_dir():
        raise ValueError(f"path: directory {str(target.parent)!r} does not exist")
    arrays = demos.to_arrays()
    _validated(arrays, str(target))
    write_npz_atomically(target, arrays)
    return target


def load_demonstrations(path: str | os.PathLike) -> Demonstrations:
    """Read and validate a file written by :func:`save_demonstrations`.

    Raises:
        FileNotFoundError: no such file.
        ValueError: not an .npz archive, or a field missing, of the wrong
            dtype or shape, non-finite, or inconsistent; the message names
            the file and the field.
    """
    target = Path(path)
    try:
        with np.load(target, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
    except FileNotFoundError:
        raise
    except (OSError, ValueError, EOFError) as err:
        raise ValueError(f"{target}: not a readable .npz file ({err})") from err
    return _validated(arrays, str(target))


# ----------------------------------------------------------------------------
# recording
# ----------------------------------------------------------------------------


def _package_version() -> str:
    import precise_insert

    return str(precise_insert.__version__)


def _end_reason(info: dict) -> str:
    return str(info.get("termination_reason") or info.get("truncation_reason") or "")


def record_demonstrations(env, demonstrator, *, episodes: int, seed: int) -> Demonstrations:
    """Run ``demonstrator`` on ``env`` for ``episodes`` episodes seeded ``seed + i``.

    Args:
        env: InsertionEnv with base policy "gmr" (see :func:`make_demo_env`)
            with a :class:`StageStepDemonstrator`, or DiscreteInsertionEnv with
            a :class:`DiscreteDemonstrator`.
        demonstrator: the matching demonstrator.
        episodes: number of episodes, >= 1.
        seed: seed of the first episode's ``reset``; same seed, same arrays, bitwise.

    Returns:
        The validated Demonstrations.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    adapter = _Adapter(env, demonstrator)
    rows: dict[str, list] = {name: [] for name in _TRANSITION_FIELDS}
    ep: dict[str, list] = {name: [] for name in _EPISODE_FIELDS}
    for i in range(episodes):
        length, info = _record_episode(env, adapter, seed + i, i, rows)
        ep["episode_seeds"].append(seed + i)
        ep["episode_lengths"].append(length)
        ep["episode_success"].append(bool(info.get("is_success", False)))
        ep["episode_end_reason"].append(_end_reason(info))
    arrays = _stack(rows, ep, adapter.discrete)
    arrays.update(_metadata(env, demonstrator, adapter.discrete, seed))
    return _validated(arrays, "record_demonstrations")


def _record_episode(env, adapter: _Adapter, seed: int, index: int, rows: dict):
    obs, info = env.reset(seed=seed)
    force = adapter.force(obs, info)
    length = 0
    while True:
        action, step = adapter.action(force, adapter.depth(obs, info), info)
        next_obs, reward, terminated, truncated, info = env.step(action)
        if adapter.discrete:
            step = adapter.discrete_step(action, info)
        next_force = adapter.force(next_obs, info) if "error" not in info else force
        for name, value in (
            ("observations", obs),
            ("actions", action),
            ("rewards", reward),
            ("next_observations", next_obs),
            ("terminated", terminated),
            ("truncated", truncated),
            ("episode_index", index),
            ("forces", force),
            ("next_forces", next_force),
            ("stage_steps", step),
        ):
            rows[name].append(value)
        length += 1
        if terminated or truncated:
            return length, info
        obs, force = next_obs, next_force


def _stack(rows: dict, ep: dict, discrete: bool) -> dict[str, np.ndarray]:
    out = {
        "observations": np.asarray(rows["observations"], dtype=np.float32),
        "actions": np.asarray(rows["actions"], dtype=np.int64 if discrete else np.float32),
        "rewards": np.asarray(rows["rewards"], dtype=np.float64),
        "next_observations": np.asarray(rows["next_observations"], dtype=np.float32),
        "terminated": np.asarray(rows["terminated"], dtype=bool),
        "truncated": np.asarray(rows["truncated"], dtype=bool),
        "episode_index": np.asarray(rows["episode_index"], dtype=np.int64),
    }
    for name in ("forces", "next_forces", "stage_steps"):
        out[name] = np.asarray(rows[name], dtype=np.float64).reshape(-1, 3)
    out["episode_seeds"] = np.asarray(ep["episode_seeds"], dtype=np.int64)
    out["episode_lengths"] = np.asarray(ep["episode_lengths"], dtype=np.int64)
    out["episode_success"] = np.asarray(ep["episode_success"], dtype=bool)
    out["episode_end_reason"] = np.asarray(ep["episode_end_reason"], dtype=str)
    return out


def _metadata(env, demonstrator, discrete: bool, seed: int) -> dict[str, np.ndarray]:
    cfg = env.unwrapped.config
    env_id = DISCRETE_ENV_ID if discrete else CONTINUOUS_ENV_ID
    actions = ["action_index"] if discrete else ["d_x", "d_y", "d_z"]
    meta = {
        "env_id": np.array(env_id),
        "scenario": np.array(env.unwrapped.scenario.name),
        "package_version": np.array(_package_version()),
        "action_kind": np.array("discrete" if discrete else "continuous"),
        "demonstrator": np.array(demonstrator.name),
        "demonstrator_params": np.array(json.dumps(asdict(demonstrator.params), sort_keys=True)),
        "env_config": np.array(json.dumps(asdict(cfg), sort_keys=True)),
        "scenario_overrides": np.array(list(cfg.scenario_overrides), dtype=str),
        "observation_names": np.array(observation_names(env), dtype=str),
        "action_names": np.array(actions, dtype=str),
        "format_version": np.array(FORMAT_VERSION, dtype=np.int64),
        "seed": np.array(seed, dtype=np.int64),
    }
    return meta
