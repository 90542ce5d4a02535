"""The shared off-policy core: seeding, the collect → store → update loop, targets, evaluation.

An algorithm subclasses :class:`OffPolicyLearner` and writes its networks,
``act`` and ``update`` (the losses) only; :class:`OffPolicyTrainer` owns the
rest: episodes and their seeds, residual actions, the replay buffer,
``learning_starts`` / ``train_freq`` / ``gradient_steps``, β annealing of
prioritized replay, target networks (hard copies every τ updates, or Polyak
averaging), periodic evaluation on fixed seeds, callbacks, ``progress.csv``
and checkpoints (:mod:`precise_insert.learning.checkpoint`).

Seeding: :func:`seed_everything` fixes torch's global generator and returns
the numpy generators of the run; episode k resets the env with
``episode_seed(seed, k)`` and evaluation episode j with ``eval_seed(seed, j)``,
so the env's draws follow from the seed and the episode counter. With the
same seed two runs give bitwise-identical weights and logs on CPU.

Residual learners: with ``LoopConfig.base_in_obs`` the learner sees the
observation with ``info["base_action"]`` appended; with ``residual_add`` the
core sends base + residual to the env (for envs whose action is the full
action). Either way the replay stores the learner's action, the residual.

Checkpoints are written at the first episode end after every
``checkpoint_every`` steps (an episode in progress lives in the simulator,
which is not saved), so a run killed between checkpoints loses at most the
steps since the last one: one checkpoint interval plus the rest of the
episode in which it fell due.
"""

from __future__ import annotations

import abc
import math
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch
from torch import nn

from precise_insert.learning.replay import Batch, ReplayBuffer
from precise_insert.learning.rollout import LearnerPolicy, evaluate, radial_force_default

__all__ = [
    "LinearSchedule",
    "LoopConfig",
    "NonFiniteLossError",
    "OffPolicyLearner",
    "OffPolicyTrainer",
    "TargetSpec",
    "UpdateResult",
    "episode_seed",
    "eval_seed",
    "eval_seeds",
    "evaluate_policy",
    "radial_force_default",
    "seed_everything",
]


class NonFiniteLossError(ValueError):
    """A loss became NaN or infinite: training stops, the last checkpoint stays intact."""


def episode_seed(seed: int, episode: int) -> int:
    """Reset seed of training episode ``episode`` of a run seeded ``seed``."""
    return int(np.random.SeedSequence([seed, 1, episode]).generate_state(1)[0])


def eval_seed(seed: int, episode: int) -> int:
    """Reset seed of evaluation episode ``episode`` (the same at every evaluation)."""
    return int(np.random.SeedSequence([seed, 2, episode]).generate_state(1)[0])


@dataclass
class Seeds:
    """The generators of one run: actions/exploration and replay sampling."""

    seed: int
    action_rng: np.random.Generator
    buffer_rng: np.random.Generator


def seed_everything(seed: int) -> Seeds:
    """Seed torch's global generator with ``seed``; return the run's numpy generators."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    torch.manual_seed(int(seed))
    a, b = np.random.SeedSequence([int(seed), 0]).spawn(2)
    return Seeds(int(seed), np.random.default_rng(a), np.random.default_rng(b))


@dataclass(frozen=True)
class LinearSchedule:
    """Value going linearly from ``start`` to ``end`` over ``steps`` steps, then constant."""

    start: float
    end: float
    steps: int

    def __call__(self, step: int) -> float:
        if self.steps <= 0:
            return self.end
        frac = min(max(step / self.steps, 0.0), 1.0)
        return self.start + frac * (self.end - self.start)


@dataclass(frozen=True)
class TargetSpec:
    """Target-network update: ``kind`` "hard" (copy every ``period`` updates) or "polyak" (τ)."""

    kind: str = "polyak"
    tau: float = 0.005
    period: int = 1

    def __post_init__(self) -> None:
        if self.kind not in ("hard", "polyak"):
            raise ValueError(f"target kind must be 'hard' or 'polyak', got {self.kind!r}")
        if self.kind == "polyak" and not 0.0 < self.tau <= 1.0:
            raise ValueError(f"target tau must lie in (0, 1], got {self.tau!r}")
        if self.kind == "hard" and self.period < 1:
            raise ValueError(f"target period must be >= 1, got {self.period!r}")


@torch.no_grad()
def update_targets(pairs: Sequence[tuple[nn.Module, nn.Module]], spec: TargetSpec, count: int):
    """Apply ``spec`` after target-update opportunity number ``count`` (1-based)."""
    if spec.kind == "hard":
        if count % spec.period == 0:
            for online, target in pairs:
                target.load_state_dict(online.state_dict())
        return
    for online, target in pairs:
        params, targets = list(online.parameters()), list(target.parameters())
        if len(params) != len(targets):
            raise ValueError("online and target networks have different parameter lists")
        torch._foreach_mul_(targets, 1.0 - spec.tau)  # θ' ← (1 − τ) θ' + τ θ, fused
        torch._foreach_add_(targets, params, alpha=spec.tau)
        for b, tb in zip(online.buffers(), target.buffers(), strict=True):
            tb.copy_(b)


@dataclass
class UpdateResult:
    """One gradient step's outcome: named scalar losses, TD errors for PER (B,)."""

    losses: dict[str, float]
    td_errors: np.ndarray | None = None
    update_targets: bool = True


class OffPolicyLearner(abc.ABC):
    """What an algorithm writes: networks, ``act`` and ``update``.

    Attributes:
        name: algorithm name (checkpoints refuse another algorithm's).
        gamma: discount γ (also the n-step discount of the sampler).
        n_step: n of the sampled n-step fields.
        seq_len: window length L for recurrent nets, None = feed-forward.
        target: the target-network update rule.
    """

    name: ClassVar[str] = "learner"
    gamma: float = 0.99
    n_step: int = 1
    seq_len: int | None = None
    target: TargetSpec = TargetSpec()

    @abc.abstractmethod
    def act(
        self, obs: np.ndarray, *, explore: bool, step: int, rng: np.random.Generator
    ) -> np.ndarray:
        """Action at ``obs`` ((D,), or the (T ≤ L, D) episode history when ``seq_len``)."""

    @abc.abstractmethod
    def update(self, batch: Batch) -> UpdateResult:
        """One gradient step on ``batch``."""

    def target_pairs(self) -> list[tuple[nn.Module, nn.Module]]:
        """(online, target) module pairs updated by :attr:`target`."""
        return []

    def modules(self) -> dict[str, Any]:
        """Name → nn.Module or optimizer whose ``state_dict`` a checkpoint keeps."""
        return {}

    def config(self) -> dict[str, Any]:
        """JSON-able hyperparameters (kept in checkpoints)."""
        return {}

    def start_episode(self, info: dict | None = None) -> None:  # noqa: B027 - optional hook
        """Called before each episode with the reset info (exploration state, e.g. NAF's
        adaptive noise and its r^in builder)."""

    def observe(self, action: np.ndarray, reward: float, info: dict) -> None:  # noqa: B027
        """Called after each env step with the stored action, the reward and the info."""

    def store(
        self, buffer: ReplayBuffer, obs: np.ndarray, action: np.ndarray, reward: float,
        next_obs: np.ndarray, terminated: bool, truncated: bool, *, episode_id: int,
        step_in_episode: int,
    ) -> None:
        """Store one env step in ``buffer`` (override to add extras or extra transitions,
        e.g. seed 004's graph edge ids and zero-action self-loops)."""
        buffer.add(obs, action, reward, next_obs, terminated, truncated,
                   episode_id=episode_id, step_in_episode=step_in_episode)

    def extra_state(self) -> dict[str, Any]:
        """Non-module state (JSON-able) a checkpoint keeps."""
        return {}

    def log_values(self) -> dict[str, float]:
        """Scalars of the learner's own state written with each episode's progress row
        (``learner_value_names`` / ``learner_values``), e.g. NAF's exploration δ, σ."""
        return {}

    def load_extra_state(self, state: dict[str, Any]) -> None:  # noqa: B027
        """Restore :meth:`extra_state`."""


@dataclass
class LoopConfig:
    """Loop settings (steps count env steps).

    Attributes:
        learning_starts: env steps before the first update.
        learning_starts_episodes: finished episodes before the first update
            after pretraining (seed 000's E_threshold: Algorithm 3 updates only
            in episodes e > E_threshold, 1-based); both gates must be passed.
            Pretraining updates are not gated.
        train_freq: update every this many env steps.
        gradient_steps: updates each time.
        batch_size: mini-batch size B.
        random_steps: first steps take uniform random actions (0 = none).
        pretrain_updates: updates on the buffer's contents before any
            interaction (DQfD's demonstration pretraining).
        beta0: initial PER importance exponent β, annealed linearly to 1 over the run.
        eval_every: evaluate every this many env steps (0 = never).
        eval_episodes: evaluation episodes, on fixed seeds.
        checkpoint_every: checkpoint at the first episode end after every this
            many steps (0 = never; needs an out_dir).
        residual_add: send info["base_action"] + action to the env.
        base_in_obs: append info["base_action"] to the learner's observation.
        success_window: episodes of the running success rate.
        tensorboard: also log to TensorBoard (when installed).
        progress_bar: show a tqdm bar.
    """

    learning_starts: int = 1000
    learning_starts_episodes: int = 0
    train_freq: int = 1
    gradient_steps: int = 1
    batch_size: int = 256
    random_steps: int = 0
    pretrain_updates: int = 0
    beta0: float = 0.4
    eval_every: int = 0
    eval_episodes: int = 5
    checkpoint_every: int = 0
    residual_add: bool = False
    base_in_obs: bool = False
    success_window: int = 20
    tensorboard: bool = False
    progress_bar: bool = False

    def __post_init__(self) -> None:
        for name in ("learning_starts", "learning_starts_episodes", "random_steps",
                     "pretrain_updates", "eval_every", "checkpoint_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {v!r}")
        for name in ("train_freq", "gradient_steps", "batch_size", "eval_episodes",
                     "success_window"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if not 0.0 <= self.beta0 <= 1.0:
            raise ValueError(f"beta0 must lie in [0, 1], got {self.beta0!r}")


Callback = Callable[["OffPolicyTrainer", str, dict], bool | None]


@dataclass
class Counters:
    """Loop counters (all kept in checkpoints)."""

    steps: int = 0
    episodes: int = 0
    updates: int = 0
    target_updates: int = 0
    pretrain_done: int = 0
    last_checkpoint_step: int = 0
    last_eval_step: int = 0
    recent_success: list = field(default_factory=list)
    last_eval: dict = field(default_factory=dict)


class OffPolicyTrainer:
    """Runs a learner on an env with a replay buffer.

    Args:
        env: gymnasium env (reset(seed=…), step).
        learner: the algorithm.
        buffer: replay storage (demonstrations already added, if any).
        config: loop settings.
        seeds: :func:`seed_everything` output (its ``buffer_rng`` should be the buffer's).
        out_dir: run folder for progress.csv and checkpoints (None = no files).
        eval_env: env of evaluations (default: ``env``).
        callbacks: ``f(trainer, event, data) -> bool | None`` with event
            "episode" (data: the progress row) or "evaluation" (data: the
            summary); returning False stops training.
        radial_force: ``f(obs, info) -> N`` radial contact force of a step for
            the logs (default: from a DiscreteInsertionEnv's ``info["state"]``).
    """

    def __init__(
        self,
        env,
        learner: OffPolicyLearner,
        buffer: ReplayBuffer,
        config: LoopConfig,
        *,
        seeds: Seeds,
        out_dir: str | Path | None = None,
        eval_env=None,
        callbacks: Sequence[Callback] = (),
        radial_force: Callable[[np.ndarray, dict], float] | None = None,
    ) -> None:
        self.env, self.learner, self.buffer, self.config = env, learner, buffer, config
        self.seeds = seeds
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.eval_env = eval_env if eval_env is not None else env
        self.callbacks = tuple(callbacks)
        self.radial_force = radial_force or radial_force_default
        self.counters = Counters()
        self.total_steps = 0
        self._log = None
        self._loss_sums: dict[str, float] = {}
        self._loss_n = 0
        self._t0 = time.perf_counter()
        self._updates_t0 = 0

    # ------------------------------------------------------------------ public
    def learn(self, total_steps: int, *, resumed_rows: int | None = None) -> Counters:
        """Run until ``total_steps`` env steps in all (counting earlier ones on resume)."""
        if isinstance(total_steps, bool) or not isinstance(total_steps, int) or total_steps < 1:
            raise ValueError(f"steps must be an integer >= 1, got {total_steps!r}")
        self.total_steps = total_steps
        self._t0, self._updates_t0 = time.perf_counter(), self.counters.updates
        if self.out_dir is not None:
            from precise_insert.learning.progress import ProgressLog

            self.out_dir.mkdir(parents=True, exist_ok=True)
            self._log = ProgressLog(
                self.out_dir,
                keep_rows=resumed_rows,
                tensorboard=self.config.tensorboard,
                progress_bar_total=total_steps if self.config.progress_bar else None,
                initial_steps=self.counters.steps,
            )
        try:
            self.pretrain()
            while self.counters.steps < total_steps:
                if not self._run_episode(total_steps):
                    break
            if self.out_dir is not None:
                from precise_insert.learning.checkpoint import save_checkpoint

                save_checkpoint(self, self.out_dir, final=True)
        finally:
            if self._log is not None:
                self._log.close()
                self._log = None
        return self.counters

    def evaluate(self, episodes: int | None = None) -> dict:
        """Deterministic policy on the fixed evaluation seeds (see :func:`evaluate_policy`)."""
        return evaluate_policy(
            self.eval_env,
            self.learner,
            episodes=episodes or self.config.eval_episodes,
            seed=self.seeds.seed,
            config=self.config,
            radial_force=self.radial_force,
        )

    # ------------------------------------------------------------------ loop
    def pretrain(self) -> None:
        """Run the remaining ``pretrain_updates`` on the buffer's contents (learn() calls it)."""
        c = self.counters
        todo = self.config.pretrain_updates - c.pretrain_done
        if todo <= 0:
            return
        if len(self.buffer) == 0:
            raise ValueError("pretrain_updates > 0 needs demonstrations in the replay buffer")
        bar = None
        if self.config.progress_bar:
            import sys

            from tqdm import tqdm

            bar = tqdm(total=self.config.pretrain_updates, initial=c.pretrain_done,
                       desc="pretraining", unit="update", file=sys.stderr, dynamic_ncols=True)
        try:
            for _ in range(todo):
                self._update_once()
                c.pretrain_done += 1
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
        self._flush_losses()
        self._maybe_checkpoint(force=True)

    def _learner_obs(self, obs: np.ndarray, info: dict) -> np.ndarray:
        obs = np.asarray(obs, dtype=np.float32).reshape(-1)
        if self.config.base_in_obs:
            obs = np.concatenate([obs, np.asarray(info["base_action"], np.float32).reshape(-1)])
        return obs

    def _run_episode(self, total_steps: int) -> bool:
        c, env, cfg = self.counters, self.env, self.config
        obs, info = env.reset(seed=episode_seed(self.seeds.seed, c.episodes))
        self.learner.start_episode(info)
        lobs = self._learner_obs(obs, info)
        history = deque([lobs], maxlen=self.learner.seq_len or 1)
        ep_return, ep_len, f_max, f_contact, success = 0.0, 0, float("nan"), float("nan"), False
        while True:
            action = self._select(history, lobs)
            env_action = action
            if cfg.residual_add:
                env_action = action + np.asarray(info["base_action"], np.float32)
            next_obs, reward, terminated, truncated, info = env.step(env_action)
            next_lobs = self._learner_obs(next_obs, info)
            self.learner.store(self.buffer, lobs, action, float(reward), next_lobs,
                               bool(terminated), bool(truncated), episode_id=c.episodes,
                               step_in_episode=ep_len)
            self.learner.observe(action, float(reward), info)
            c.steps += 1
            ep_len += 1
            ep_return += float(reward)
            f_max = np.fmax(f_max, self.radial_force(next_obs, info))
            f_contact = np.fmax(f_contact, float(info.get("contact_force", float("nan"))))
            success = bool(info.get("is_success", False))
            if self._log is not None:
                self._log.advance()
            if (c.steps >= cfg.learning_starts and c.episodes >= cfg.learning_starts_episodes
                    and c.steps % cfg.train_freq == 0):
                for _ in range(cfg.gradient_steps):
                    self._update_once()
            lobs = next_lobs
            history.append(lobs)
            if terminated or truncated or c.steps >= total_steps:
                break
        done = terminated or truncated
        if done:
            c.episodes += 1
            c.recent_success = (c.recent_success + [success])[-cfg.success_window:]
        keep_going = self._end_episode(ep_return, ep_len, success, f_max, f_contact, done)
        return keep_going

    def _select(self, history: deque, lobs: np.ndarray) -> np.ndarray:
        c, space = self.counters, self.env.action_space
        rng = self.seeds.action_rng
        if c.steps < self.config.random_steps:
            if hasattr(space, "n"):
                return np.int64(rng.integers(space.n))
            return rng.uniform(space.low, space.high).astype(np.float32)
        window = np.stack(history) if self.learner.seq_len else lobs
        return self.learner.act(window, explore=True, step=c.steps, rng=rng)

    def _update_once(self) -> None:
        c, cfg, learner = self.counters, self.config, self.learner
        beta = cfg.beta0 + (1.0 - cfg.beta0) * min(1.0, c.steps / max(self.total_steps, 1))
        batch = self.buffer.sample(cfg.batch_size, n_step=learner.n_step, gamma=learner.gamma,
                                   beta=beta, seq_len=learner.seq_len)
        result = learner.update(batch)
        for name, value in result.losses.items():
            if not math.isfinite(value):
                raise NonFiniteLossError(
                    f"loss {name!r} of {learner.name} is {value} at update {c.updates + 1} "
                    f"(step {c.steps}); training stopped, the last checkpoint "
                    f"(step {c.last_checkpoint_step}) is intact"
                )
            self._loss_sums[name] = self._loss_sums.get(name, 0.0) + value
        self._loss_n += 1
        if result.td_errors is not None and self.buffer.tree is not None:
            self.buffer.update_priorities(batch.indices, result.td_errors)
        c.updates += 1
        if result.update_targets:
            c.target_updates += 1
            update_targets(learner.target_pairs(), learner.target, c.target_updates)

    def _flush_losses(self) -> dict[str, float]:
        out = {k: v / self._loss_n for k, v in self._loss_sums.items()} if self._loss_n else {}
        self._loss_sums, self._loss_n = {}, 0
        return out

    def _end_episode(self, ret, length, success, f_max, f_contact, done) -> bool:
        c, cfg = self.counters, self.config
        keep_going = True
        if cfg.eval_every and c.steps - c.last_eval_step >= cfg.eval_every:
            c.last_eval_step = c.steps
            c.last_eval = self.evaluate()
            for cb in self.callbacks:
                keep_going &= cb(self, "evaluation", c.last_eval) is not False
        now = time.perf_counter()
        row = {
            "steps": c.steps,
            "episodes": c.episodes,
            "updates": c.updates,
            "return": ret,
            "success": int(success),
            "success_rate": float(np.mean(c.recent_success)) if c.recent_success else 0.0,
            "episode_length": length,
            "max_radial_force": float(f_max),
            "max_contact_force": float(f_contact),
            "eval_return": c.last_eval.get("mean_return", float("nan")),
            "eval_success_rate": c.last_eval.get("success_rate", float("nan")),
            "losses": self._flush_losses(),
            "learner_values": self.learner.log_values(),
            "wall_s": now - self._t0,
            "updates_per_s": (c.updates - self._updates_t0) / max(now - self._t0, 1e-9),
        }
        if self._log is not None:
            self._log.write(row)
        for cb in self.callbacks:
            keep_going &= cb(self, "episode", row) is not False
        if done:
            self._maybe_checkpoint()
        return keep_going

    def _maybe_checkpoint(self, force: bool = False) -> None:
        c, every = self.counters, self.config.checkpoint_every
        if self.out_dir is None or not every:
            return
        if force or c.steps - c.last_checkpoint_step >= every:
            from precise_insert.learning.checkpoint import save_checkpoint

            c.last_checkpoint_step = c.steps
            save_checkpoint(self, self.out_dir)

    def state(self) -> dict[str, Any]:
        """Counters and generator states (JSON-able) for checkpoints."""
        env_rng = getattr(getattr(self.env, "unwrapped", self.env), "np_random", None)
        return {
            "counters": asdict(self.counters),
            "total_steps": self.total_steps,
            "action_rng": self.seeds.action_rng.bit_generator.state,
            "buffer_rng": self.buffer.rng.bit_generator.state,
            "env_rng": env_rng.bit_generator.state if env_rng is not None else None,
            "progress_rows": self._log.rows if self._log is not None else 0,
            "loop_config": asdict(self.config),
            "seed": self.seeds.seed,
        }

    def load_state(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state` output."""
        self.counters = Counters(**state["counters"])
        self.seeds.action_rng.bit_generator.state = state["action_rng"]
        self.buffer.rng.bit_generator.state = state["buffer_rng"]
        env_rng = getattr(getattr(self.env, "unwrapped", self.env), "np_random", None)
        if env_rng is not None and state.get("env_rng") is not None:
            env_rng.bit_generator.state = state["env_rng"]


def evaluate_policy(
    env,
    learner: OffPolicyLearner,
    *,
    episodes: int,
    seed: int,
    config: LoopConfig | None = None,
    radial_force: Callable[[np.ndarray, dict], float] | None = None,
    progress: Callable[[Iterable[int]], Iterable[int]] | None = None,
) -> dict:
    """Run the deterministic policy for ``episodes`` episodes on seeds ``eval_seed(seed, j)``.

    The learner runs through :func:`precise_insert.learning.rollout.evaluate` (the one
    rollout) as :class:`~precise_insert.learning.rollout.LearnerPolicy`.
    ``progress`` wraps the episode indices (e.g. a tqdm bar); None = plain.

    Returns:
        success_rate, mean_return, mean_steps, max_radial_force (N, NaN when
        unknown) and ``episodes``: one row per episode (seed, return, steps,
        success, max_radial_force, max_contact_force, end reason).
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    cfg = config or LoopConfig()
    policy = LearnerPolicy(learner, base_in_obs=cfg.base_in_obs, residual_add=cfg.residual_add)
    return evaluate(env, policy, seeds=eval_seeds(seed, episodes), radial_force=radial_force,
                    progress=progress)


def eval_seeds(seed: int, episodes: int) -> list[int]:
    """The reset seeds ``eval_seed(seed, j)``, j < ``episodes``, of a run's evaluations."""
    return [eval_seed(seed, j) for j in range(episodes)]
