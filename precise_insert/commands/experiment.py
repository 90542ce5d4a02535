"""``precise-insert experiment sNNN``: one seed paper's headline experiment.

``experiment s000|s001|s002|s003|s004 [--quick | --paper-scale] [--seeds N] [--out DIR]
[--ray ADDRESS|local] [--report-only] [--json]`` runs the experiment of
:mod:`precise_insert.experiments` with our learners on our tasks and writes
into DIR the per-run logs (each run's ``progress.csv``), the evaluation table
(``table.csv``, ``table.json``) and PNG figures. ``--json`` prints
``{"experiment", "quick", "wall_time_s", "seeds", "rows", "figures"}``; each row
has the paper's number beside ours (``paper`` null where the paper gives
none); the text table's header names the two columns ("ours", "paper") and
``—`` marks a missing value. Each experiment fixes its own tasks, so the
scenario options are refused. A tqdm bar on stderr counts finished trials
(off with ``--json`` or ``--quiet``). A run that fails before any trial
finished leaves no ``--out`` folder behind (one it made itself).

``--report-only`` runs nothing: it tabulates the trials already finished under
``--out`` (a sweep still running or cut short; the same ``--quick`` /
``--paper-scale`` / ``--seeds`` as the run's) and writes the table there, with
the claims computed on what is in (each experiment's ``partial_report``).
``wall_time_s`` is then the tabulation's.
"""

import argparse
import importlib
import shutil
import time
from pathlib import Path

from precise_insert.experiments import EXPERIMENTS

SCENARIO_OPTIONS = False  # each experiment fixes its tasks: --scenario etc. are refused


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``experiment``."""
    parser.add_argument("name", choices=sorted(EXPERIMENTS), help="which seed paper")
    parser.add_argument("--quick", action="store_true", help="a short run (minutes) of every part")
    parser.add_argument(
        "--seeds", type=int, default=None, help="learner seeds (default: the paper's)"
    )
    parser.add_argument(
        "--paper-scale",
        action="store_true",
        help="the paper's seeds and evaluation counts (hours; experiments that define it)",
    )
    parser.add_argument("--out", metavar="DIR", required=True, help="output folder (resumable)")
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="run nothing: tabulate the trials finished under --out so far",
    )
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        default=None,
        help='Ray Tune sweep: "local" or a cluster address (the distributed extra)',
    )


def run(args: argparse.Namespace, scenario) -> dict:
    """Run the experiment; returns the report's JSON object."""
    del scenario  # each experiment fixes its own tasks
    given = [name for name, value in (("--scenario", args.scenario),
                                      ("--scenario-file", args.scenario_file),
                                      ("--set", args.overrides), ("--seed", args.seed)) if value]
    if given:
        raise ValueError(f"experiment fixes its own tasks and seeds: {', '.join(given)} "
                         f"do not apply (use --seeds N for the number of learner seeds)")
    if args.seeds is not None and args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {args.out!r} exists and is not a directory")
    module = importlib.import_module(EXPERIMENTS[args.name])
    extra = {}
    if args.paper_scale:
        if args.quick:
            raise ValueError("--paper-scale and --quick exclude each other")
        if not getattr(module, "PAPER_SCALE", False):
            built = [n for n, m in sorted(EXPERIMENTS.items())
                     if getattr(importlib.import_module(m), "PAPER_SCALE", False)]
            raise ValueError(f"--paper-scale is not built for {args.name} (built for: "
                             f"{', '.join(built)})")
        extra["paper_scale"] = True
    if getattr(args, "report_only", False):
        return _report_only(args, module, out, extra)
    from precise_insert.cli import progress_enabled
    from precise_insert.experiments.sweep import show_progress

    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    try:
        with show_progress(progress_enabled(args)):
            report = module.run(
                quick=args.quick,
                seeds=args.seeds,
                out_dir=out,
                backend="ray" if args.ray else "local",
                ray_address=args.ray,
                **extra,
            )
    except BaseException:
        if created and not any(out.rglob("result.json")):  # nothing to resume: no debris
            shutil.rmtree(out, ignore_errors=True)
        raise
    report.wall_time_s = time.perf_counter() - start
    from precise_insert.experiments.report import write_report

    write_report(report, out)
    return report.to_json()


def _report_only(args: argparse.Namespace, module, out: Path, extra: dict) -> dict:
    """The table of the trials finished under ``out``; runs nothing."""
    if not hasattr(module, "partial_report"):
        built = [n for n, m in sorted(EXPERIMENTS.items())
                 if hasattr(importlib.import_module(m), "partial_report")]
        raise ValueError(f"--report-only is not built for {args.name} (built for: "
                         f"{', '.join(built)})")
    if args.ray:
        raise ValueError("--report-only runs nothing: --ray does not apply")
    if not (out / "runs").is_dir():
        raise ValueError(f"--out {args.out!r} holds no runs/ folder: nothing to tabulate")
    start = time.perf_counter()
    report = module.partial_report(out, paper_scale=extra.get("paper_scale", False),
                                   quick=args.quick, seeds=args.seeds)
    report.wall_time_s = time.perf_counter() - start
    from precise_insert.experiments.report import write_report

    write_report(report, out)
    return report.to_json()


def format_human(result: dict) -> str:
    """The table, ours beside the paper, under a header naming the columns."""
    lines = [
        f"{result['experiment']} ({'quick' if result['quick'] else 'full'}), "
        f"seeds {result['seeds']}, {result['wall_time_s']:.0f} s",
        f"  {'method':34s} {'task':14s} {'metric':28s} {'ours':>9s} {'paper':>9s}",
    ]
    for r in result["rows"]:
        ours = "—" if r["ours"] is None else f"{r['ours']:.4g}"
        paper = "—" if r["paper"] is None else f"{r['paper']:.4g}"
        lines.append(
            f"  {r['method']:34s} {r['task']:14s} {r['metric']:28s} {ours:>9s} {paper:>9s}"
        )
    lines.extend(f"  figure: {f}" for f in result["figures"])
    return "\n".join(lines)
