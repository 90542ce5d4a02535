"""The ``precise-insert`` command line.

Common options (``--scenario``, ``--scenario-file``, ``--set``, ``--seed``,
``--json``) are parsed here; each subcommand lives in a module of
``precise_insert.commands`` (and ``bench NAME`` in ``precise_insert.benchmarks``)
exposing ``add_arguments(parser)``, ``run(args, scenario) -> dict`` and
``format_human(result) -> str``. Bad input becomes one line on stderr and exit
code 2; a run that fails becomes one line and exit code 1. No tracebacks.
"""

import argparse
import copy
import importlib
import json
import math
import os
import sys
from collections.abc import Sequence

_DESCRIPTION = """\
The precise-insert command line: Drake insertion scenarios, controllers,
demonstrations, learners, experiments and benchmarks.

Every subcommand except `list` takes --json (one JSON object on stdout) and
--quiet (no progress bars; --json implies it); those that simulate a chosen
scenario also take --scenario NAME, --scenario-file FILE.yaml, --set KEY=VALUE
and --seed N (`precise-insert SUBCOMMAND --help` lists its own). Errors print
one line on stderr and exit with code 2; a failed run exits with code 1.

examples:
  precise-insert list
  precise-insert demo --scenario round_peg_20um
  precise-insert train td3 --env Pendulum-v1 --steps 2000 --out runs/td3
  precise-insert evaluate runs/td3 --episodes 3
"""

COMMANDS = {
    "demo": ("precise_insert.commands.demo", "run one insertion with the built-in strategy"),
    "analyze": (
        "precise_insert.commands.analyze",
        "controller analysis: impedance|hybrid|admittance|design|contact|validate",
    ),
    "demos": ("precise_insert.commands.demos", "record scripted demonstrations"),
    "train": (
        "precise_insert.commands.train",
        "train a learner: dqfd|naf|td3|td3-recurrent|ddpg|qg-ddpg|sb3-sac|sb3-td3|sb3-ppo",
    ),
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
    "transfer": "a run trained on a train tier, evaluated on it and on the faithful preset",
}


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps descriptions as written and appends ``(default: X)`` to every option
    whose default says something (not None, False, "" or [], and not already
    stated in the help text)."""

    def _format_action(self, action: argparse.Action) -> str:
        if not action.help and self._shows_default(action):  # no help text: the default alone
            action = copy.copy(action)
            action.help = "(default: %(default)s)"
        return super()._format_action(action)

    @staticmethod
    def _shows_default(action: argparse.Action) -> bool:
        default = action.default
        return not (
            not action.option_strings
            or default is argparse.SUPPRESS
            or default is None
            or default is False
            or default == ""
            or default == []
        )

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if not self._shows_default(action) or "(default" in text or "default:" in text:
            return text
        return f"{text} (default: %(default)s)" if text else "(default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> None:  # one line, no usage dump
        raise CliError(f"{self.prog}: {message}")


def _add_output(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--quiet", action="store_true", help="no progress bars on stderr (--json implies it)"
    )


def _add_common(parser: argparse.ArgumentParser, *, scenario_options: bool = True) -> None:
    """--scenario/--scenario-file/--set/--seed, then --json/--quiet.

    ``scenario_options=False`` (a command that fixes its own scenarios) keeps
    the scenario options out of ``--help``; they still parse, so that the
    command can refuse them with a message saying what to use instead.
    """
    hidden = not scenario_options
    group = parser.add_argument_group("scenario") if scenario_options else parser

    def text(help_text: str) -> str:
        return argparse.SUPPRESS if hidden else help_text

    group.add_argument(
        "--scenario", metavar="NAME", help=text("preset name (see `precise-insert list`)")
    )
    group.add_argument(
        "--scenario-file", metavar="FILE", help=text("YAML scenario over the preset")
    )
    group.add_argument(
        "--set",
        dest="overrides",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help=text("override one scenario field, e.g. --set hole.clearance=2e-5 (repeatable)"),
    )
    group.add_argument(
        "--seed", type=int, help=text("seed of every random draw (overrides the scenario)")
    )
    _add_output(parser)


def progress_enabled(args: argparse.Namespace) -> bool:
    """Whether a command shows tqdm progress on stderr (off with --json or --quiet)."""
    return not (getattr(args, "json", False) or getattr(args, "quiet", False))


def progress_wrapper(args: argparse.Namespace, *, desc: str, unit: str = "it"):
    """``f(iterable) -> iterable`` showing a tqdm bar on stderr; None with --json/--quiet."""
    if not progress_enabled(args):
        return None

    def wrap(iterable):
        from tqdm import tqdm

        return tqdm(iterable, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True)

    return wrap


def with_progress(args: argparse.Namespace, items, *, desc: str, unit: str = "it"):
    """``items``, shown as a tqdm bar on stderr unless --json/--quiet."""
    wrap = progress_wrapper(args, desc=desc, unit=unit)
    return items if wrap is None else wrap(items)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (subcommands import lazily at run time)."""
    parser = _Parser(prog="precise-insert", description=_DESCRIPTION)
    subparsers = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (module, help_text) in COMMANDS.items():
        sub = subparsers.add_parser(name, help=help_text, description=help_text)
        _module_add_arguments(module, sub)
    bench = subparsers.add_parser("bench", help="run a benchmark and print its table")
    bench_sub = bench.add_subparsers(dest="bench_name", required=True, parser_class=_Parser)
    for name, help_text in BENCHMARKS.items():
        sub = bench_sub.add_parser(name, help=help_text, description=help_text)
        _module_add_arguments(f"precise_insert.benchmarks.{name}", sub)
    listing = subparsers.add_parser("list", help="list scenario presets (no scenario options)")
    listing.add_argument("--json", action="store_true", help="print one JSON object")
    listing.set_defaults(_module=None)
    return parser


def _module_add_arguments(module: str, parser: argparse.ArgumentParser) -> None:
    """The common options (the scenario group unless the module sets
    ``SCENARIO_OPTIONS = False``), then the module's own."""
    parser.set_defaults(_module=module)
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as err:
        if err.name != module:
            raise
        _add_common(parser)
        parser.set_defaults(_missing=True)
        return
    _add_common(parser, scenario_options=getattr(mod, "SCENARIO_OPTIONS", True))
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
        print(_note_first(module.format_human(result), result))
    failure = result.get("failure") if isinstance(result, dict) else None
    if failure:  # the result is printed; the reason goes to stderr as one line
        print(f"precise-insert: run failed: {_one_line(failure)}", file=sys.stderr)
        return 1
    return 0


def _note_first(text: str, result) -> str:
    """Move a result's ``note`` line (e.g. bench estimator's preset substitution) from
    wherever ``format_human`` put it to the top of ``text``."""
    note = result.get("note") if isinstance(result, dict) else None
    if not isinstance(note, str) or not note:
        return text
    lines = [line for line in text.splitlines() if line.strip() != note.strip()]
    return "\n".join([f"note: {note}", *lines])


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
