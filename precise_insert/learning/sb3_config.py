"""Hyperparameter configs of the stable-baselines3 learners (seed 003) and their overrides.

Seed 003 (§IV-B) trains SAC, TD3 and PPO "from Stable Baselines3" and names
one hyperparameter, the discount γ = 0.99 (§III-B); everything else is the
library's. The defaults below are therefore stable-baselines3 2.x's constructor
defaults written out (so that a change of library version cannot change them
silently; a test compares them with the installed library), with three
documented choices where the paper is silent:

- TD3 ``action_noise_sigma = 0.1``: SB3's TD3 explores with no noise unless
  given some; 0.1 (Gaussian, per action entry in [−1, 1]) is the TD3 paper's
  value and the RL Zoo's.
- SAC/TD3 ``buffer_size = 200_000``: seed 003's longest runs have 200 000
  skill executions, so the buffer never evicts either way; SB3's 10⁶ only
  makes every checkpoint's replay file five times larger.
- ``device = "cpu"``: the networks are small and the runs must be bitwise
  reproducible on CPU.

Overrides are ``learner.KEY=VALUE`` strings (``--set learner.batch_size=64``).
Values are parsed by the field's type: int, float (``3e-4`` works), bool
(``true``/``false``), str, or a list of ints for ``net_arch``
(``[64,64]`` or ``64,64``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

ALGORITHMS = ("sb3-sac", "sb3-td3", "sb3-ppo")


def _check_positive(name: str, value: float) -> None:
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f"learner.{name} must be a positive finite number, got {value!r}")


def _check_int_at_least(name: str, value: int, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ValueError(f"learner.{name} must be an integer ≥ {low}, got {value!r}")


def _check_unit(name: str, value: float, *, closed_low: bool, closed_high: bool) -> None:
    ok_low = value >= 0 if closed_low else value > 0
    ok_high = value <= 1 if closed_high else value < 1
    if not (math.isfinite(value) and ok_low and ok_high):
        lo, hi = "[" if closed_low else "(", "]" if closed_high else ")"
        raise ValueError(f"learner.{name} must lie in {lo}0, 1{hi}, got {value!r}")


def _check_net_arch(value: tuple[int, ...]) -> None:
    if not isinstance(value, tuple) or not value:
        raise ValueError(f"learner.net_arch must be a non-empty list of layer sizes, got {value!r}")
    for width in value:
        if isinstance(width, bool) or not isinstance(width, int) or width < 1:
            raise ValueError(f"learner.net_arch must hold integers ≥ 1, got {value!r}")


def _check_device(value: str) -> None:
    if value != "cpu" and not (isinstance(value, str) and value.startswith("cuda")):
        raise ValueError(f"learner.device must be 'cpu' or 'cuda[:N]', got {value!r}")


@dataclass
class _OffPolicyConfig:
    """Fields SAC and TD3 share (stable-baselines3 ``OffPolicyAlgorithm``).

    Attributes:
        learning_rate: Adam step size of actor and critics.
        buffer_size: replay capacity, transitions (see the module docstring).
        learning_starts: uniform random actions before the first update, steps.
        batch_size: transitions per gradient step.
        tau: Polyak factor of the target networks.
        gamma: discount (seed 003 §III-B: 0.99).
        train_freq: env steps between update phases.
        gradient_steps: gradient steps per update phase.
        net_arch: hidden layer widths of actor and critics.
        device: torch device.
    """

    learning_rate: float = 3e-4
    buffer_size: int = 200_000
    learning_starts: int = 100
    batch_size: int = 256
    tau: float = 0.005
    gamma: float = 0.99
    train_freq: int = 1
    gradient_steps: int = 1
    net_arch: tuple[int, ...] = (256, 256)
    device: str = "cpu"

    def _validate_common(self) -> None:
        _check_positive("learning_rate", self.learning_rate)
        _check_int_at_least("buffer_size", self.buffer_size, 1)
        _check_int_at_least("learning_starts", self.learning_starts, 0)
        _check_int_at_least("batch_size", self.batch_size, 1)
        _check_unit("tau", self.tau, closed_low=False, closed_high=True)
        _check_unit("gamma", self.gamma, closed_low=True, closed_high=True)
        _check_int_at_least("train_freq", self.train_freq, 1)
        _check_int_at_least("gradient_steps", self.gradient_steps, 1)
        _check_net_arch(self.net_arch)
        _check_device(self.device)


@dataclass
class SacConfig(_OffPolicyConfig):
    """SAC (stable-baselines3 defaults; see :class:`_OffPolicyConfig` for the shared fields).

    Attributes:
        ent_coef: "auto" (learned, initial 1.0), "auto_X" (learned, initial X)
            or a fixed positive number written as a string.
        target_entropy: "auto" (−dim(A)) or a number written as a string.
    """

    ent_coef: str = "auto"
    target_entropy: str = "auto"

    def validate(self) -> SacConfig:
        """Raise ValueError naming the field and quoting the value; returns self."""
        self._validate_common()
        if self.ent_coef != "auto":
            text = self.ent_coef[5:] if self.ent_coef.startswith("auto_") else self.ent_coef
            try:
                _check_positive("ent_coef", float(text))
            except (TypeError, ValueError):
                raise ValueError(
                    f"learner.ent_coef must be 'auto', 'auto_X' or a positive number, "
                    f"got {self.ent_coef!r}"
                ) from None
        if self.target_entropy != "auto":
            try:
                value = float(self.target_entropy)
            except (TypeError, ValueError):
                value = math.nan
            if not math.isfinite(value):
                raise ValueError(
                    f"learner.target_entropy must be 'auto' or a finite number, "
                    f"got {self.target_entropy!r}"
                )
        return self

    def sb3_kwargs(self) -> dict:
        """Keyword arguments of ``stable_baselines3.SAC``."""
        out = _off_policy_kwargs(self)
        ent = self.ent_coef if self.ent_coef.startswith("auto") else float(self.ent_coef)
        target = "auto" if self.target_entropy == "auto" else float(self.target_entropy)
        out.update(ent_coef=ent, target_entropy=target)
        return out


@dataclass
class Td3Config(_OffPolicyConfig):
    """TD3 (stable-baselines3 defaults plus exploration noise; shared fields as for SAC).

    Attributes:
        learning_rate: SB3's TD3 default 1e-3.
        net_arch: SB3's TD3 default (400, 300), the TD3 paper's.
        policy_delay: critic updates per actor and target update.
        target_policy_noise: σ of the target smoothing noise (action units).
        target_noise_clip: clip of the target smoothing noise (action units).
        action_noise_sigma: σ of the Gaussian exploration noise (action units),
            0 for none (see the module docstring).
    """

    learning_rate: float = 1e-3
    net_arch: tuple[int, ...] = (400, 300)
    policy_delay: int = 2
    target_policy_noise: float = 0.2
    target_noise_clip: float = 0.5
    action_noise_sigma: float = 0.1

    def validate(self) -> Td3Config:
        """Raise ValueError naming the field and quoting the value; returns self."""
        self._validate_common()
        _check_int_at_least("policy_delay", self.policy_delay, 1)
        for name in ("target_policy_noise", "target_noise_clip", "action_noise_sigma"):
            value = getattr(self, name)
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"learner.{name} must be finite and ≥ 0, got {value!r}")
        return self

    def sb3_kwargs(self) -> dict:
        """Keyword arguments of ``stable_baselines3.TD3`` (action noise built by the runner)."""
        out = _off_policy_kwargs(self)
        out.update(
            policy_delay=self.policy_delay,
            target_policy_noise=self.target_policy_noise,
            target_noise_clip=self.target_noise_clip,
        )
        return out


@dataclass
class PpoConfig:
    """PPO (stable-baselines3 defaults).

    Attributes:
        learning_rate: Adam step size.
        n_steps: env steps per rollout (one update phase each).
        batch_size: minibatch size, ≤ n_steps.
        n_epochs: passes over each rollout.
        gamma: discount (seed 003 §III-B: 0.99).
        gae_lambda: GAE λ.
        clip_range: PPO ratio clip.
        ent_coef: entropy bonus weight.
        vf_coef: value loss weight.
        max_grad_norm: gradient clip norm.
        net_arch: hidden widths of the policy and the value network.
        device: torch device.
    """

    learning_rate: float = 3e-4
    n_steps: int = 2048
    batch_size: int = 64
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: tuple[int, ...] = field(default=(64, 64))
    device: str = "cpu"

    def validate(self) -> PpoConfig:
        """Raise ValueError naming the field and quoting the value; returns self."""
        _check_positive("learning_rate", self.learning_rate)
        _check_int_at_least("n_steps", self.n_steps, 2)
        _check_int_at_least("batch_size", self.batch_size, 2)
        if self.batch_size > self.n_steps:
            raise ValueError(
                f"learner.batch_size must be ≤ learner.n_steps ({self.n_steps}), "
                f"got {self.batch_size!r}"
            )
        _check_int_at_least("n_epochs", self.n_epochs, 1)
        _check_unit("gamma", self.gamma, closed_low=True, closed_high=True)
        _check_unit("gae_lambda", self.gae_lambda, closed_low=True, closed_high=True)
        _check_positive("clip_range", self.clip_range)
        _check_positive("vf_coef", self.vf_coef)
        _check_positive("max_grad_norm", self.max_grad_norm)
        if not math.isfinite(self.ent_coef) or self.ent_coef < 0:
            raise ValueError(f"learner.ent_coef must be finite and ≥ 0, got {self.ent_coef!r}")
        _check_net_arch(self.net_arch)
        _check_device(self.device)
        return self

    def sb3_kwargs(self) -> dict:
        """Keyword arguments of ``stable_baselines3.PPO``."""
        names = (
            "learning_rate n_steps batch_size n_epochs gamma gae_lambda clip_range "
            "ent_coef vf_coef max_grad_norm device"
        ).split()
        out = {name: getattr(self, name) for name in names}
        arch = list(self.net_arch)
        out["policy_kwargs"] = {"net_arch": {"pi": arch, "vf": list(arch)}}
        return out


def _off_policy_kwargs(cfg: _OffPolicyConfig) -> dict:
    names = (
        "learning_rate buffer_size learning_starts batch_size tau gamma train_freq "
        "gradient_steps device"
    ).split()
    out = {name: getattr(cfg, name) for name in names}
    out["policy_kwargs"] = {"net_arch": list(cfg.net_arch)}
    return out


LearnerConfig = SacConfig | Td3Config | PpoConfig
CONFIG_CLASSES: dict[str, type] = {
    "sb3-sac": SacConfig,
    "sb3-td3": Td3Config,
    "sb3-ppo": PpoConfig,
}


def check_algorithm(algorithm: str) -> str:
    """Return ``algorithm`` or raise ValueError listing :data:`ALGORITHMS`."""
    if algorithm not in CONFIG_CLASSES:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
    return algorithm


def make_learner_config(algorithm: str, overrides: Sequence[str] = ()) -> LearnerConfig:
    """Seed 003's defaults for ``algorithm`` with ``learner.KEY=VALUE`` overrides applied.

    Args:
        algorithm: one of :data:`ALGORITHMS`.
        overrides: strings ``"learner.KEY=VALUE"``.

    Returns:
        The validated config.

    Raises:
        ValueError: unknown algorithm, malformed override, unknown key, or a
            value of the wrong type or range (the message names key and value).
    """
    cls = CONFIG_CLASSES[check_algorithm(algorithm)]
    if isinstance(overrides, str):
        raise TypeError(
            f"overrides must be a list of 'learner.KEY=VALUE' strings, got {overrides!r}"
        )
    fields = {f.name: f for f in dataclasses.fields(cls)}
    values: dict = {}
    for item in overrides:
        key, text = _split_override(item)
        if key not in fields:
            raise ValueError(
                f"unknown key learner.{key} for {algorithm} (in {item!r}); known: {sorted(fields)}"
            )
        values[key] = _parse_value(key, text, fields[key].default)
    return cls(**values).validate()


def config_to_dict(config: LearnerConfig) -> dict:
    """JSON-ready dict of ``config`` (tuples become lists)."""
    out = dataclasses.asdict(config)
    return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}


def config_from_dict(algorithm: str, data: dict) -> LearnerConfig:
    """Inverse of :func:`config_to_dict` (validated)."""
    cls = CONFIG_CLASSES[check_algorithm(algorithm)]
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"unknown learner keys {unknown} for {algorithm}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    return cls(**values).validate()


def _split_override(item: str) -> tuple[str, str]:
    if not isinstance(item, str) or "=" not in item:
        raise ValueError(f"override must look like 'learner.KEY=VALUE', got {item!r}")
    key, text = item.split("=", 1)
    key = key.strip()
    if not key.startswith("learner.") or len(key) == len("learner."):
        raise ValueError(f"override must look like 'learner.KEY=VALUE', got {item!r}")
    return key[len("learner.") :], text.strip()


def _parse_value(key: str, text: str, default):
    """Parse ``text`` as the type of ``default`` (bool, int, float, str, tuple of ints)."""
    try:
        if isinstance(default, bool):
            if text.lower() not in ("true", "false"):
                raise ValueError
            return text.lower() == "true"
        if isinstance(default, int):
            return int(text)
        if isinstance(default, float):
            value = float(text)
            if not math.isfinite(value):
                raise ValueError
            return value
        if isinstance(default, tuple):
            parts = [p for p in text.strip("[]() ").split(",") if p.strip()]
            return tuple(int(p) for p in parts)
        return text
    except ValueError:
        kind = type(default).__name__ if not isinstance(default, tuple) else "list of ints"
        raise ValueError(f"learner.{key} must be a {kind}, got {text!r}") from None
