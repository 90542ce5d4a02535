"""``precise-insert evaluate DIR --episodes N``: the trained policy on fixed evaluation seeds.

Reads any run folder (``run.json``, ``progress.csv``, ``checkpoints/``,
``final/``) the same way, :func:`precise_insert.learning.runs.load_trained`:
the learner's ``final/`` weights (else its newest checkpoint; the SB3 learners:
their newest checkpoint), the env of ``run.json``, and the run's own
evaluation seeds; then the one rollout
(:func:`precise_insert.learning.rollout.evaluate`) of the deterministic
policy: success rate, mean steps, max radial force (N) and one row per
episode, in one format for every learner (episodes on Skill-v0 add the
success rate by hole radius, seed 003's Table I). A tqdm bar on stderr counts
the episodes (off with ``--json`` or ``--quiet``); a missing value prints as ``—``.

``--html FILE`` also writes a Meshcat recording of the first evaluation
episode (illustration and contact forces, as ``demo --html``): the run's
policy as a Drake system (:func:`precise_insert.learning.policy_system`) wired
to a station with a Meshcat by
:func:`precise_insert.envs.learned_controller.add_learned_controller`, started
with the first evaluation seed and simulated for the steps that episode took
(the diagram reproduces the env's trajectory bitwise). Off-policy core runs
on Insertion-v0 / DiscreteInsertion-v0 only.
"""

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``evaluate``."""
    parser.add_argument("dir", metavar="DIR", help="run folder written by train")
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes")
    parser.add_argument("--html", metavar="FILE",
                        help="write a Meshcat recording of the first evaluation episode (HTML)")


def _progress(args):
    from precise_insert.cli import progress_wrapper

    return progress_wrapper(args, desc="evaluating", unit="episode")


def run(args: argparse.Namespace, scenario) -> dict:
    """Evaluate and return the summary with the per-episode table."""
    import math

    from precise_insert.learning.rollout import evaluate
    from precise_insert.learning.runs import load_trained

    if args.episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {args.episodes}")
    system = None
    if getattr(args, "html", None):
        from precise_insert.checks import output_file
        from precise_insert.learning import policy_system

        output_file("--html", Path(args.html))  # before the (long) run, not after it
        system = policy_system(Path(args.dir))  # refuses a run it cannot wire, before the run
    trained = load_trained(Path(args.dir))
    try:
        result = evaluate(trained.env, trained.policy, seeds=trained.seeds(args.episodes),
                          radial_force=trained.radial_force, progress=_progress(args))
    finally:
        trained.env.close()
    rows = result["episodes"]
    if all("hole_radius_m" in r for r in rows):  # Skill-v0: seed 003's Table I
        from precise_insert.learning.sb3_evaluate import success_by_radius

        ok = [r["steps"] for r in rows if r["success"]]
        result["success_by_radius"] = success_by_radius(
            [r["hole_radius_m"] for r in rows], [r["success"] for r in rows])
        result["mean_skills_used"] = sum(ok) / len(ok) if ok else math.nan
    result.update(trained.info)
    if system is not None:
        first = rows[0]
        result["html"] = write_recording(system, Path(args.html), seed=first["seed"],
                                         steps=first["steps"])
    return result


def write_recording(system, out: Path, *, seed: int, steps: int) -> str:
    """Simulate ``steps`` policy steps of the episode of ``seed`` with Meshcat; write its HTML.

    Args:
        system: a :class:`~precise_insert.learning.LearnedPolicySystem`.
        out: the HTML file.
        seed: the episode's reset seed.
        steps: policy steps to simulate (the env episode's length).

    Returns:
        The file written.
    """
    import numpy as np
    from pydrake.geometry import Meshcat
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from precise_insert.atomic import write_text_atomically
    from precise_insert.envs.learned_controller import add_learned_controller
    from precise_insert.station import add_insertion_station

    meshcat = Meshcat()
    builder = DiagramBuilder()
    scenario = system.scenario
    station = add_insertion_station(builder=builder, scenario=scenario, meshcat=meshcat)
    learned = add_learned_controller(builder=builder, station=station, policy_system=system,
                                     scenario=scenario)
    simulator = Simulator(builder.Build())
    meshcat.StartRecording(frames_per_second=60.0)
    learned.start_episode(simulator, seed=int(seed))
    t = 0.0
    for _ in range(int(steps)):
        t = t + system.policy_period  # the env's AdvanceTo targets
    try:
        simulator.AdvanceTo(t)
    except RuntimeError:  # the env episode ended by a simulator failure: keep what ran
        pass
    meshcat.StopRecording()
    meshcat.PublishRecording()
    p_WH = np.asarray(station.X_WH.translation())
    d = 6.0 * max(scenario.hole.outer_half_width, scenario.peg.length)
    meshcat.SetCameraPose(p_WH + np.array([d, -d, 0.7 * d]), p_WH)
    write_text_atomically(out, meshcat.StaticHtml())
    return str(out)


def _num(value, fmt: str = ".4g", width: int = 0) -> str:
    """``value`` formatted, or ``—`` when it is missing (None or NaN)."""
    import math

    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return f"{'—':>{width}}"
    return f"{value:>{width}{fmt}}"


def format_human(result: dict) -> str:
    """Summary line and the per-episode table (the same columns for every learner)."""
    where = result["env_id"] + (f" {result['scenario']}" if result.get("scenario") else "")
    f_max = result["max_radial_force"]
    head = (f"{result['algorithm']} on {where}: success rate {result['success_rate']:.2f}, "
            f"mean steps {_num(result['mean_steps'], '.1f')}, "
            f"mean return {_num(result['mean_return'])}, "
            f"max radial force {_num(f_max)}{'' if _num(f_max) == '—' else ' N'}")
    if "success_by_radius" in result:
        radius = ", ".join(f"{k} {v['success_rate']:.2f}"
                           for k, v in result["success_by_radius"].items())
        skills = _num(result["mean_skills_used"], ".2f")
        head += (f"\nmean skills used (successful episodes) {skills}"
                 f"; success rate by hole radius: {radius}")
    columns = f"{'seed':>12} {'return':>10} {'steps':>6} {'success':>8} {'F_r max/N':>10}  end"
    lines = [head, columns]
    for r in result["episodes"]:
        lines.append(
            f"{r['seed']:>12} {_num(r['return'], '.4g', 10)} {r['steps']:>6} "
            f"{str(r['success']):>8} {_num(r['max_radial_force'], '.4g', 10)}  {r['end_reason']}"
        )
    if "html" in result:
        lines.append(f"recording of episode {result['episodes'][0]['seed']}: {result['html']}")
    return "\n".join(lines)
