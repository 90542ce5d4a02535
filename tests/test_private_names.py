"""No ``_private`` name crosses a module boundary, checked over every module's AST.

A module may import a ``_name`` only from itself (never from another
precise_insert module), and a ``_module`` (``envs/_core.py``) only from inside
the package that holds it. What another module needs is made public there.
Imports inside functions count the same as module-level ones.

``KNOWN`` lists the exceptions left in folders this check did not own when it
was written (issue 25); each entry must still exist, so the list only shrinks.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "precise_insert"

_C = "precise_insert.controllers."
KNOWN = {  # controllers/ is edited by its own tasks: make these public there, then drop them
    (_C + "analysis_design", _C + "analysis._task_force_dirs"),
    (_C + "analysis_design", _C + "analysis._timing"),
    (_C + "analysis_design_nlp", _C + "analysis._task_force_dirs"),
    (_C + "analysis_design_nlp", _C + "analysis_design._Evaluator"),
    (_C + "analysis_design_nlp", _C + "analysis_design._worst"),
    (_C + "analysis_validate", _C + "contact_stiffness._press_offset"),
}


def _private(part: str) -> bool:
    return part.startswith("_") and not (part.startswith("__") and part.endswith("__"))


def _module_name(path: Path, package: Path) -> str:
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _crossings(path: Path, package: Path = PACKAGE) -> list[tuple[int, str, str]]:
    """(line, importing module, imported private name) for every crossing in ``path``."""
    module = _module_name(path, package)
    own_package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    root = package.name
    found = []

    def check_module(line: int, name: str) -> None:
        parts = name.split(".")
        for i, part in enumerate(parts):
            holder = ".".join(parts[:i])  # the package that holds the private module
            if _private(part) and not (own_package + ".").startswith(holder + "."):
                found.append((line, module, ".".join(parts[: i + 1])))
                return

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == root:
                    check_module(node.lineno, alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = own_package.split(".")[: len(own_package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            if name.split(".")[0] != root:
                continue
            check_module(node.lineno, name)
            if name == module:
                continue
            for alias in node.names:
                if _private(alias.name):
                    found.append((node.lineno, module, f"{name}.{alias.name}"))
    return found


def test_no_private_name_is_imported_across_modules():
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) > 50
    crossings = [(p, *c) for p in files for c in _crossings(p)]
    new = [
        f"{p.relative_to(PACKAGE.parent)}:{line}: {mod} imports private {name!r} "
        "(make it public where it is defined)"
        for p, line, mod, name in crossings if (mod, name) not in KNOWN
    ]
    assert not new, "private names crossing a module boundary:\n" + "\n".join(new)
    stale = KNOWN - {(mod, name) for _, _, mod, name in crossings}
    assert not stale, f"fixed; drop from KNOWN: {sorted(stale)}"


@pytest.mark.parametrize(
    ("source", "code", "bad"),
    [
        ("experiments/x.py", "from precise_insert.learning.core import _helper", "_helper"),
        ("experiments/x.py", "def f():\n    from precise_insert.envs._core import g", "_core"),
        ("experiments/x.py", "import precise_insert.envs._core", "_core"),
        ("envs/x.py", "from ._core import _StationSim", "_StationSim"),
        ("learning/x.py", "from .replay import _Ring", "_Ring"),
    ],
)
def test_checker_catches_crossings(tmp_path, source, code, bad):
    fake = tmp_path / "precise_insert"
    target = fake / source
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(code + "\n")
    found = _crossings(target, fake)
    assert any(name.endswith(bad) for _, _, name in found), f"{code!r} gave {found}"


def test_checker_accepts_public_names_and_private_modules_of_its_own_package(tmp_path):
    fake = tmp_path / "precise_insert"
    cases = {
        "envs/insertion.py": "from precise_insert.envs._core import build_station_sim",
        "envs/skill.py": "from ._core import load_env_scenario",
        "experiments/sweep.py": "from precise_insert.experiments._ray_backend import run",
        "experiments/s002.py": "from precise_insert.envs import load_env_scenario",
        "learning/core.py": "from precise_insert.learning.core import __all__",
    }
    for source, code in cases.items():
        target = fake / source
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(code + "\n")
        assert _crossings(target, fake) == [], f"{source}: {code!r} flagged"
