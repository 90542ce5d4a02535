"""Small helpers that format SDF fragments (inertia, poses, visuals).

Shared by the robot generators in this folder and by the part generators. No
Drake import: these only build text.
"""

from collections.abc import Sequence

import numpy as np

SDF_HEADER = '<?xml version="1.0"?>\n<sdf version="1.9" xmlns:drake="http://drake.mit.edu">\n'


def fmt(value: float) -> str:
    """Format a float compactly and exactly enough for SDF (17 significant digits)."""
    return f"{float(value):.17g}"


def pose(
    xyz: Sequence[float], rpy: Sequence[float] = (0.0, 0.0, 0.0), relative_to: str = ""
) -> str:
    """An SDF ``<pose>`` element, metres and radians (roll, pitch, yaw)."""
    attr = f' relative_to="{relative_to}"' if relative_to else ""
    values = " ".join(fmt(v) for v in (*xyz, *rpy))
    return f"<pose{attr}>{values}</pose>"


def box_inertia(mass: float, size: Sequence[float]) -> np.ndarray:
    """Rotational inertia of a solid box about its centre, kg·m², (3, 3).

    Args:
        mass: kg.
        size: full edge lengths (x, y, z), m.
    """
    x, y, z = size
    return mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def cylinder_inertia(mass: float, radius: float, length: float) -> np.ndarray:
    """Rotational inertia of a solid cylinder (axis z) about its centre, kg·m², (3, 3)."""
    transverse = mass * (3.0 * radius * radius + length * length) / 12.0
    return np.diag([transverse, transverse, 0.5 * mass * radius * radius])


def inertial(mass: float, I_BBcm: np.ndarray, p_BoBcm: Sequence[float] = (0.0, 0.0, 0.0)) -> str:
    """An SDF ``<inertial>`` block.

    Args:
        mass: kg.
        I_BBcm: rotational inertia about the centre of mass, in the link frame, kg·m², (3, 3).
        p_BoBcm: centre of mass in the link frame, m, (3,).
    """
    I = np.asarray(I_BBcm, dtype=float)
    return (
        "<inertial>"
        f"{pose(p_BoBcm)}<mass>{fmt(mass)}</mass><inertia>"
        f"<ixx>{fmt(I[0, 0])}</ixx><ixy>{fmt(I[0, 1])}</ixy><ixz>{fmt(I[0, 2])}</ixz>"
        f"<iyy>{fmt(I[1, 1])}</iyy><iyz>{fmt(I[1, 2])}</iyz><izz>{fmt(I[2, 2])}</izz>"
        "</inertia></inertial>"
    )


def visual(
    name: str, geometry: str, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), rgba=(0.7, 0.7, 0.7, 1.0)
) -> str:
    """An SDF ``<visual>`` with the given ``<geometry>`` inner text."""
    color = " ".join(fmt(c) for c in rgba)
    return (
        f'<visual name="{name}">{pose(xyz, rpy)}<geometry>{geometry}</geometry>'
        f"<material><diffuse>{color}</diffuse></material></visual>"
    )


def box_geometry(size: Sequence[float]) -> str:
    """``<box>`` geometry with full edge lengths ``size`` (m)."""
    return f"<box><size>{' '.join(fmt(s) for s in size)}</size></box>"


def cylinder_geometry(radius: float, length: float) -> str:
    """``<cylinder>`` geometry along z, radius and length in m."""
    return f"<cylinder><radius>{fmt(radius)}</radius><length>{fmt(length)}</length></cylinder>"
