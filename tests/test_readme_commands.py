"""Every command of the README (and of ``precise-insert --help``'s examples) runs.

The README's command-line block is a synopsis (``ALGO``, ``N``, ``DIR``,
``[...]``): :data:`RUNNABLE` gives each synopsis line the concrete command,
with a small budget, that stands for it, and a test fails when the README
gains a command that has none. Fast ones run by default; the others are
``slow`` (over ~20 s) or ``training`` (learning runs, which CI skips).
"""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

FAST, SLOW, TRAINING = "fast", "slow", "training"

# README synopsis line (its first words) -> (concrete argv after precise-insert, speed).
# Commands run in one temporary folder, in this order (demos before train dqfd, train
# before evaluate).
RUNNABLE = {
    "list": (["list", "--json"], FAST),
    "demo": (["demo", "--duration", "0.05", "--json"], FAST),
    "analyze": (["analyze", "admittance", "--scenario", "micro_peg", "--json"], SLOW),
    "demos record": (["demos", "record", "--scenario", "micro_peg", "--episodes", "1",
                      "--max-steps", "5", "--out", "demos.npz", "--json"], FAST),
    "train": (["train", "dqfd", "--demos", "demos.npz", "--steps", "5",
               "--max-episode-steps", "5", "--out", "run_dqfd", "--json"], FAST),
    "evaluate": (["evaluate", "run_dqfd", "--episodes", "1", "--json"], FAST),
    "bench transfer": (["bench", "transfer", "--run", "run_train_tier", "--episodes", "1",
                        "--json"], FAST),
    "experiment": (["experiment", "s000", "--quick", "--out", "s000", "--json"], TRAINING),
    "bench sim": (["bench", "sim", "--json"], SLOW),
    "bench controllers": (["bench", "controllers", "--presets", "round_peg_20um",
                           "--sim-time", "0.05", "--repeats", "10", "--rounds", "1",
                           "--json"], SLOW),
    "bench estimator": (["bench", "estimator", "--json"], SLOW),
    "bench env": (["bench", "env", "--json"], SLOW),
    "bench learners": (["bench", "learners", "--json"], TRAINING),
    "analyze design": (["analyze", "design", "--scenario", "micro_peg", "--discretization",
                        "sap", "--method", "nlp", "--json"], SLOW),
}


def _readme_commands() -> list[str]:
    """Every ``precise-insert ...`` line in the README's code blocks (``$ `` stripped)."""
    lines = []
    for block in re.findall(r"```[a-z]*\n(.*?)```", README.read_text(), re.S):
        for line in block.splitlines():
            line = line.strip().removeprefix("$ ")
            if line.startswith(("precise-insert ", ".venv/bin/precise-insert ")):
                lines.append(line.split("#")[0].strip())
    return lines


def _key(command: str) -> str:
    words = command.split()[1:]
    for n in (2, 1):
        key = " ".join(words[:n])
        if key in RUNNABLE:
            return key
    return ""


def _help_examples() -> list[list[str]]:
    """The ``examples:`` lines of ``precise-insert --help``, with small budgets."""
    from precise_insert.cli import _DESCRIPTION

    examples = _DESCRIPTION.split("examples:", 1)[1].strip().splitlines()
    out = []
    for line in examples:
        argv = shlex.split(line)[1:]
        for flag, small in (("--steps", "200"), ("--episodes", "1")):
            if flag in argv:
                argv[argv.index(flag) + 1] = small
        out.append(argv)
    return out


def _run(argv: list[str], cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "precise_insert.cli", *argv], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def test_every_readme_command_has_a_runnable_form():
    commands = _readme_commands()
    assert len(commands) >= 10, f"README lost its command-line block: {commands}"
    missing = [c for c in commands if c.startswith("precise-insert") and not _key(c)]
    assert not missing, (f"README commands with no runnable form in RUNNABLE "
                         f"(tests/test_readme_commands.py): {missing}")


def test_readme_command_options_exist_in_the_parser():
    """Each ``--flag`` the README prints is one the subcommand's parser knows."""
    from precise_insert.cli import build_parser

    parser = build_parser()
    unknown = []
    for command in _readme_commands():
        words = [w.strip("[]|") for w in command.split()[1:]]
        positional = [w for w in words[:2] if w and not w.startswith("-")]
        sub = parser
        for name in positional:  # subcommand, then bench NAME / demos record
            actions = [a for a in sub._actions if a.choices and isinstance(a.choices, dict)]
            if not actions or name not in actions[0].choices:
                break
            sub = actions[0].choices[name]
        known = {s for a in sub._actions for s in a.option_strings}
        unknown += [f"{command!r}: {w}" for w in words
                    if w.startswith("--") and w.split("=")[0] not in known]
    assert not unknown, f"README options the parser does not know: {unknown}"


def _params(speed: str):
    mark = {SLOW: pytest.mark.slow, TRAINING: pytest.mark.training}.get(speed)
    return [pytest.param(k, marks=mark) if mark else k
            for k, (_, s) in RUNNABLE.items() if s == speed]


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("readme")


@pytest.mark.parametrize("key", [k for k, (_, s) in RUNNABLE.items() if s == FAST])
def test_fast_readme_command_runs(key, workdir):
    argv, _ = RUNNABLE[key]
    if key == "evaluate" and not (workdir / "run_dqfd").exists():
        _run(RUNNABLE["demos record"][0], workdir)
        _run(RUNNABLE["train"][0], workdir)
    if key in ("train", "bench transfer") and not (workdir / "demos.npz").exists():
        _run(RUNNABLE["demos record"][0], workdir)
    if key == "bench transfer":  # a run trained on micro_peg's train tier
        _run([*RUNNABLE["train"][0][:-3], "--set", "fidelity=train", "--out", "run_train_tier",
              "--json"], workdir)
    proc = _run(argv, workdir)
    assert proc.returncode == 0, (f"README command {key!r} as `precise-insert "
                                  f"{shlex.join(argv)}` failed: {proc.stderr[-2000:]}")
    assert proc.stdout.strip().startswith(("{", "[")), (
        f"{key!r} --json printed no JSON object: {proc.stdout[:300]!r}")


@pytest.mark.parametrize("key", _params(SLOW) + _params(TRAINING))
def test_long_readme_command_runs(key, tmp_path):
    argv, _ = RUNNABLE[key]
    proc = _run(argv, tmp_path, timeout=3600)
    assert proc.returncode == 0, (f"README command {key!r} as `precise-insert "
                                  f"{shlex.join(argv)}` failed: {proc.stderr[-2000:]}")


def test_top_level_help_examples_run(tmp_path):
    examples = _help_examples()
    assert examples, "precise-insert --help lost its examples"
    for argv in examples:
        if argv[0] == "demo":
            argv = [*argv, "--duration", "0.05"]
        proc = _run(argv if argv[0] == "list" else [*argv, "--quiet"], tmp_path)
        assert proc.returncode == 0, (f"--help example `precise-insert {shlex.join(argv)}` "
                                      f"failed: {proc.stderr[-2000:]}")


def _learner_snippet(steps: int) -> str:
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) == 4, (
        f"README has {len(blocks)} Python blocks; tests/test_readme.py runs three "
        "(station, env, learner), tests/learning/test_policy_system.py the fourth (policy "
        "system): add a test for a new one")
    code = blocks[2]
    assert "trainer.learn(2_000)" in code, "learner snippet's budget changed: update this test"
    return code.replace("trainer.learn(2_000)", f"trainer.learn({steps})").replace(
        "evaluate(episodes=3)", "evaluate(episodes=1)")


def test_readme_learner_snippet_runs_small_and_refuses_its_folder_twice(tmp_path):
    code = _learner_snippet(250)
    first = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                           text=True, timeout=600)
    assert first.returncode == 0, f"learner snippet (250 steps) failed: {first.stderr[-2000:]}"
    assert re.search(r"mean return: -?[0-9.]+", first.stdout), first.stdout
    assert "step" in first.stderr, f"no tqdm progress on stderr: {first.stderr[-500:]!r}"
    run_dir = tmp_path / "runs" / "td3_pendulum"
    held = sorted(p.name for p in run_dir.iterdir())
    assert (run_dir / "progress.csv").exists() and (run_dir / "final").is_dir(), (
        f"snippet's run folder lacks what the README says: {held}")
    before = (run_dir / "progress.csv").read_text()
    second = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                            text=True, timeout=600)
    assert second.returncode != 0 and "already holds a run" in second.stderr, (
        f"the snippet reran into its own folder: rc {second.returncode}, "
        f"{second.stderr[-500:]!r}")
    assert (run_dir / "progress.csv").read_text() == before, (
        "the refused rerun changed progress.csv")


# Wall-clock figures a quoted output may carry: compared as "<t> s".
_WALL = re.compile(r"\b\d+(?:\.\d+)? s \(shipped")


def _quoted_outputs() -> list[tuple[str, str]]:
    """(command, printed text) of every README block that starts ``$ precise-insert ...``."""
    out = []
    for block in re.findall(r"```[a-z]*\n(.*?)```", README.read_text(), re.S):
        first, _, rest = block.partition("\n")
        if first.startswith("$ precise-insert "):
            out.append((first.removeprefix("$ "), rest.rstrip("\n")))
    return out


def test_readme_quotes_outputs():
    assert len(_quoted_outputs()) >= 2, "the README's analyze examples are gone"


@pytest.mark.slow
@pytest.mark.parametrize(("command", "quoted"), _quoted_outputs(), ids=lambda v: v[:60])
def test_readme_quoted_output_is_what_the_tool_prints(command, quoted):
    argv = shlex.split(command)[1:]
    proc = subprocess.run([sys.executable, "-m", "precise_insert.cli", *argv],
                          capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr
    printed = _WALL.sub("<t> s (shipped", proc.stdout.rstrip("\n"))
    assert printed == _WALL.sub("<t> s (shipped", quoted), (
        f"README quotes for `{command}`:\n{quoted}\nthe tool prints:\n{proc.stdout}"
    )
