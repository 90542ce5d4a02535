"""The ``precise-insert`` command line.

Common options (``--scenario``, ``--scenario-file``, ``--set``, ``--seed``,
``--json``) are parsed here; each subcommand lives in a module of
``precise_insert.commands`` (and ``bench NAME`` in ``precise_insert.benchmarks``)
exposing ``add_arguments(parser)``, ``run(args, scenario) -> dict`` and
``format_human(result) -> str``. Bad input becomes one line on stderr and exit
code 2; a run that fails becomes one line and exit code 1. No tracebacks.
"""

import argparse
import importlib
import json
import math
import os
import sys
from collections.abc import Sequence

COMMANDS = {
    "demo": ("precise_insert.commands.demo", "run one insertion with the built-in strategy"),
    "analyze": (
        "precise_insert.commands.analyze",
        "controller analysis: impedance|hybrid|admittance|design|contact|validate",
    ),
    "demos": ("precise_insert.commands.demos", "record scripted demonstrations"),
    "train": ("precise_insert.commands.train", "train a learner: dqfd|naf|td3"),
    "evaluate": ("precise_insert.commands.evaluate", "evaluate a trained run folder"),
    "experiment": ("precise_insert.commands.experiment", "run a seed paper's headline experiment"),
}
BENCHMARKS = {
    "sim": "simulation speed and physical fidelity per preset (and a MuJoCo peer)",
    "controllers": "controller cost per step and real-time factors",
    "estimator": "EKF vs momentum observer against the true contact wrench",
    "env": "environment steps per second and vector speed-up",
    "gmr_policy": "the GMR initial policy alone on pin_header (seed 001)",
    "learners": "learner updates/s vs stable-baselines3; PER vs cpprb",
}


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, no usage dump
        raise CliError(f"{self.prog}: {message}")


def _add_common(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("scenario")
    group.add_argument("--scenario", metavar="NAME", help="preset name (see `precise-insert list`)")
    group.add_argument("--scenario-file", metavar="FILE", help="YAML scenario over the preset")
    group.add_argument(
        "--set",
        dest="overrides",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="override one field, e.g. --set hole.clearance=2e-5 (repeatable)",
    )
    group.add_argument(
        "--seed", type=int, help="seed of every random draw (overrides the scenario)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (subcommands import lazily at run time)."""
    parser = _Parser(prog="precise-insert", description=__doc__.splitlines()[0])
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (module, help_text) in COMMANDS.items():
        sub = subparsers.add_parser(name, help=help_text)
        _add_common(sub)
        sub.set_defaults(_module=module)
        _module_add_arguments(module, sub)
    bench = subparsers.add_parser("bench", help="run a benchmark and print its table")
    bench_sub = bench.add_subparsers(dest="bench_name", required=True, parser_class=_Parser)
    for name, help_text in BENCHMARKS.items():
        sub = bench_sub.add_parser(name, help=help_text)
        _add_common(sub)
        module = f"precise_insert.benchmarks.{name}"
        sub.set_defaults(_module=module)
        _module_add_arguments(module, sub)
    listing = subparsers.add_parser("list", help="list scenario presets")
    listing.add_argument("--json", action="store_true")
    listing.set_defaults(_module=None)
    return parser


def _module_add_arguments(module: str, parser: argparse.ArgumentParser) -> None:
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name != module:
            raise
        parser.set_defaults(_missing=True)
        return
    if hasattr(mod, "add_arguments"):
        mod.add_arguments(parser)


def scenario_from_args(args: argparse.Namespace):
    """Build the validated Scenario named by the common options."""
    from precise_insert.scenarios import (
        DEFAULT_SCENARIO,
        apply_overrides,
        load_scenario,
        make_scenario,
    )

    scenario = make_scenario(args.scenario or DEFAULT_SCENARIO)
    if args.scenario_file:
        scenario = load_scenario(args.scenario_file, defaults=scenario)
    overrides = list(args.overrides or [])
    if getattr(args, "command", "") == "train":  # learner./env.KEY=VALUE: learner, env config
        overrides = [o for o in overrides if not o.startswith(("learner.", "env."))]
    if overrides:
        scenario = apply_overrides(scenario, overrides)
    if args.seed is not None:
        if args.seed < 0:
            raise ValueError(f"--seed must be >= 0, got {args.seed}")
        scenario.seed = args.seed
    return scenario.validate()


def _finite_json(value):
    """Replace non-finite floats by None so the output is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_json(v) for v in value]
    return value


def _run(args: argparse.Namespace) -> int:
    if args.command == "list":
        from precise_insert.scenarios import make_scenario, preset_names

        rows = {name: make_scenario(name).description for name in preset_names()}
        print(json.dumps(rows) if args.json else "\n".join(f"{k:16s} {v}" for k, v in rows.items()))
        return 0
    if getattr(args, "_missing", False):
        raise CliError(f"{args._module} is not available in this version")
    scenario = scenario_from_args(args)
    module = importlib.import_module(args._module)
    result = module.run(args, scenario)
    if args.json:
        print(json.dumps(_finite_json(result), allow_nan=False))
    else:
        print(module.format_human(result))
    failure = result.get("failure") if isinstance(result, dict) else None
    if failure:  # the result is printed; the reason goes to stderr as one line
        print(f"precise-insert: run failed: {_one_line(failure)}", file=sys.stderr)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``precise-insert`` console script."""
    try:
        args = build_parser().parse_args(argv)
        return _run(args)
    except CliError as err:
        print(str(err), file=sys.stderr)
        return 2
    except (ValueError, TypeError, OSError) as err:  # bad input, unreadable/unwritable path
        print(f"precise-insert: error: {_one_line(err)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("precise-insert: interrupted", file=sys.stderr)
        return 130
    except RuntimeError as err:  # a simulation that failed: say why, no traceback
        print(f"precise-insert: run failed: {_one_line(err)}", file=sys.stderr)
        return 1
    except Exception as err:  # a defect: still one line (set PRECISE_INSERT_DEBUG=1 to raise)
        if os.environ.get("PRECISE_INSERT_DEBUG"):
            raise
        print(
            f"precise-insert: internal error: {type(err).__name__}: {_one_line(err)}",
            file=sys.stderr,
        )
        return 1


def _one_line(err: BaseException) -> str:
    """The first non-empty line of ``err``'s message (its type name when empty)."""
    lines = [line for line in str(err).strip().splitlines() if line.strip()]
    return lines[0] if lines else type(err).__name__


if __name__ == "__main__":
    sys.exit(main())
