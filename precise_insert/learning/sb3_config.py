"""The stable-baselines3 learners' settings (seed 003): SB3's own defaults, a few choices, checks.

Seed 003 (§IV-B) trains SAC, TD3 and PPO "from Stable Baselines3" and names one
hyperparameter, the discount γ = 0.99 (§III-B). A config holds only what differs
from SB3's constructor defaults (which are read from the installed library,
never restated) — seed 003's γ and these choices where the paper is silent:

- ``device = "cpu"``: the networks are small and runs must be bitwise
  reproducible on CPU;
- SAC/TD3 ``buffer_size = 200_000``: seed 003's longest runs have 200 000 skill
  executions, so the buffer never evicts either way; SB3's 10⁶ only makes every
  checkpoint's replay file five times larger;
- TD3 ``action_noise_sigma = 0.1`` (Gaussian, per action entry in [−1, 1]): SB3's
  TD3 explores with no noise unless given some; 0.1 is the TD3 paper's and the
  RL Zoo's value;

plus the ``learner.KEY=VALUE`` overrides. ``net_arch`` (hidden widths; None =
SB3's policy default) becomes ``policy_kwargs``. Values are parsed by the type
of SB3's default: int, float (``3e-4`` works), str, or a list of ints for
``net_arch`` (``[64,64]`` or ``64,64``). SB3 takes some bad values without a
word (``gamma=1.5``, ``net_arch=[0,4]``, ``tau=0``, a PPO ``batch_size`` above
``n_steps``…); :data:`CHECKS` refuses them naming the key and the value.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence

ALGORITHMS = ("sb3-sac", "sb3-td3", "sb3-ppo")
_OFF = "learning_rate buffer_size learning_starts batch_size tau gamma train_freq gradient_steps"
KEYS = {  # the settable keys (SB3 constructor arguments, plus net_arch and action_noise_sigma)
    "sb3-sac": f"{_OFF} ent_coef target_entropy net_arch device".split(),
    "sb3-td3": (f"{_OFF} policy_delay target_policy_noise target_noise_clip "
                "action_noise_sigma net_arch device").split(),
    "sb3-ppo": ("learning_rate n_steps batch_size n_epochs gamma gae_lambda clip_range "
                "ent_coef vf_coef max_grad_norm net_arch device").split(),
}
CHOICES = {  # over SB3's defaults (module docstring)
    "sb3-sac": {"gamma": 0.99, "device": "cpu", "buffer_size": 200_000},
    "sb3-td3": {"gamma": 0.99, "device": "cpu", "buffer_size": 200_000,
                "action_noise_sigma": 0.1},
    "sb3-ppo": {"gamma": 0.99, "device": "cpu"},
}
OURS = {"net_arch": None, "action_noise_sigma": 0.0}  # our keys' "SB3 default" (none)


def _finite(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _int_at_least(low: int):
    return (lambda v, c: _is_int(v) and v >= low), f"an integer ≥ {low}"


def _sac_ent_coef(v, c) -> bool:
    text = v[5:] if isinstance(v, str) and v.startswith("auto_") else v
    if v == "auto":
        return True
    try:
        return math.isfinite(float(text)) and float(text) > 0
    except (TypeError, ValueError):
        return False


def _number_or_auto(v, c) -> bool:
    try:
        return v == "auto" or math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


POSITIVE = (lambda v, c: _finite(v) and v > 0, "a positive finite number")
UNIT = (lambda v, c: _finite(v) and 0 <= v <= 1, "in [0, 1]")
NON_NEGATIVE = (lambda v, c: _finite(v) and v >= 0, "finite and ≥ 0")
CHECKS = {  # key → (test(value, config), what it must be); the same rule for every algorithm
    "learning_rate": POSITIVE, "tau": (lambda v, c: _finite(v) and 0 < v <= 1, "in (0, 1]"),
    "gamma": UNIT, "gae_lambda": UNIT, "clip_range": POSITIVE, "vf_coef": POSITIVE,
    "max_grad_norm": POSITIVE, "buffer_size": _int_at_least(1),
    "learning_starts": _int_at_least(0), "train_freq": _int_at_least(1),
    "gradient_steps": _int_at_least(1), "policy_delay": _int_at_least(1),
    "n_steps": _int_at_least(2), "n_epochs": _int_at_least(1),
    "batch_size": (lambda v, c: _is_int(v) and v >= 1
                   and (c.algorithm != "sb3-ppo" or 2 <= v <= c.n_steps),
                   "an integer ≥ 1 (sb3-ppo: in [2, n_steps])"),
    "target_policy_noise": NON_NEGATIVE, "target_noise_clip": NON_NEGATIVE,
    "action_noise_sigma": NON_NEGATIVE,
    "ent_coef": (lambda v, c: _sac_ent_coef(v, c) if c.algorithm == "sb3-sac"
                 else _finite(v) and v >= 0,
                 "'auto', 'auto_X' or a positive number (sb3-ppo: finite and ≥ 0)"),
    "target_entropy": (_number_or_auto, "'auto' or a finite number"),
    "net_arch": (lambda v, c: v is None or (isinstance(v, tuple) and bool(v) and all(
        _is_int(w) and w >= 1 for w in v)),
        "a non-empty list of integers ≥ 1"),
    "device": (lambda v, c: v == "cpu" or (isinstance(v, str) and v.startswith("cuda")),
               "'cpu' or 'cuda[:N]'"),
}


def sb3_class(algorithm: str):
    """``stable_baselines3.SAC``, ``TD3`` or ``PPO``."""
    import stable_baselines3

    return getattr(stable_baselines3, check_algorithm(algorithm)[4:].upper())


def sb3_defaults(algorithm: str) -> dict:
    """The installed SB3's constructor defaults of :data:`KEYS` (ours: :data:`OURS`)."""
    params = inspect.signature(sb3_class(algorithm).__init__).parameters
    return {k: params[k].default if k in params else OURS[k] for k in KEYS[algorithm]}


class _Defaults(type):
    def __getattr__(cls, name):  # SacConfig.learning_starts: the effective default
        if name.startswith("_") or "algorithm" not in vars(cls):
            raise AttributeError(name)
        values = {**sb3_defaults(cls.algorithm), **CHOICES[cls.algorithm]}
        if name not in values:
            raise AttributeError(f"{cls.__name__} has no setting {name!r}")
        return values[name]


class Sb3Config(metaclass=_Defaults):
    """One SB3 learner's settings: ``values`` (choices and overrides) over SB3's defaults.

    Attributes read through (``config.gamma``) give the effective value.
    """

    algorithm: str

    def __init__(self, **values) -> None:
        unknown = sorted(set(values) - set(KEYS[self.algorithm]))
        if unknown:
            raise ValueError(f"unknown learner keys {unknown} for {self.algorithm}; "
                             f"known: {sorted(KEYS[self.algorithm])}")
        self.values = {**CHOICES[self.algorithm], **values}

    def __getattr__(self, name):
        if name.startswith("_") or name == "values":
            raise AttributeError(name)
        if name in self.values:
            return self.values[name]
        return getattr(type(self), name)

    def __eq__(self, other) -> bool:
        return type(self) is type(other) and self.effective() == other.effective()

    def effective(self) -> dict:
        """Every key's value (SB3's default where not set)."""
        return {**sb3_defaults(self.algorithm), **self.values}

    def validate(self):
        """Raise ValueError naming the key and quoting the value; returns self."""
        for key, value in self.effective().items():
            test, what = CHECKS[key]
            if not test(value, self):
                raise ValueError(f"learner.{key} must be {what}, got {value!r}")
        return self

    def sb3_kwargs(self) -> dict:
        """Keyword arguments of the SB3 class (TD3's action noise is built by the runner)."""
        out = {k: v for k, v in self.values.items() if k not in OURS}
        arch = self.values.get("net_arch")
        if arch is not None:
            arch = list(arch)
            out["policy_kwargs"] = {"net_arch": {"pi": arch, "vf": list(arch)}
                                    if self.algorithm == "sb3-ppo" else arch}
        return out


class SacConfig(Sb3Config):
    algorithm = "sb3-sac"


class Td3Config(Sb3Config):
    algorithm = "sb3-td3"


class PpoConfig(Sb3Config):
    algorithm = "sb3-ppo"


LearnerConfig = Sb3Config
CONFIG_CLASSES: dict[str, type] = {c.algorithm: c for c in (SacConfig, Td3Config, PpoConfig)}


def check_algorithm(algorithm: str) -> str:
    """Return ``algorithm`` or raise ValueError listing :data:`ALGORITHMS`."""
    if algorithm not in CONFIG_CLASSES:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {algorithm!r}")
    return algorithm


def make_learner_config(algorithm: str, overrides: Sequence[str] = ()) -> Sb3Config:
    """Seed 003's settings for ``algorithm`` with ``learner.KEY=VALUE`` overrides, checked.

    Raises:
        ValueError: unknown algorithm, malformed override, unknown key, or a
            value of the wrong type or range (the message names key and value).
    """
    cls = CONFIG_CLASSES[check_algorithm(algorithm)]
    if isinstance(overrides, str):
        raise TypeError(
            f"overrides must be a list of 'learner.KEY=VALUE' strings, got {overrides!r}")
    defaults = {**sb3_defaults(algorithm), **CHOICES[algorithm]}
    values: dict = {}
    for item in overrides:
        if not isinstance(item, str) or "=" not in item or not item.startswith("learner."):
            raise ValueError(f"override must look like 'learner.KEY=VALUE', got {item!r}")
        key, text = (part.strip() for part in item[len("learner."):].split("=", 1))
        if key not in defaults:
            raise ValueError(f"unknown key learner.{key} for {algorithm} (in {item!r}); "
                             f"known: {sorted(defaults)}")
        values[key] = _parse_value(key, text, defaults[key])
    return cls(**values).validate()


def config_to_dict(config: Sb3Config) -> dict:
    """JSON-ready dict of the config's set values (tuples become lists)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in config.values.items()}


def config_from_dict(algorithm: str, data: dict) -> Sb3Config:
    """Inverse of :func:`config_to_dict` (checked; a pre-issue-25 full dict works too)."""
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    return CONFIG_CLASSES[check_algorithm(algorithm)](**values).validate()


def _parse_value(key: str, text: str, default):
    """``text`` as the type of ``default`` (int, float, str; a tuple of ints for net_arch)."""
    try:
        if key == "net_arch":
            return tuple(int(p) for p in text.strip("[]() ").split(",") if p.strip())
        if isinstance(default, int) and not isinstance(default, bool):
            return int(text)
        if isinstance(default, float):
            value = float(text)
            if not math.isfinite(value):
                raise ValueError
            return value
        return text
    except ValueError:
        kind = "list of ints" if key == "net_arch" else type(default).__name__
        raise ValueError(f"learner.{key} must be a {kind}, got {text!r}") from None
