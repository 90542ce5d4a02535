"""Every layer below ``learning`` imports without torch (each module of it, in a fresh process)."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TORCH_FREE_LAYERS = (
    "models_sdf",
    "scenarios",
    "station",
    "controllers",
    "estimation",
    "envs",
    "rewards",
    "policies",
    "strategies",
    "demos",
)
# Imports every module of the layer (a package's __init__ may be lazy), then
# reports what it pulled in.
_PROBE = """
import importlib, pkgutil, sys
layer = importlib.import_module("precise_insert." + sys.argv[1])
names = [layer.__name__]
if hasattr(layer, "__path__"):
    names += [m.name for m in pkgutil.walk_packages(layer.__path__, layer.__name__ + ".")]
for name in names:
    importlib.import_module(name)
print(len(names), "torch" in sys.modules, [m for m in sys.modules if m.startswith("torch")][:3])
"""


@pytest.mark.parametrize("layer", TORCH_FREE_LAYERS)
def test_layer_imports_without_torch(layer):
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])
    )
    res = subprocess.run(
        [sys.executable, "-c", _PROBE, layer],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=300,
    )
    assert res.returncode == 0, f"import of precise_insert.{layer} failed:\n{res.stderr}"
    count, torch_loaded, some = res.stdout.split(maxsplit=2)
    assert int(count) >= 1, res.stdout
    assert torch_loaded == "False", f"precise_insert.{layer} pulled in torch: {some}"
