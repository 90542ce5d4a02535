"""Generate ``robots/micro_stage.sdf``: a 6-axis micro-assembly stage.

Kinematics: ``stage_base`` (welded to W by the station) → prismatic ``stage_x``,
``stage_y``, ``stage_z`` along the base's x, y, z → revolute ``stage_rx``,
``stage_ry``, ``stage_rz`` whose axes all pass through the ``ft_sensor`` origin,
0.05 m above the base frame at q = 0, axes aligned with the base at q = 0.

Drive model (reflected inertia = rotor_inertia · gear_ratio²):

- linear axes: brushless micro-motor with rotor inertia 1e-7 kg·m² on a 2 mm
  lead screw (gear ratio 2π/0.002 m = 3141.6 rad/m) → 0.99 kg reflected mass.
- rotary axes: micro-motor with rotor inertia 2e-8 kg·m² through a 200:1
  gearhead → 8e-4 kg·m² reflected inertia.

Controller gains are not in the SDF; the station sets PdControllerGains from
the scenario. Run ``python -m precise_insert.models_sdf.tools.make_stage`` to
regenerate the file.
"""

import math
from pathlib import Path

from precise_insert.models_sdf.sdf_text import (
    SDF_HEADER,
    box_geometry,
    box_inertia,
    fmt,
    inertial,
    pose,
    visual,
)

SENSOR_HEIGHT = 0.05  # m, ft_sensor origin above the stage_base frame at q = 0
LINEAR_TRAVEL = 10e-3  # m, ± travel of x, y, z
ROTARY_TRAVEL = math.radians(10.0)  # rad, ± travel of rx, ry, rz
LINEAR_ROTOR_INERTIA = 1e-7  # kg·m²
LINEAR_GEAR_RATIO = 2.0 * math.pi / 2e-3  # rad/m (2 mm lead)
ROTARY_ROTOR_INERTIA = 2e-8  # kg·m²
ROTARY_GEAR_RATIO = 200.0  # -
LINEAR_EFFORT = 50.0  # N
ROTARY_EFFORT = 2.0  # N·m
LINEAR_VELOCITY = 0.05  # m/s
ROTARY_VELOCITY = 1.0  # rad/s
LINEAR_DAMPING = 1.0  # N·s/m (guide friction)
ROTARY_DAMPING = 1e-3  # N·m·s/rad

# name, parent, joint type, axis, link origin in base (m), mass (kg), visual box (m)
_LINKS = (
    ("stage_x_link", "stage_base", "prismatic", (1, 0, 0), (0, 0, 0.02), 0.30, (0.10, 0.10, 0.01)),
    (
        "stage_y_link",
        "stage_x_link",
        "prismatic",
        (0, 1, 0),
        (0, 0, 0.03),
        0.25,
        (0.09, 0.09, 0.01),
    ),
    (
        "stage_z_link",
        "stage_y_link",
        "prismatic",
        (0, 0, 1),
        (0, 0, 0.04),
        0.20,
        (0.06, 0.06, 0.01),
    ),
    (
        "stage_rx_link",
        "stage_z_link",
        "revolute",
        (1, 0, 0),
        (0, 0, SENSOR_HEIGHT),
        0.06,
        (0.016, 0.016, 0.004),
    ),
    (
        "stage_ry_link",
        "stage_rx_link",
        "revolute",
        (0, 1, 0),
        (0, 0, SENSOR_HEIGHT),
        0.05,
        (0.014, 0.014, 0.004),
    ),
    (
        "stage_rz_link",
        "stage_ry_link",
        "revolute",
        (0, 0, 1),
        (0, 0, SENSOR_HEIGHT),
        0.04,
        (0.012, 0.012, 0.004),
    ),
)


# Visual layout only (kinematics and inertia do not depend on it): the linear
# carriages stand beside the work area and a bracket on the z carriage carries
# the rotary head over the tool point, so the part and hole stay visible.
CARRIAGE_OFFSET = (-0.09, 0.0, 0.0)  # m, visual offset of the linear carriages
HEAD_OFFSET = (0.0, 0.0, 0.008)  # m, visual offset of the rotary head above S


def _link(name: str, origin, mass: float, size, rgba, linear: bool) -> str:
    offset = CARRIAGE_OFFSET if linear else HEAD_OFFSET
    visuals = visual(name + "_visual", box_geometry(size), offset, rgba=rgba)
    if name == "stage_z_link":
        bracket = (abs(CARRIAGE_OFFSET[0]), 0.02, 0.006)
        at = (CARRIAGE_OFFSET[0] / 2, 0.0, SENSOR_HEIGHT - origin[2] + 0.015)
        visuals += visual("stage_bracket_visual", box_geometry(bracket), at, rgba=rgba)
    return (
        f'<link name="{name}">{pose(origin, relative_to="stage_base")}'
        f"{inertial(mass, box_inertia(mass, size))}{visuals}</link>\n"
    )


def _joint(child: str, parent: str, kind: str, axis) -> str:
    linear = kind == "prismatic"
    travel = LINEAR_TRAVEL if linear else ROTARY_TRAVEL
    joint_name = child.removesuffix("_link")
    return (
        f'<joint name="{joint_name}" type="{kind}"><parent>{parent}</parent><child>{child}</child>'
        f"<axis><xyz>{' '.join(str(a) for a in axis)}</xyz>"
        f"<limit><lower>{fmt(-travel)}</lower><upper>{fmt(travel)}</upper>"
        f"<effort>{fmt(LINEAR_EFFORT if linear else ROTARY_EFFORT)}</effort>"
        f"<velocity>{fmt(LINEAR_VELOCITY if linear else ROTARY_VELOCITY)}</velocity></limit>"
        f"<dynamics><damping>{fmt(LINEAR_DAMPING if linear else ROTARY_DAMPING)}</damping>"
        "</dynamics></axis>"
        f"<drake:rotor_inertia>{fmt(LINEAR_ROTOR_INERTIA if linear else ROTARY_ROTOR_INERTIA)}"
        "</drake:rotor_inertia>"
        f"<drake:gear_ratio>{fmt(LINEAR_GEAR_RATIO if linear else ROTARY_GEAR_RATIO)}"
        "</drake:gear_ratio></joint>\n"
    )


def stage_sdf() -> str:
    """Return the SDF text of the ``micro_stage`` model."""
    parts = [SDF_HEADER, '<model name="micro_stage">\n']
    base_size = (0.12, 0.12, 0.02)
    base_at = (CARRIAGE_OFFSET[0], 0.0, 0.01)
    parts.append(
        f'<link name="stage_base">{inertial(2.0, box_inertia(2.0, base_size), (0, 0, 0.01))}'
        + visual("stage_base_visual", box_geometry(base_size), base_at, rgba=(0.3,) * 3 + (1,))
        + "</link>\n"
    )
    for name, parent, kind, axis, origin, mass, size in _LINKS:
        rgba = (0.6, 0.6, 0.65, 1) if kind == "prismatic" else (0.2, 0.4, 0.8, 1)
        parts.append(_link(name, origin, mass, size, rgba, kind == "prismatic"))
        parts.append(_joint(name, parent, kind, axis))
    parts.append(
        f'<frame name="ft_sensor" attached_to="stage_rz_link">'
        f"{pose((0, 0, 0), relative_to='stage_rz_link')}</frame>\n"
    )
    parts.append("</model>\n</sdf>\n")
    return "".join(parts)


def main() -> None:
    """Write the stage SDF next to this package's ``robots/`` folder."""
    path = Path(__file__).resolve().parents[1] / "robots" / "micro_stage.sdf"
    tmp = path.with_suffix(".sdf.tmp")
    tmp.write_text(stage_sdf())
    tmp.replace(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
