"""Generate ``robots/arm7.sdf``: a 7-DOF Panda-like torque-controlled arm.

Kinematics follow Franka Emika's published modified (Craig) DH parameters:
link i's frame is reached from link i−1's by RotX(α_i)·TransX(a_i)·RotZ(q_i)·TransZ(d_i),
and the flange sits TransZ(0.107 m) beyond link 7.

Dynamics:

- link masses and centres of mass: the identified values of Gaz et al. (2019,
  "Dynamic identification of the Franka Emika Panda robot with retrieval of
  feasible parameters using penalty-based optimization", IEEE RA-L), rounded;
- rotational inertias: solid cylinders of the link's size about that centre of
  mass (a plausible, always physically valid approximation, not identified values);
- reflected rotor inertia: Franka's published FR3 values (0.606, 0.606, 0.462,
  0.462, 0.206, 0.206, 0.206 kg·m²) as rotor_inertia · gear_ratio² with a 100:1 drive;
- position limits, velocity limits (2.175 ×4, 2.61 ×3 rad/s) and effort limits
  (87 ×4, 12 ×3 N·m) of the Panda; small viscous joint damping.

No collision geometry: in this project contact happens only between part and hole.
Run ``python -m precise_insert.models_sdf.tools.make_arm`` to regenerate the file.
"""

import math
from pathlib import Path

from precise_insert.models_sdf.sdf_text import (
    SDF_HEADER,
    cylinder_geometry,
    cylinder_inertia,
    fmt,
    inertial,
    pose,
    visual,
)

DH_A = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)  # m
DH_D = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)  # m
DH_ALPHA = (0.0, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2)
FLANGE_D = 0.107  # m, flange beyond link 7 along its z
SENSOR_OFFSET = 0.03  # m, ft_sensor below the flange along the flange z (sensor stack)

Q_LOWER = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)  # rad
Q_UPPER = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)  # rad
VELOCITY_LIMIT = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)  # rad/s
EFFORT_LIMIT = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)  # N·m
REFLECTED_INERTIA = (
    0.605721456,
    0.605721456,
    0.462474144,
    0.462474144,
    0.205544064,
    0.205544064,
    0.205544064,
)  # kg·m²
GEAR_RATIO = 100.0
JOINT_DAMPING = 0.1  # N·m·s/rad

# Gaz et al. (2019) masses (kg) and centres of mass in link frames (m).
LINK_MASS = (4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522)
LINK_COM = (
    (0.003875, 0.002081, -0.0936),
    (-0.003141, -0.02872, 0.003495),
    (0.027518, 0.039252, -0.066502),
    (-0.05317, 0.104419, 0.027454),
    (-0.011953, 0.041065, -0.038437),
    (0.060149, -0.014117, -0.010517),
    (0.010517, -0.004252, 0.061597),
)
# Cylinder (radius, length) standing in for each link's mass distribution, m.
LINK_CYLINDER = (
    (0.06, 0.2),
    (0.06, 0.12),
    (0.06, 0.2),
    (0.06, 0.2),
    (0.055, 0.25),
    (0.05, 0.1),
    (0.04, 0.1),
)
BASE_MASS = 2.8  # kg, arm_link0 (welded to W by the station)
BASE_RGBA = (0.25, 0.25, 0.28, 1)


def dh_pose(i: int) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """Pose of link i's frame in link i−1's at q_i = 0 as (xyz m, rpy rad); i = 1..7."""
    a, d, alpha = DH_A[i - 1], DH_D[i - 1], DH_ALPHA[i - 1]
    xyz = (a, -d * math.sin(alpha), d * math.cos(alpha))
    return tuple(0.0 if abs(v) < 1e-15 else v for v in xyz), (alpha, 0.0, 0.0)


def _link(i: int) -> str:
    name = f"arm_link{i}"
    xyz, rpy = dh_pose(i)
    mass, com = LINK_MASS[i - 1], LINK_COM[i - 1]
    radius, length = LINK_CYLINDER[i - 1]
    color = (0.95, 0.95, 0.95, 1) if i % 2 else (0.25, 0.25, 0.28, 1)
    extra = ""
    if i == 7:  # the sensor stack between flange and ft_sensor
        extra = visual(
            "sensor_stack_visual",
            cylinder_geometry(0.035, SENSOR_OFFSET),
            (0, 0, FLANGE_D + 0.5 * SENSOR_OFFSET),
            rgba=(0.1, 0.1, 0.1, 1),
        )
    return (
        f'<link name="{name}">{pose(xyz, rpy, relative_to=f"arm_link{i - 1}")}'
        f"{inertial(mass, cylinder_inertia(mass, radius, length), com)}"
        f"{visual(name + '_visual', cylinder_geometry(radius * 0.9, length), com, rgba=color)}"
        f"{extra}</link>\n"
    )


def _joint(i: int) -> str:
    rotor = REFLECTED_INERTIA[i - 1] / GEAR_RATIO**2
    return (
        f'<joint name="arm_joint{i}" type="revolute"><parent>arm_link{i - 1}</parent>'
        f"<child>arm_link{i}</child><axis><xyz>0 0 1</xyz>"
        f"<limit><lower>{fmt(Q_LOWER[i - 1])}</lower><upper>{fmt(Q_UPPER[i - 1])}</upper>"
        f"<effort>{fmt(EFFORT_LIMIT[i - 1])}</effort>"
        f"<velocity>{fmt(VELOCITY_LIMIT[i - 1])}</velocity></limit>"
        f"<dynamics><damping>{fmt(JOINT_DAMPING)}</damping></dynamics></axis>"
        f"<drake:rotor_inertia>{fmt(rotor)}</drake:rotor_inertia>"
        f"<drake:gear_ratio>{fmt(GEAR_RATIO)}</drake:gear_ratio></joint>\n"
    )


def arm_sdf() -> str:
    """Return the SDF text of the ``arm7`` model."""
    base_inertia = cylinder_inertia(BASE_MASS, 0.09, 0.14)
    parts = [
        SDF_HEADER,
        '<model name="arm7">\n',
        f'<link name="arm_link0">{inertial(BASE_MASS, base_inertia, (-0.04, 0, 0.05))}'
        + visual("arm_link0_visual", cylinder_geometry(0.08, 0.14), (0, 0, 0.07), rgba=BASE_RGBA)
        + "</link>\n",
    ]
    for i in range(1, 8):
        parts.append(_link(i))
        parts.append(_joint(i))
    parts.append(
        f'<frame name="arm_flange" attached_to="arm_link7">'
        f"{pose((0, 0, FLANGE_D), relative_to='arm_link7')}</frame>\n"
        f'<frame name="ft_sensor" attached_to="arm_link7">'
        f"{pose((0, 0, SENSOR_OFFSET), relative_to='arm_flange')}</frame>\n"
    )
    parts.append("</model>\n</sdf>\n")
    return "".join(parts)


def main() -> None:
    """Write the arm SDF into this package's ``robots/`` folder."""
    path = Path(__file__).resolve().parents[1] / "robots" / "arm7.sdf"
    tmp = path.with_suffix(".sdf.tmp")
    tmp.write_text(arm_sdf())
    tmp.replace(path)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
