"""``precise-insert bench env``: environment steps per second and the 2-worker speed-up.

Per environment (its own scenario preset; the common ``--scenario`` option
does not apply): steps per second of one env in this process (one core) at
its default policy rate, zero actions (action 0 for the discrete env),
resetting at episode ends and counting reset time. The GMR variant uses a
synthetic one-component linear GMR policy (a stand-in for a fitted one; its
cost per call is the same). Then the AsyncVectorEnv speed-up on the
default InsertionEnv, side by side in the same run: (n·N steps / t_vector) /
(N steps / t_single) for each ``--vector-envs`` n (default 2 and 4). With
n = 2 on a 2-core machine each core runs one env in lockstep, so a vector
step waits for the slower episode (one in contact, one not); with more envs
than cores the OS hands a core that finished early another env's step, so
the imbalance averages out (the issue-14 option "more envs than workers").

``--baseline-defaults`` times every env twice, one after the other in this
process: "before" with the pre-issue-14 defaults (the env config's
``scenario_overrides`` = :func:`precise_insert.benchmarks.sim.baseline_overrides` of its preset)
and "after" with today's; rows carry ``"defaults": "before" | "after"``.
``--train-tier`` adds, right after each env whose preset has a train tier
(:data:`precise_insert.scenarios.TRAIN_TIERS`), a row of the same env at
``fidelity=train`` (``"defaults": "train"``): the speed a learner trains at.
``--profile`` adds to each row, from a second pass of the same steps under
cProfile (after the timed one, which it does not touch), ``native_share``:
the share of the step spent inside Drake's ``Simulator.AdvanceTo`` itself,
not in the Python systems it calls back. 1 / native_share bounds the
speed-up that any change to the Python per-tick code can give; cProfile's
hooks inflate the Python side, so the true share is higher and the bound
tighter.

JSON: ``{"envs": [{"id", "scenario", "policy_hz", "steps_per_s", ...}, ...],
"vector_speedup_2": float, "vector_speedups": {"2": float, "4": float, ...}}``.
"""

import argparse
import cProfile
import pstats
import time

import numpy as np

from precise_insert.envs.episode import end_reason

_VARIANTS = ("blend", "hybrid", "gmr", "discrete", "skill")
_VECTOR_VARIANT = "blend"  # the env the AsyncVectorEnv speed-up is timed on


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--steps", type=int, default=60, help="timed steps per env")
    parser.add_argument("--skill-steps", type=int, default=4, help="timed steps of the skill env")
    parser.add_argument(
        "--variants", nargs="*", choices=_VARIANTS, help="envs to time (default: all)"
    )
    parser.add_argument("--vector-steps", type=int, default=60, help="steps per worker")
    parser.add_argument(
        "--vector-envs",
        type=int,
        nargs="+",
        default=[2, 4],
        help="AsyncVectorEnv sizes to time (each >= 2; default 2 4)",
    )
    parser.add_argument(
        "--profile",
        action="store_true",
        help="add each env's native_share: Drake's AdvanceTo share of a step (cProfile pass)",
    )
    parser.add_argument(
        "--baseline-defaults",
        action="store_true",
        help="time each env with the earlier shipped defaults ('before': 1 ms steps, "
        "primitive contact, torque-mode arm) and today's ('after')",
    )
    parser.add_argument(
        "--train-tier",
        action="store_true",
        help="also time each env whose preset has a train tier at fidelity=train ('train')",
    )


def _linear_gmr():
    from precise_insert.policies.gmr import GmrPolicy

    B = np.diag([-1e-5, -1e-5, 1e-5])
    cov = np.block([[B @ B.T + 1e-14 * np.eye(3), B], [B.T, np.eye(3)]])
    mean = np.array([0.0, 0.0, -20e-6, 0.0, 0.0, 0.0])
    return GmrPolicy.from_mixture(weights=[1.0], means=[mean], covariances=[cov], dim_a=3)


def _config(variant: str, overrides: list[str] | None = None):
    """(env id, env config) of ``variant``; ``overrides`` join its ``scenario_overrides``."""
    from precise_insert.configs.envs import DiscreteEnvConfig, InsertionEnvConfig, SkillEnvConfig
    from precise_insert.envs import ENV_IDS

    if variant == "discrete":
        env_id, config = ENV_IDS[1], DiscreteEnvConfig()
    elif variant == "skill":
        env_id, config = ENV_IDS[2], SkillEnvConfig()
    else:
        env_id, config = ENV_IDS[0], InsertionEnvConfig(base_policy=variant)
    # after the config's own overrides (the skill env's default pose error)
    config.scenario_overrides = [*config.scenario_overrides, *(overrides or [])]
    return env_id, config


def _scenario_of(variant: str) -> str:
    """The preset ``variant``'s env runs on."""
    config = _config(variant)[1]
    return getattr(config, "scenario_name", None) or config.scenario


def _make(variant: str, overrides: list[str] | None = None):
    """(env id, env) of ``variant``; ``overrides`` become its ``scenario_overrides``."""
    from precise_insert.envs import make_env

    env_id, config = _config(variant, overrides)
    kwargs = {"gmr_policy": _linear_gmr()} if variant == "gmr" else {}
    return env_id, make_env(env_id, config, **kwargs)


def _zero_action(env):
    if env.action_space.shape == ():
        return 0
    return np.zeros(env.action_space.shape, np.float32)


def _time_env(env, steps: int) -> tuple[float, dict]:
    action = _zero_action(env)
    env.reset(seed=0)
    reasons: dict[str, int] = {}
    start = time.perf_counter()
    for _ in range(steps):
        _, _, te, tr, info = env.step(action)
        if te or tr:
            key = end_reason(info)
            reasons[key] = reasons.get(key, 0) + 1
            env.reset()
    return steps / (time.perf_counter() - start), reasons


def native_share(env, steps: int) -> float:
    """Share of ``steps`` zero-action steps spent natively in ``AdvanceTo``, in (0, 1].

    From ``reset(seed=0)``, the timed pass's start; cProfile attributes the
    Python systems that the simulator calls back to themselves, so the
    ``AdvanceTo`` entry's own time is Drake's C++ (plant, geometry, solver).
    """
    action = _zero_action(env)
    env.reset(seed=0)
    profile = cProfile.Profile()
    profile.enable()
    for _ in range(steps):
        _, _, te, tr, _ = env.step(action)
        if te or tr:
            env.reset()
    profile.disable()
    stats = pstats.Stats(profile).stats
    total = sum(entry[2] for entry in stats.values())
    native = sum(entry[2] for key, entry in stats.items() if "AdvanceTo" in key[2])
    if not (total > 0 and native > 0):
        raise RuntimeError(f"profile saw no AdvanceTo call in {steps} steps (total {total} s)")
    return native / total


def _vector_speedup(steps: int, overrides: list[str] | None = None, n_envs: int = 2) -> dict:
    """Aggregate steps/s of an AsyncVectorEnv of ``n_envs`` over one env's, same run."""
    import gymnasium as gym

    from precise_insert.envs import env_factory

    env_id, config = _config(_VECTOR_VARIANT, overrides)
    factory = env_factory(env_id, config)
    single_env = factory()
    try:
        single, _ = _time_env(single_env, steps)
    finally:
        single_env.close()
    vec = gym.vector.AsyncVectorEnv([factory] * n_envs)
    try:
        vec.reset(seed=list(range(n_envs)))
        action = np.zeros((n_envs, *vec.single_action_space.shape), np.float32)
        start = time.perf_counter()
        for _ in range(steps):
            vec.step(action)
        vector = n_envs * steps / (time.perf_counter() - start)
    finally:
        vec.close()
    return {"n_envs": n_envs, "single_steps_per_s": single, "vector_steps_per_s": vector,
            "speedup": vector / single}


def run(args: argparse.Namespace, scenario) -> dict:
    """Time each env and the vector speed-up (``scenario`` is not used: envs name theirs)."""
    if args.scenario or args.scenario_file or args.overrides:
        raise ValueError(
            "bench env: --scenario, --scenario-file and --set do not apply "
            "(each env runs its own preset)"
        )
    if args.steps < 1 or args.skill_steps < 1 or args.vector_steps < 1:
        raise ValueError(
            f"--steps, --skill-steps and --vector-steps must be >= 1, got "
            f"{args.steps}, {args.skill_steps}, {args.vector_steps}"
        )
    sizes = list(getattr(args, "vector_envs", None) or [2])
    bad = [n for n in sizes if isinstance(n, bool) or not isinstance(n, int) or n < 2]
    if bad:
        raise ValueError(f"--vector-envs must be integers >= 2, got {bad[0]!r}")
    if 2 not in sizes:  # vector_speedup_2 is the issue's figure: always measured
        sizes.insert(0, 2)
    from precise_insert.benchmarks.sim import baseline_overrides

    settings = ["after"]
    if getattr(args, "baseline_defaults", False):
        settings = ["before", "after"]
    rows = []
    def overrides(label: str, variant: str) -> list[str]:
        if label == "train":
            return ["fidelity=train"]
        return baseline_overrides(_scenario_of(variant)) if label == "before" else []

    from precise_insert.cli import with_progress
    from precise_insert.scenarios import TRAIN_TIERS

    def labels(variant: str) -> list[str]:
        tier = getattr(args, "train_tier", False) and _scenario_of(variant) in TRAIN_TIERS
        return settings + (["train"] if tier else [])

    cases = [(v, label) for v in args.variants or _VARIANTS for label in labels(v)]
    for variant, label in with_progress(args, cases, desc="bench env", unit="env"):
        rows.append(_env_row(variant, args, overrides(label, variant)))
        rows[-1]["defaults"] = label
    result: dict = {}
    for label in settings:
        before_or_after = overrides(label, _VECTOR_VARIANT)
        result[label] = {n: _vector_speedup(args.vector_steps, before_or_after, n) for n in sizes}
    after = result["after"]
    return {
        "envs": rows,
        "vector_speedup_2": after[2]["speedup"],
        "vector": after[2],
        "vector_speedups": {str(n): v["speedup"] for n, v in after.items()},
        **({"vector_before": result["before"][2]} if "before" in result else {}),
    }


def _env_row(variant: str, args: argparse.Namespace, overrides: list[str]) -> dict:
    env_id, env = _make(variant, overrides)
    try:
        steps = args.skill_steps if variant == "skill" else args.steps
        rate, reasons = _time_env(env, steps)
        period = getattr(env, "policy_period", None)
        profile = getattr(args, "profile", False)
        profiled = {"native_share": native_share(env, steps)} if profile else {}
        return {
            "id": env_id,
            "variant": variant,
            "scenario": env.scenario.name,
            "plant_time_step_s": env.scenario.time_step,
            "control_period_s": env.scenario.control_period,
            "policy_hz": None if period is None else 1.0 / period,
            "steps_per_s": rate,
            "real_time_factor": None if period is None else rate * period,
            "episode_ends": reasons,
            **profiled,
        }
    finally:
        env.close()


def format_human(result: dict) -> str:
    """A table of the JSON result."""
    lines = [
        f"{'id':38s} {'variant':9s} {'defaults':8s} {'scenario':14s} {'h ms':>5s} {'Hz':>6s} "
        f"{'steps/s':>8s} {'RTF':>6s} {'native':>6s}"
    ]
    for row in result["envs"]:
        hz = "-" if row["policy_hz"] is None else f"{row['policy_hz']:.2f}"
        rtf = "-" if row["real_time_factor"] is None else f"{row['real_time_factor']:.2f}"
        native = f"{row['native_share']:.2f}" if "native_share" in row else "-"
        lines.append(
            f"{row['id']:38s} {row['variant']:9s} {row.get('defaults', ''):8s} "
            f"{row['scenario']:14s} {row['plant_time_step_s'] * 1e3:5.1f} {hz:>6s} "
            f"{row['steps_per_s']:8.2f} {rtf:>6s} {native:>6s}"
        )
    if "vector_before" in result:
        before = result["vector_before"]["speedup"]
        lines.append(f"AsyncVectorEnv speed-up with 2 workers, before: {before:.2f}x")
    for n, speedup in result.get("vector_speedups", {"2": result["vector_speedup_2"]}).items():
        lines.append(f"AsyncVectorEnv speed-up with {n} envs: {speedup:.2f}x")
    return "\n".join(lines)
