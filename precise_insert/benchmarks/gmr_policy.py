"""``precise-insert bench gmr_policy``: seed 001's GMR initial policy alone on pin_header.

1. Record ``--demo-episodes`` (4, as in seed 001) scripted force-guided
   demonstrations on the continuous stage-step env (episode seeds ``--seed``,
   ``--seed + 1``, …), or read them from ``--demos FILE``.
2. Fit :class:`~precise_insert.policies.gmr.GmrPolicy` on the samples
   (s = [f_x, f_y, f_z] in N, a = [d_x, d_y, d_z] in m): k-means
   initialisation, EM and the smallest BIC over K = 1..``--k-max``.
3. Run the GMR policy alone — InsertionEnv with base policy "gmr" and a zero
   residual — for ``--episodes`` (20) episodes seeded ``--eval-seed + i``
   (disjoint from the demonstration seeds by default).

Figures: success rate; mean steps of the inserted episodes (seed 001
reports 41 for its initial policy); the largest radial force √(f_x² + f_y²)
of the observed contact wrench over every state of every episode
(``max_radial_force_N``) and its mean over episodes. With
``--compare-demonstrator`` the demonstrator itself runs on the same
evaluation seeds, side by side. The common ``--scenario`` defaults to
pin_header here; ``--set`` overrides reach the environments.

JSON: ``{"scenario", "episodes", "success_rate", "mean_steps",
"max_radial_force_N", "paper_initial_policy_steps": 41, "demo_episodes",
"gmm_components", ...}`` plus per-episode rows, BIC per K and wall times.
"""

import argparse
import time

import numpy as np

from precise_insert.checks import output_file
from precise_insert.envs.episode import end_reason

PAPER_INITIAL_POLICY_STEPS = 41


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of the benchmark."""
    parser.add_argument("--episodes", type=int, default=20, help="evaluation episodes (20)")
    parser.add_argument("--demo-episodes", type=int, default=4, help="demonstrations to fit (4)")
    parser.add_argument("--demos", metavar="FILE.npz", help="fit on this file instead of recording")
    parser.add_argument("--save-demos", metavar="FILE.npz", help="write the demonstrations here")
    parser.add_argument("--save-policy", metavar="FILE.npz", help="write the fitted GmrPolicy here")
    parser.add_argument("--k-max", type=int, default=8, help="largest K tried by BIC (8)")
    parser.add_argument("--max-steps", type=int, default=100, help="steps before truncation (100)")
    parser.add_argument(
        "--eval-seed", type=int, default=1000, help="seed of the first evaluation episode (1000)"
    )
    parser.add_argument(
        "--compare-demonstrator",
        action="store_true",
        help="also run the scripted demonstrator on the evaluation seeds",
    )


def _check_args(args: argparse.Namespace) -> None:
    for name in ("episodes", "demo_episodes", "k_max", "max_steps"):
        value = getattr(args, name)
        if value < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    if args.eval_seed < 0:
        raise ValueError(f"--eval-seed must be >= 0, got {args.eval_seed}")
    if args.scenario_file:
        raise ValueError(
            f"--scenario-file is not supported here (use --scenario and --set), "
            f"got {args.scenario_file!r}"
        )
    # Check output paths before minutes of simulation, not after.
    for option, path in (("--save-policy", args.save_policy), ("--save-demos", args.save_demos)):
        if path:
            output_file(option, path)


def _demonstrations(args, name: str, overrides: list[str], seed: int):
    from precise_insert import demos

    if args.demos:
        recorded = demos.load_demonstrations(args.demos)
        if recorded.meta["action_kind"] != "continuous":
            raise ValueError(f"--demos {args.demos!r}: needs continuous stage-step demonstrations")
        return recorded
    env = demos.make_demo_env(
        demos.CONTINUOUS_ENV_ID,
        scenario=name,
        scenario_overrides=overrides,
        max_episode_steps=args.max_steps,
    )
    recorded = demos.record_demonstrations(
        env, demos.StageStepDemonstrator(), episodes=args.demo_episodes, seed=seed
    )
    env.close()
    if args.save_demos:
        demos.save_demonstrations(recorded, args.save_demos)
    return recorded


def _episode(env, seed: int, act) -> dict:
    """One episode; ``act(obs, info) -> action``; radial force from the observation."""
    from precise_insert.envs.observation import forces_from_observation

    obs_cfg = env.config.observation
    obs, info = env.reset(seed=seed)
    f_max, steps = 0.0, 0
    while True:
        f = forces_from_observation(obs, obs_cfg)
        f_max = max(f_max, float(np.hypot(f[0], f[1])))
        obs, _, terminated, truncated, info = env.step(act(obs, info))
        steps += 1
        if terminated or truncated:
            break
    f = forces_from_observation(obs, obs_cfg)
    f_max = max(f_max, float(np.hypot(f[0], f[1])))
    reason = end_reason(info)
    return {
        "seed": seed,
        "success": bool(info.get("is_success", False)),
        "steps": steps,
        "end_reason": reason,
        "max_radial_force_N": f_max,
    }


def _figures(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["success"]]
    return {
        "success_rate": len(ok) / len(rows),
        "mean_steps": float(np.mean([r["steps"] for r in ok])) if ok else None,
        "mean_steps_all": float(np.mean([r["steps"] for r in rows])),
        "max_radial_force_N": max(r["max_radial_force_N"] for r in rows),
        "mean_max_radial_force_N": float(np.mean([r["max_radial_force_N"] for r in rows])),
    }


def _evaluate(env, seeds: list[int], act) -> tuple[list[dict], float]:
    start = time.perf_counter()
    rows = [_episode(env, s, act) for s in seeds]
    return rows, time.perf_counter() - start


def _demonstrator_rows(name, overrides, args, seeds):
    from precise_insert import demos
    from precise_insert.envs.observation import depth_from_observation, forces_from_observation

    env = demos.make_demo_env(
        demos.CONTINUOUS_ENV_ID,
        scenario=name,
        scenario_overrides=overrides,
        max_episode_steps=args.max_steps,
    )
    demonstrator = demos.StageStepDemonstrator()
    scale = np.asarray(env.config.residual_limit, dtype=float)
    cfg = env.config.observation

    def act(obs, info):
        f = forces_from_observation(obs, cfg)
        step = demonstrator.act(f, depth_from_observation(obs, cfg))
        return np.clip(step / scale, -1.0, 1.0).astype(np.float32)

    rows, wall = _evaluate(env, seeds, act)
    env.close()
    return rows, wall


def run(args: argparse.Namespace, scenario) -> dict:
    """Record, fit, evaluate (see the module docstring)."""
    from precise_insert.configs.envs import InsertionEnvConfig
    from precise_insert.envs.insertion import InsertionEnv
    from precise_insert.policies.gmr import GmrPolicy

    _check_args(args)
    name = args.scenario or "pin_header"
    overrides = list(args.overrides)
    seed = 0 if args.seed is None else args.seed
    start = time.perf_counter()
    recorded = _demonstrations(args, name, overrides, seed)
    t_demos = time.perf_counter() - start
    states, actions = recorded.gmr_data()
    start = time.perf_counter()
    policy = GmrPolicy.fit(states, actions, k_range=range(1, args.k_max + 1), seed=seed)
    t_fit = time.perf_counter() - start
    if args.save_policy:
        policy.save(args.save_policy)
    cfg = InsertionEnvConfig(
        base_policy="gmr",
        scenario=name,
        scenario_overrides=overrides,
        max_episode_steps=args.max_steps,
    )
    env = InsertionEnv(cfg, gmr_policy=policy)
    seeds = [args.eval_seed + i for i in range(args.episodes)]
    zero = np.zeros(env.action_space.shape, np.float32)
    rows, t_eval = _evaluate(env, seeds, lambda obs, info: zero)
    env.close()
    result = {
        "scenario": name,
        "scenario_overrides": overrides,
        "episodes": args.episodes,
        **_figures(rows),
        "paper_initial_policy_steps": PAPER_INITIAL_POLICY_STEPS,
        "demo_episodes": recorded.num_episodes,
        "gmm_components": policy.n_components,
        "bic": {str(k): v for k, v in sorted(policy.bic.items())},
        "demos": recorded.summary(),
        "eval_seeds": seeds,
        "max_episode_steps": args.max_steps,
        "rows": rows,
        "wall_time_s": {"demos": t_demos, "fit": t_fit, "eval": t_eval},
        "eval_steps_per_s": sum(r["steps"] for r in rows) / t_eval,
    }
    if args.compare_demonstrator:
        demo_rows, t_demo_eval = _demonstrator_rows(name, overrides, args, seeds)
        result["demonstrator"] = {**_figures(demo_rows), "rows": demo_rows}
        result["wall_time_s"]["demonstrator_eval"] = t_demo_eval
    return result


def _line(label: str, fig: dict) -> str:
    steps = "-" if fig["mean_steps"] is None else f"{fig['mean_steps']:.1f}"
    return (
        f"{label:22s} {fig['success_rate'] * 100:7.0f}% {steps:>10s} "
        f"{fig['max_radial_force_N'] * 1e3:12.2f} {fig['mean_max_radial_force_N'] * 1e3:13.2f}"
    )


def format_human(result: dict) -> str:
    """A table of the JSON result."""
    demos = result["demos"]
    lines = [
        f"GMR initial policy on {result['scenario']}: {result['episodes']} episodes, "
        f"K = {result['gmm_components']} (BIC over {len(result['bic'])}), fitted on "
        f"{result['demo_episodes']} demonstrations ({demos['transitions']} samples, "
        f"{demos['successes']}/{demos['episodes']} inserted, mean {demos['mean_steps']:.1f} steps)",
        f"{'policy':22s} {'success':>8s} {'mean steps':>10s} {'max f_r (mN)':>12s} "
        f"{'mean f_m (mN)':>13s}",
        _line("GMR (zero residual)", result),
    ]
    if "demonstrator" in result:
        lines.append(_line("scripted demonstrator", result["demonstrator"]))
    lines.append(f"{'seed 001 initial':22s} {'':>8s} {result['paper_initial_policy_steps']:>10d}")
    wall = result["wall_time_s"]
    lines.append(
        "wall time: "
        + ", ".join(f"{k} {v:.1f} s" for k, v in wall.items())
        + f"; {result['eval_steps_per_s']:.2f} env steps/s"
    )
    return "\n".join(lines)
