"""Generator of the inserted part: round/square peg, or a pin header.

Model ``peg``, body ``peg`` whose body frame is E (centre of the tip — for a
pin header the centre of the pin tips' plane — +z from tip to top); frame
``peg_top`` at the top of the part, where the robot's sensor frame S attaches.

Each pin is a compliant-hydroelastic shaft primitive (Cylinder or Box, so that
Drake's pressure field follows the medial axis) from z = chamfer to z = length,
plus, if the chamfer is > 0, a compliant convex frustum (OBJ, declared convex)
from the tip to z = chamfer. The round frustum has n = ⌈2πr/h⌉ sides with its
vertices on the circle (like Drake's cylinder mesh), h the resolution hint.
A pin header adds a plastic header body (visual only) above its pins.
Mass is ``geometry.mass`` spread with uniform density over all pieces.
"""

import math
import os
from pathlib import Path

import numpy as np

from precise_insert.models_sdf.geometry import ContactProperties, PegGeometry
from precise_insert.models_sdf.parts import cache, meshes
from precise_insert.models_sdf.parts.contact import compliant_properties
from precise_insert.models_sdf.parts.validate import check_contact, check_peg
from precise_insert.models_sdf.sdf_text import (
    SDF_HEADER,
    box_geometry,
    cylinder_geometry,
    inertial,
    pose,
    visual,
)

HEADER_HEIGHT = 2.5e-3  # m, plastic body of a 2.54 mm pin header
HEADER_DEPTH = 2.5e-3  # m, across the row
PIN_RGBA = (0.85, 0.7, 0.3, 1.0)
HEADER_RGBA = (0.1, 0.1, 0.1, 1.0)


def pin_x_positions(geometry: PegGeometry) -> np.ndarray:
    """x of each pin axis in E, m, (num_pins,): a row centred on E."""
    n = geometry.num_pins
    return (np.arange(n) - 0.5 * (n - 1)) * (geometry.pitch if n > 1 else 0.0)


def top_height(geometry: PegGeometry) -> float:
    """z of ``peg_top`` in E, m."""
    return geometry.length + (HEADER_HEIGHT if geometry.num_pins > 1 else 0.0)


def frustum_sides(geometry: PegGeometry, contact: ContactProperties) -> int:
    """Sides of the chamfer frustum: 4 (square) or max(8, ⌈2πr/h⌉) (round)."""
    if geometry.shape == "square":
        return 4
    return max(8, math.ceil(2.0 * math.pi * geometry.radius / contact.peg_resolution_hint))


def _chamfer_mesh(geometry: PegGeometry, contact: ContactProperties, x: float):
    r, c = geometry.radius, geometry.chamfer
    n = frustum_sides(geometry, contact)
    if geometry.shape == "square":  # vertices at the square's corners
        V, F = meshes.frustum((r - c) * math.sqrt(2), r * math.sqrt(2), 0.0, c, 4, math.pi / 4)
    else:
        V, F = meshes.frustum(r - c, r, 0.0, c, n)
    return V + np.array([x, 0.0, 0.0]), F


def _shaft_moments(geometry: PegGeometry, x: float) -> tuple[float, np.ndarray, np.ndarray]:
    r, c, L = geometry.radius, geometry.chamfer, geometry.length
    length = L - c
    centre = np.array([x, 0.0, c + 0.5 * length])
    if geometry.shape == "square":
        volume = 4.0 * r * r * length
        S_c = volume * np.diag([(2 * r) ** 2, (2 * r) ** 2, length**2]) / 12.0
    else:
        volume = math.pi * r * r * length
        S_c = volume * np.diag([r * r / 4.0, r * r / 4.0, length**2 / 12.0])
    return volume, centre, S_c + volume * np.outer(centre, centre)


def _header_moments(geometry: PegGeometry) -> tuple[float, np.ndarray, np.ndarray]:
    size = np.array([geometry.num_pins * geometry.pitch, HEADER_DEPTH, HEADER_HEIGHT])
    centre = np.array([0.0, 0.0, geometry.length + 0.5 * HEADER_HEIGHT])
    volume = float(np.prod(size))
    S_c = volume * np.diag(size**2) / 12.0
    return volume, centre, S_c + volume * np.outer(centre, centre)


def peg_mass_properties(geometry: PegGeometry, contact: ContactProperties):
    """Mass (kg), centre of mass in E (m, (3,)) and inertia about it in E (kg·m², (3, 3))."""
    pieces = [_shaft_moments(geometry, x) for x in pin_x_positions(geometry)]
    if geometry.chamfer > 0:
        for x in pin_x_positions(geometry):
            pieces.append(meshes.mass_properties(*_chamfer_mesh(geometry, contact, x)))
    if geometry.num_pins > 1:
        pieces.append(_header_moments(geometry))
    volume = sum(p[0] for p in pieces)
    density = geometry.mass / volume
    com = sum(p[0] * p[1] for p in pieces) / volume
    S = density * sum(p[2] for p in pieces)
    I_origin = np.trace(S) * np.eye(3) - S
    I_com = I_origin - geometry.mass * (com @ com * np.eye(3) - np.outer(com, com))
    return geometry.mass, com, I_com


def _shaft_geometry(geometry: PegGeometry) -> str:
    length = geometry.length - geometry.chamfer
    if geometry.shape == "square":
        return box_geometry((2 * geometry.radius, 2 * geometry.radius, length))
    return cylinder_geometry(geometry.radius, length)


def peg_sdf(geometry: PegGeometry, contact: ContactProperties) -> tuple[str, dict[str, str]]:
    """SDF text of the peg and the mesh files it references (name → text)."""
    mass, com, I_com = peg_mass_properties(geometry, contact)
    props = compliant_properties(contact)
    shaft = _shaft_geometry(geometry)
    z_shaft = geometry.chamfer + 0.5 * (geometry.length - geometry.chamfer)
    body, files = [], {}
    for k, x in enumerate(pin_x_positions(geometry)):
        body.append(visual(f"pin{k}_shaft_visual", shaft, (x, 0, z_shaft), rgba=PIN_RGBA))
        body.append(
            f'<collision name="pin{k}_shaft">{pose((x, 0, z_shaft))}'
            f"<geometry>{shaft}</geometry>{props}</collision>"
        )
        if geometry.chamfer > 0:
            mesh_name = f"pin{k}_chamfer.obj"
            files[mesh_name] = meshes.obj_text(*_chamfer_mesh(geometry, contact, x))
            mesh = f"<mesh><uri>{mesh_name}</uri><drake:declare_convex/></mesh>"
            body.append(visual(f"pin{k}_chamfer_visual", mesh, rgba=PIN_RGBA))
            body.append(
                f'<collision name="pin{k}_chamfer"><geometry>{mesh}</geometry>{props}</collision>'
            )
    if geometry.num_pins > 1:
        size = (geometry.num_pins * geometry.pitch, HEADER_DEPTH, HEADER_HEIGHT)
        body.append(
            visual(
                "header_visual",
                box_geometry(size),
                (0, 0, geometry.length + 0.5 * HEADER_HEIGHT),
                rgba=HEADER_RGBA,
            )
        )
    text = (
        f'{SDF_HEADER}<model name="peg">\n<link name="peg">{inertial(mass, I_com, com)}\n'
        + "\n".join(body)
        + f'\n</link>\n<frame name="peg_top" attached_to="peg">'
        f"{pose((0, 0, top_height(geometry)), relative_to='peg')}</frame>\n</model>\n</sdf>\n"
    )
    return text, files


def write_peg(
    *, geometry: PegGeometry, contact: ContactProperties, cache_dir: str | os.PathLike | None = None
) -> Path:
    """Write the peg model into the cache and return the path of its SDF.

    Args:
        geometry: the part's shape (lengths m, mass kg).
        contact: hydroelastic and friction properties (the peg is compliant).
        cache_dir: cache directory; default ``$PRECISE_INSERT_CACHE`` or
            ``~/.cache/precise_insert/models``.

    Returns:
        Path of ``peg.sdf`` in a directory keyed by a hash of every parameter;
        an existing directory for the same parameters is reused.

    Raises:
        TypeError, ValueError: a parameter is invalid (the field is named).
    """
    check_peg(geometry)
    check_contact(contact)
    root = cache.cache_root(cache_dir)
    key = cache.parameter_key("peg", geometry=geometry, contact=contact)
    directory = root / f"peg-{key[:20]}"
    if not (directory / "peg.sdf").is_file():
        text, files = peg_sdf(geometry, contact)
        directory = cache.write_model_dir(root, directory.name, {**files, "peg.sdf": text})
    return directory / "peg.sdf"


__all__ = ["peg_mass_properties", "peg_sdf", "write_peg"]
