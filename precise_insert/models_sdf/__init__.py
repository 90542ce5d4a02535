"""Robot models shipped with precise_insert and generators for parametric parts.

Shipped models live in this folder, declared as the ROS package
``precise_insert`` by ``package.xml``; register it with
:func:`add_models_package` and load them as ``package://precise_insert/...``:

- :data:`STAGE_URL`: 6-axis micro-assembly stage, model ``micro_stage``.
- :data:`ARM_URL`: 7-DOF Panda-like arm, model ``arm7``; :data:`ARM_HOME_Q`.

Parts are generated on demand into a cache directory (never into the package)
by :func:`write_peg` and :func:`write_hole`. Importing this module does not
import Drake.
"""

import math
from pathlib import Path
from typing import Any

import numpy as np

from precise_insert.models_sdf.parts.hole import write_hole
from precise_insert.models_sdf.parts.peg import write_peg

PACKAGE_NAME = "precise_insert"
PACKAGE_DIR = Path(__file__).resolve().parent
PACKAGE_XML = PACKAGE_DIR / "package.xml"

STAGE_URL = f"package://{PACKAGE_NAME}/robots/micro_stage.sdf"
ARM_URL = f"package://{PACKAGE_NAME}/robots/arm7.sdf"

#: Arm home configuration, rad, (7,). At this q the ``arm_flange`` frame is at
#: p_W = (0.5, 0, 0.2) m with its z axis along −z_W and its x axis along +x_W
#: (arm_link0 welded at the world origin), so ``ft_sensor`` is at z = 0.17 m:
#: a part up to 0.06 m long held at ft_sensor stands ≥ 10 mm above a hole top at z = 0.1 m.
ARM_HOME_Q = np.array([0.0, 0.280564, 0.0, -2.39834, 0.0, 2.678904, 0.0])

__all__ = [
    "ARM_HOME_Q",
    "ARM_URL",
    "PACKAGE_NAME",
    "PACKAGE_XML",
    "STAGE_URL",
    "add_models_package",
    "facet_error",
    "write_hole",
    "write_peg",
]


def add_models_package(parser: Any) -> None:
    """Register this package's ``package.xml`` with a Drake parser's package map.

    Idempotent: calling it twice on one parser is fine.

    Args:
        parser: a ``pydrake.multibody.parsing.Parser``.

    Raises:
        TypeError: ``parser`` has no ``package_map()``.
        ValueError: the parser already maps ``precise_insert`` to another folder.
    """
    if not hasattr(parser, "package_map"):
        raise TypeError(f"parser must be a pydrake Parser, got {type(parser).__name__}")
    package_map = parser.package_map()
    if package_map.Contains(PACKAGE_NAME):
        existing = Path(package_map.GetPath(PACKAGE_NAME)).resolve()
        if existing != PACKAGE_DIR:
            raise ValueError(
                f"parser already maps package {PACKAGE_NAME!r} to {str(existing)!r}, "
                f"not {str(PACKAGE_DIR)!r}"
            )
        return
    package_map.AddPackageXml(str(PACKAGE_XML))


def facet_error(radius: float, resolution_hint: float) -> float:
    """Radial error of a circle meshed with edges of length ``resolution_hint``.

    With n = ⌈2πr/h⌉ edges the polygon's inscribed circle lies r(1 − cos(π/n))
    inside the circumscribed one. (Drake's hydroelastic meshing uses at least
    3 edges; n is clamped to ≥ 3 so the formula stays meaningful for h > 2πr/3.)

    Args:
        radius: r, circle radius, m (> 0).
        resolution_hint: h, target edge length, m (> 0).

    Returns:
        The facet error, m.

    Raises:
        TypeError: a value is not a real number.
        ValueError: a value is not finite or not positive.
    """
    for name, value in (("radius", radius), ("resolution_hint", resolution_hint)):
        if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise TypeError(f"{name} must be a number, got {value!r}")
        if not math.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    n = max(3, math.ceil(2.0 * math.pi * radius / resolution_hint))
    return float(radius * (1.0 - math.cos(math.pi / n)))
