"""The import direction of docs/ARCHITECTURE.md, checked over every module's AST.

Layers, top to bottom (a module may import its own layer and anything lower):

    experiments → learning → demos → {envs, testing} → {rewards, policies, strategies}
    → {controllers, estimation, run_monitor} → station → {scenarios, fidelity}
    → {configs, models_sdf} → {checks, atomic}

``commands/``, ``cli.py``, ``benchmarks/`` and the ``models_sdf/tools/``
scripts sit on top and may import anything. The package root
(``precise_insert/__init__.py``, lazy and import-free) may be imported by all.
Imports inside functions count the same as module-level ones. Peers of one
layer (e.g. controllers and estimation) do not import each other.
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "precise_insert"

RANK = {
    "experiments": 9,
    "learning": 8,
    "demos": 7,
    "envs": 6,
    "testing": 6,
    "rewards": 5,
    "policies": 5,
    "strategies": 5,
    "controllers": 4,
    "estimation": 4,
    "run_monitor": 4,
    "station": 3,
    "scenarios": 2,
    "fidelity": 2,
    "configs": 1,
    "models_sdf": 1,
    "checks": 0,
    "atomic": 0,
}
TOP = {"commands", "cli", "benchmarks", "__main__"}
TOP_PREFIXES = ("models_sdf.tools",)
TORCH_FROM_RANK = RANK["learning"]
GYMNASIUM_FROM_RANK = RANK["envs"]


def _module_name(path: Path, package: Path) -> str:
    parts = list(path.relative_to(package.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path, package_dir: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``path``, nested ones included."""
    module = _module_name(path, package_dir)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            found.append((node.lineno, name))
            if name == "precise_insert":  # from precise_insert import demos
                found += [(node.lineno, f"precise_insert.{a.name}") for a in node.names]
    return found


def _layer(module: str) -> str | None:
    """The layer name of a precise_insert module; None for the package root."""
    rest = module.split(".", 1)[1] if "." in module else ""
    if not rest:
        return None
    if rest.startswith(TOP_PREFIXES):
        return "__top__"
    head = rest.split(".")[0]
    return "__top__" if head in TOP else head


def _violations(path: Path, package: Path = PACKAGE) -> list[str]:
    """Every import of ``path`` (a file under ``package``) against the layering, as messages."""
    own = _layer(_module_name(path, package))
    if own == "__top__":
        return []
    if own is None:  # the package root: lazy, imports nothing of the package
        own, rank = "precise_insert (root)", -1
    elif own not in RANK:
        return [f"{path}: layer {own!r} is not in the layering (add it to RANK and the docs)"]
    else:
        rank = RANK[own]
    out = []
    for line, name in _imports(path, package):
        where = f"{path.relative_to(package.parent)}:{line}"
        root = name.split(".")[0]
        if root == "torch" and rank < TORCH_FROM_RANK:
            out.append(f"{where}: layer {own!r} imports torch (only learning and above may)")
        if root == "gymnasium" and rank < GYMNASIUM_FROM_RANK:
            out.append(f"{where}: layer {own!r} imports gymnasium (only envs and above may)")
        if root != "precise_insert":
            continue
        target = _layer(name)
        if target is None or target == own:
            continue
        if target == "__top__" or target not in RANK:
            out.append(f"{where}: layer {own!r} imports {name!r} from outside the layering")
        elif RANK[target] >= rank:
            out.append(
                f"{where}: layer {own!r} (rank {rank}) imports {name!r} (rank "
                f"{RANK[target]}): imports must point down"
            )
    return out


def _files() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_every_module_imports_down_the_layers():
    problems = [v for path in _files() for v in _violations(path)]
    assert not problems, "layering violations:\n" + "\n".join(problems)


def test_every_package_module_is_in_a_layer():
    assert len(_files()) > 50, f"found only {len(_files())} modules under {PACKAGE}"
    layers = {_layer(_module_name(p, PACKAGE)) for p in _files()} - {None, "__top__"}
    assert layers <= set(RANK), f"modules outside every layer: {sorted(layers - set(RANK))}"


@pytest.mark.parametrize(
    ("source", "code", "expected"),
    [
        ("envs/x.py", "from precise_insert.learning import core", "imports must point down"),
        ("envs/x.py", "def f():\n    import precise_insert.demos.recorder", "must point down"),
        ("controllers/x.py", "from ..estimation import observers", "must point down"),
        ("rewards.py", "import torch", "imports torch"),
        ("station.py", "import gymnasium as gym", "imports gymnasium"),
        ("demos/x.py", "from precise_insert import learning", "must point down"),
        ("scenarios.py", "from precise_insert.cli import main", "outside the layering"),
        ("__init__.py", "from precise_insert.scenarios import Scenario", "must point down"),
    ],
)
def test_checker_catches_upward_imports(tmp_path, source, code, expected):
    # The checker itself must fail on an upward import, also inside a function
    # and in relative form; a fake package tree stands in for precise_insert.
    fake = tmp_path / "precise_insert"
    target = fake / source
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(code + "\n")
    found = _violations(target, fake)
    assert any(expected in v for v in found), f"{source}: {code!r} gave {found}"


def test_checker_accepts_downward_and_peer_internal_imports(tmp_path):
    fake = tmp_path / "precise_insert"
    cases = {
        "envs/x.py": "from precise_insert.rewards import sparse_reward\nimport gymnasium",
        "learning/x.py": "import torch\nfrom precise_insert.demos import recorder",
        "benchmarks/x.py": "from precise_insert.learning import core",
        "controllers/x.py": "from .impedance import add_impedance",
        "demos/x.py": "import precise_insert",
    }
    for source, code in cases.items():
        target = fake / source
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(code + "\n")
        found = _violations(target, fake)
        assert found == [], f"{source}: {code!r} flagged {found}"
