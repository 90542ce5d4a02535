"""Generator of the inserted part: round/square peg, or a pin header.

Model ``peg``, body ``peg`` whose body frame is E (centre of the tip — for a
pin header the centre of the pin tips' plane — +z from tip to top); frame
``peg_top`` at the top of the part, where the robot's sensor frame S attaches.

The contact geometry of each pin depends on ``model`` (:data:`PEG_MODELS`):

- ``"primitive"`` (default): a compliant shaft primitive (Cylinder or Box,
  whose field follows the medial axis) from z = chamfer to z = length, plus,
  if the chamfer is > 0, a compliant convex frustum of n sides from the tip
  to z = chamfer (its centroid lies c/2 above the tip, so the tip face is
  much stiffer, E/(c/2), than the side, E/min(r, L/2)).
- ``"convex"``: a round pin is ONE compliant-hydroelastic convex
  piece (OBJ, declared convex), the n-gon prism with its tip chamfer,
  n = max(8, ⌈2πr/h⌉) sides, vertices on the circle (first on +x), h the
  resolution hint. Drake meshes a compliant convex as tetrahedra from its
  centroid to each boundary triangle, pressure E at the centroid and 0 on the
  boundary, so the pressure gradient under the side is E/(r cos(π/n)), as in
  Drake's cylinder field when L ≥ 2r. Measured 1.45× faster than
  ``"primitive"`` on ``round_peg_20um`` with the same travel and penetration
  (BENCHMARKS.md, "Contact speed vs fidelity"): fewer tetrahedra face the
  hole wall. Its tip face is only E/(L/2) stiff, so a light peg standing on
  its tip sinks tens of µm and settles slowly (measured; why it is not the
  default). A square pin stays as in ``"primitive"`` (a Box is cheap).
- ``"point"``: the same exact shaft primitive and frustum, rigid, without
  hydroelastic properties, so that Drake uses point contact (with the hole's
  convex pieces, :func:`precise_insert.models_sdf.parts.hole.write_hole` with
  ``model="point"``), stiffness ``point_stiffness`` N/m. Measured 4–6× faster
  in the hole, but a peg standing on the plate's top face kept sinking
  (160 µm after 0.5 s: FCL's cylinder–box depth is wrong for a flat face on
  a flat face), so it is for speed studies only.

The shaft (or the single convex piece) is the collision ``pin{k}_shaft``,
posed on the pin axis. A pin header adds a plastic header body (visual only)
above its pins. Mass is ``geometry.mass`` spread with uniform density over the
ideal shaft and frustum, whatever the model.
"""

import math
import os
from pathlib import Path

import numpy as np

from precise_insert.models_sdf.geometry import ContactProperties, PegGeometry
from precise_insert.models_sdf.parts import cache, meshes
from precise_insert.models_sdf.parts.contact import compliant_properties, point_properties
from precise_insert.models_sdf.parts.validate import check_contact, check_model, check_peg
from precise_insert.models_sdf.sdf_text import (
    SDF_HEADER,
    box_geometry,
    cylinder_geometry,
    inertial,
    pose,
    visual,
)

PEG_MODELS = ("convex", "primitive", "point")
DEFAULT_POINT_STIFFNESS = 1e8  # N/m; SAP treats it as near-rigid at a 1 ms step
HEADER_HEIGHT = 2.5e-3  # m, plastic body of a 2.54 mm pin header
HEADER_DEPTH = 2.5e-3  # m, across the row
PIN_RGBA = (0.85, 0.7, 0.3, 1.0)
HEADER_RGBA = (0.1, 0.1, 0.1, 1.0)


def nominal_pin_x_positions(geometry: PegGeometry) -> np.ndarray:
    """x of each pin's place on the nominal pitch in E, m, (num_pins,): a row centred on E.

    The holes sit here (:mod:`precise_insert.models_sdf.parts.hole`).
    """
    n = geometry.num_pins
    return (np.arange(n) - 0.5 * (n - 1)) * (geometry.pitch if n > 1 else 0.0)


def pin_x_positions(geometry: PegGeometry) -> np.ndarray:
    """x of each pin axis in E, m, (num_pins,): the nominal place plus its pitch error."""
    x = nominal_pin_x_positions(geometry)
    return x + np.asarray(geometry.pin_offsets, dtype=float) if geometry.pin_offsets else x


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


def _convex_pin_mesh(geometry: PegGeometry, contact: ContactProperties):
    """One round pin (chamfered n-gon prism) about its own axis, (V m (k, 3), F (m, 3))."""
    r, c, L = geometry.radius, geometry.chamfer, geometry.length
    n = frustum_sides(geometry, contact)
    rings = [meshes.regular_polygon(r, n, c, 0.0), meshes.regular_polygon(r, n, L, 0.0)]
    if c > 0:
        rings.append(meshes.regular_polygon(r - c, n, 0.0, 0.0))
    return meshes.convex_hull(np.vstack(rings))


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


def peg_sdf(
    geometry: PegGeometry,
    contact: ContactProperties,
    *,
    model: str | None = None,
    point_stiffness: float = DEFAULT_POINT_STIFFNESS,
) -> tuple[str, dict[str, str]]:
    """SDF text of the peg and the mesh files it references (name → text).

    Args:
        geometry: the part's shape.
        contact: contact properties.
        model: one of :data:`PEG_MODELS` (see the module docstring).
        point_stiffness: point-contact stiffness of ``model="point"``, N/m.
    """
    model = contact.model if model is None else model
    if model not in PEG_MODELS:
        raise ValueError(f"model must be one of {PEG_MODELS}, got {model!r}")
    mass, com, I_com = peg_mass_properties(geometry, contact)
    if model == "point":
        props = point_properties(contact, point_stiffness)
    else:
        props = compliant_properties(contact)
    body, files = [], {}
    for k, x in enumerate(pin_x_positions(geometry)):
        if model == "convex" and geometry.shape == "round":
            body += _convex_pin_items(geometry, contact, props, files, k, x)
        else:
            body += _primitive_pin_items(geometry, contact, props, files, k, x)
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


def _convex_pin_items(geometry, contact, props, files, k: int, x: float) -> list[str]:
    """Visual + collision of one pin as a single convex piece posed on its axis."""
    mesh_name = f"pin{k}.obj"
    files[mesh_name] = meshes.obj_text(*_convex_pin_mesh(geometry, contact))
    mesh = f"<mesh><uri>{mesh_name}</uri><drake:declare_convex/></mesh>"
    return [
        visual(f"pin{k}_shaft_visual", mesh, (x, 0, 0), rgba=PIN_RGBA),
        f'<collision name="pin{k}_shaft">{pose((x, 0, 0))}<geometry>{mesh}</geometry>'
        f"{props}</collision>",
    ]


def _primitive_pin_items(geometry, contact, props, files, k: int, x: float) -> list[str]:
    """Visual + collision of one pin as a shaft primitive plus a convex chamfer frustum."""
    shaft = _shaft_geometry(geometry)
    z_shaft = geometry.chamfer + 0.5 * (geometry.length - geometry.chamfer)
    items = [
        visual(f"pin{k}_shaft_visual", shaft, (x, 0, z_shaft), rgba=PIN_RGBA),
        f'<collision name="pin{k}_shaft">{pose((x, 0, z_shaft))}'
        f"<geometry>{shaft}</geometry>{props}</collision>",
    ]
    if geometry.chamfer > 0:
        mesh_name = f"pin{k}_chamfer.obj"
        files[mesh_name] = meshes.obj_text(*_chamfer_mesh(geometry, contact, x))
        mesh = f"<mesh><uri>{mesh_name}</uri><drake:declare_convex/></mesh>"
        items.append(visual(f"pin{k}_chamfer_visual", mesh, rgba=PIN_RGBA))
        items.append(
            f'<collision name="pin{k}_chamfer"><geometry>{mesh}</geometry>{props}</collision>'
        )
    return items


def write_peg(
    *,
    geometry: PegGeometry,
    contact: ContactProperties,
    cache_dir: str | os.PathLike | None = None,
    model: str | None = None,
    point_stiffness: float = DEFAULT_POINT_STIFFNESS,
) -> Path:
    """Write the peg model into the cache and return the path of its SDF.

    Args:
        geometry: the part's shape (lengths m, mass kg).
        contact: hydroelastic and friction properties (the peg is compliant).
        cache_dir: cache directory; default ``$PRECISE_INSERT_CACHE`` or
            ``~/.cache/precise_insert/models``.
        model: contact model of the pins, one of :data:`PEG_MODELS`.
        point_stiffness: point-contact stiffness for ``model="point"``, N/m (> 0).

    Returns:
        Path of ``peg.sdf`` in a directory keyed by a hash of every parameter;
        an existing directory for the same parameters is reused.

    Raises:
        TypeError, ValueError: a parameter is invalid (the field is named).
    """
    check_peg(geometry)
    check_contact(contact)
    model = contact.model if model is None else model  # None: the scenario's choice
    check_model(model, PEG_MODELS, point_stiffness)
    root = cache.cache_root(cache_dir)
    key = cache.parameter_key(
        "peg", geometry=geometry, contact=contact, model=model, point_stiffness=point_stiffness
    )
    directory = root / f"peg-{key[:20]}"
    if not (directory / "peg.sdf").is_file():
        text, files = peg_sdf(geometry, contact, model=model, point_stiffness=point_stiffness)
        directory = cache.write_model_dir(root, directory.name, {**files, "peg.sdf": text})
    return directory / "peg.sdf"


__all__ = ["PEG_MODELS", "peg_mass_properties", "peg_sdf", "write_peg"]
