"""Generator of the receiving part: a plate, PCB, bearing housing or frame with hole(s).

Model ``hole``, body ``hole_part`` whose body frame is H (centre of the hole
pattern's top face, +z out of the part; the material lies at z ∈ [−depth, 0]).

Every geometry is rigid hydroelastic. Each hole is a regular polygon of
``hole.num_sides`` sides (round peg) or 4 sides (square peg) whose INSCRIBED
radius (half side) is peg.radius + hole.clearance, so the facets never narrow
the hole. Its wall is one convex piece per side (OBJ, declared convex), each a
sector between two planes through the hole axis with a 45° entry chamfer cut
off its inner top corner (a corner cut keeps the piece convex). The sectors
of one hole together cover a square about its axis; boxes fill the rest of
the square body of half width ``hole.outer_half_width`` (used for a pin row).
A single hole is instead one closed rigid surface mesh (the bore revolved as
an n-gon in an n-gon body of inscribed radius ``outer_half_width``; a square
hole in a square plate): measured 1.5× faster than the convex pieces with the
same outcome (tools/compare_hole_models.py).
With ``model="point"`` every piece is rigid without a hydroelastic role and
carries ``drake:point_contact_stiffness`` (Drake point contact needs convex
pieces, so a single hole is then built from pieces too); pair it with a peg
written with ``model="point"``.
The ``style`` changes colours and the density used for the (approximate) mass;
the body is meant to be welded.
"""

import math
import os
from pathlib import Path

import numpy as np

from precise_insert.models_sdf.geometry import ContactProperties, HoleGeometry, PegGeometry
from precise_insert.models_sdf.parts import cache, meshes
from precise_insert.models_sdf.parts.contact import point_properties, rigid_properties
from precise_insert.models_sdf.parts.peg import DEFAULT_POINT_STIFFNESS, nominal_pin_x_positions
from precise_insert.models_sdf.parts.validate import (
    check_contact,
    check_hole,
    check_model,
    check_peg,
)
from precise_insert.models_sdf.sdf_text import (
    SDF_HEADER,
    box_geometry,
    box_inertia,
    inertial,
    pose,
    visual,
)

HOLE_MODELS = ("hydroelastic", "point")
DENSITY = {"plate": 2700.0, "pcb": 1850.0, "bearing": 7850.0, "frame": 2700.0}  # kg/m³
WALL_RGBA = {
    "plate": (0.75, 0.75, 0.78, 1),
    "pcb": (0.8, 0.6, 0.2, 1),
    "bearing": (0.55, 0.57, 0.6, 1),
    "frame": (0.55, 0.4, 0.25, 1),
}
BODY_RGBA = {
    "plate": (0.7, 0.7, 0.73, 1),
    "pcb": (0.1, 0.45, 0.2, 1),
    "bearing": (0.35, 0.35, 0.38, 1),
    "frame": (0.6, 0.45, 0.3, 1),
}
MARGIN = 0.05  # relative gap between the mouth and the filler boxes


class HoleLayout:
    """Derived sizes of a hole pattern (all m, angles rad).

    Each hole's wall sectors exactly cover the square [−a, a]² about its axis
    (minus the hole); boxes fill the body outside those squares.

    Attributes:
        sides: polygon sides n (4 for a square peg).
        normals: angle of each wall face's inward-facing normal's opposite, (n,);
            face k is the plane at distance ``inscribed`` along (cos, sin) of normals[k].
        inscribed: hole inscribed radius (half side) R = peg.radius + clearance.
        half_angle: π/n.
        centres_x: hole axes' x in H, (num_pins,).
        box_gap: the half size a of the square about each hole.
        outer: outer face distance of each sector, (n,).
    """

    def __init__(self, peg: PegGeometry, hole: HoleGeometry):
        self.sides = 4 if peg.shape == "square" else hole.num_sides
        self.half_angle = math.pi / self.sides
        self.inscribed = peg.radius + hole.clearance
        self.centres_x = nominal_pin_x_positions(peg)  # pitch errors are the pins'
        self.normals = 2.0 * math.pi * np.arange(self.sides) / self.sides
        mouth = (self.inscribed + hole.chamfer) / math.cos(self.half_angle)
        vertex_angles = self.normals + self.half_angle
        reach = np.maximum(np.abs(np.cos(vertex_angles)), np.abs(np.sin(vertex_angles))).max()
        self.box_gap = mouth * reach * (1.0 + MARGIN)
        self.outer = np.array([self._sector_reach(t) for t in self.normals]) * (1.0 + 1e-9)
        self._check(peg, hole, mouth)

    def _sector_reach(self, normal: float) -> float:
        """Largest projection on the face normal of the square's boundary within the sector."""
        a, beta = self.box_gap, self.half_angle
        points = []
        for phi in (normal - beta, normal + beta):
            rho = a / max(abs(math.cos(phi)), abs(math.sin(phi)))
            points.append((rho * math.cos(phi), rho * math.sin(phi)))
        for cx, cy in ((a, a), (-a, a), (-a, -a), (a, -a)):
            offset = (math.atan2(cy, cx) - normal + math.pi) % (2.0 * math.pi) - math.pi
            if abs(offset) <= beta:
                points.append((cx, cy))
        return max(x * math.cos(normal) + y * math.sin(normal) for x, y in points)

    def sector_extent(self) -> float:
        """Largest |x| or |y| of any sector vertex relative to its hole axis, m."""
        extent = 0.0
        for normal, outer in zip(self.normals, self.outer, strict=True):
            rho = outer / math.cos(self.half_angle)
            for phi in (normal - self.half_angle, normal + self.half_angle):
                extent = max(extent, abs(rho * math.cos(phi)), abs(rho * math.sin(phi)))
        return extent

    def _check(self, peg: PegGeometry, hole: HoleGeometry, mouth: float) -> None:
        if peg.num_pins > 1 and (
            peg.pitch <= 2.0 * self.box_gap or self.sector_extent() >= peg.pitch - mouth
        ):
            raise ValueError(
                f"peg.pitch {peg.pitch!r} m is too small for holes of mouth radius {mouth!r} m: "
                f"the generator needs more than {2.0 * self.box_gap!r} m"
            )
        extent = float(np.max(np.abs(self.centres_x))) + max(self.box_gap, self.sector_extent())
        if extent >= hole.outer_half_width:
            raise ValueError(
                f"hole.outer_half_width {hole.outer_half_width!r} m leaves no material around "
                f"the hole pattern (needs > {extent!r} m)"
            )


def _filler_boxes(layout: HoleLayout, hole: HoleGeometry) -> list[tuple[tuple, tuple]]:
    """(centre, size) of the boxes that fill the body outside the holes' squares, m."""
    W, a, d = hole.outer_half_width, layout.box_gap, hole.depth
    z = -0.5 * d
    boxes = [
        ((0.0, 0.5 * (-W - a), z), (2 * W, W - a, d)),
        ((0.0, 0.5 * (W + a), z), (2 * W, W - a, d)),
    ]
    edges = [-W, *[e for x in layout.centres_x for e in (x - a, x + a)], W]
    for left, right in zip(edges[0::2], edges[1::2], strict=True):
        boxes.append(((0.5 * (left + right), 0.0, z), (right - left, 2 * a, d)))
    return boxes


def lathe_mesh(layout: HoleLayout, hole: HoleGeometry) -> tuple[np.ndarray, np.ndarray]:
    """One closed surface: the n-gon bore with its chamfer in an n-gon body of
    inscribed radius ``hole.outer_half_width`` (n = 4: a square hole in a square
    plate), as (V m (k, 3), F (m, 3) outward triangles).

    With ``hole.top_face_rings`` the top face gets intermediate profile points
    at radii growing by 1 + 2π/n (:func:`top_face_radii`), so its triangles are
    about as long as they are wide; the surface is the same plane."""
    n, beta = layout.sides, layout.half_angle
    R, ch, d, W = layout.inscribed, hole.chamfer, hole.depth, hole.outer_half_width
    profile = [(W, 0.0), (W, -d), (R, -d)]
    profile += [(R, -ch), (R + ch, 0.0)] if ch > 0 else [(R, 0.0)]
    if hole.top_face_rings:
        profile += [(r, 0.0) for r in top_face_radii(profile[-1][0], W, n)]
    angles = layout.normals + beta
    scale = 1.0 / math.cos(beta)
    V = np.array(
        [
            (dist * scale * math.cos(a), dist * scale * math.sin(a), z)
            for dist, z in profile
            for a in angles
        ]
    )
    m, F = len(profile), []
    for i in range(m):
        for k in range(n):
            a, b = i * n + k, i * n + (k + 1) % n
            c, e = ((i + 1) % m) * n + (k + 1) % n, ((i + 1) % m) * n + k
            F += [(a, b, c), (a, c, e)]
    F = np.array(F)
    if meshes.mass_properties(V, F)[0] < 0:
        F = F[:, ::-1]
    return V, F


def top_face_radii(inner: float, outer: float, sides: int) -> list[float]:
    """Inscribed radii strictly between ``inner`` and ``outer`` (m), growing by 1 + 2π/n.

    A ring of n sides at inscribed radius r has edges ≈ 2πr/n long, so this
    radial spacing keeps the top face's triangles near equilateral.
    """
    growth = 1.0 + 2.0 * math.pi / sides
    radii, r = [], inner * growth
    while r * growth < outer:
        radii.append(r)
        r *= growth
    return radii


def _single_mesh_items(layout, hole, props, files) -> list[str]:
    files["hole_body.obj"] = meshes.obj_text(*lathe_mesh(layout, hole))
    mesh = "<mesh><uri>hole_body.obj</uri></mesh>"
    return [
        visual("body_visual", mesh, rgba=WALL_RGBA[hole.style]),
        f'<collision name="body"><geometry>{mesh}</geometry>{props}</collision>',
    ]


def _hole_model_for(contact: ContactProperties) -> str:
    """Point-contact pegs need point-contact (convex-piece) holes."""
    return "point" if contact.model == "point" else "hydroelastic"


def hole_sdf(
    peg: PegGeometry,
    hole: HoleGeometry,
    contact: ContactProperties,
    single_mesh: bool | None = None,
    *,
    model: str | None = None,
    point_stiffness: float = DEFAULT_POINT_STIFFNESS,
) -> tuple[str, dict[str, str]]:
    """SDF text of the hole part and the mesh files it references (name → text).

    ``single_mesh`` None picks the default (one mesh for a single hole, convex
    pieces for a pin row or for ``model="point"``); True is only valid for a
    single hydroelastic hole. ``model`` is one of :data:`HOLE_MODELS`;
    ``point_stiffness`` (N/m) is used by ``model="point"``.
    """
    layout = HoleLayout(peg, hole)
    model = _hole_model_for(contact) if model is None else model
    if model not in HOLE_MODELS:
        raise ValueError(f"model must be one of {HOLE_MODELS}, got {model!r}")
    if model == "point":
        if single_mesh:
            raise ValueError("model 'point' needs convex pieces, got single_mesh=True")
        single_mesh = False
        props = point_properties(contact, point_stiffness)
    else:
        props = rigid_properties(contact)
    wall_rgba, body_rgba = WALL_RGBA[hole.style], BODY_RGBA[hole.style]
    items, files = [], {}
    pieces = peg.num_pins > 1 if single_mesh is None else not single_mesh
    if not pieces:
        if peg.num_pins > 1:
            raise ValueError(f"a single mesh models one hole, got peg.num_pins {peg.num_pins!r}")
        items = _single_mesh_items(layout, hole, props, files)
    for j, x0 in enumerate(layout.centres_x if pieces else []):
        for k, normal in enumerate(layout.normals):
            V, F = meshes.wall_sector(
                inner=layout.inscribed,
                outer=float(layout.outer[k]),
                depth=hole.depth,
                chamfer=hole.chamfer,
                centre=float(normal),
                half_angle=layout.half_angle,
                x0=float(x0),
            )
            name = f"hole{j}_wall{k}"
            files[name + ".obj"] = meshes.obj_text(V, F)
            mesh = f"<mesh><uri>{name}.obj</uri><drake:declare_convex/></mesh>"
            items.append(visual(name + "_visual", mesh, rgba=wall_rgba))
            items.append(f'<collision name="{name}"><geometry>{mesh}</geometry>{props}</collision>')
    for i, (centre, size) in enumerate(_filler_boxes(layout, hole) if pieces else []):
        box = box_geometry(size)
        items.append(visual(f"body{i}_visual", box, centre, rgba=body_rgba))
        items.append(
            f'<collision name="body{i}">{pose(centre)}<geometry>{box}</geometry>{props}</collision>'
        )
    W, d = hole.outer_half_width, hole.depth
    hole_area = layout.sides * layout.inscribed**2 * math.tan(layout.half_angle)
    mass = DENSITY[hole.style] * d * ((2 * W) ** 2 - len(layout.centres_x) * hole_area)
    body_inertia = box_inertia(mass, (2 * W, 2 * W, d))
    text = (
        f'{SDF_HEADER}<model name="hole">\n<link name="hole_part">'
        f"{inertial(mass, body_inertia, (0.0, 0.0, -0.5 * d))}\n"
        + "\n".join(items)
        + "\n</link>\n</model>\n</sdf>\n"
    )
    return text, files


def write_hole(
    *,
    peg: PegGeometry,
    hole: HoleGeometry,
    contact: ContactProperties,
    cache_dir: str | os.PathLike | None = None,
    model: str | None = None,
    point_stiffness: float = DEFAULT_POINT_STIFFNESS,
) -> Path:
    """Write the hole part into the cache and return the path of its SDF.

    Args:
        peg: the part to be inserted (its shape, radius, pins and pitch set the holes).
        hole: clearance, depth, chamfer, body size, sides and style (m).
        contact: friction and dissipation (the hole part is rigid hydroelastic).
        cache_dir: cache directory; default ``$PRECISE_INSERT_CACHE`` or
            ``~/.cache/precise_insert/models``.
        model: "hydroelastic" (rigid hydroelastic) or "point" (convex pieces
            for point contact, see the module docstring).
        point_stiffness: point-contact stiffness for ``model="point"``, N/m (> 0).

    Returns:
        Path of ``hole.sdf`` in a directory keyed by a hash of every parameter.

    Raises:
        TypeError, ValueError: a parameter is invalid (the field is named), e.g.
            ``hole.clearance <= 0`` without ``hole.interference``.
    """
    check_peg(peg, "peg")
    check_hole(hole, peg)
    check_contact(contact)
    model = _hole_model_for(contact) if model is None else model
    check_model(model, HOLE_MODELS, point_stiffness)
    root = cache.cache_root(cache_dir)
    key = cache.parameter_key(
        "hole", peg=peg, hole=hole, contact=contact, model=model, point_stiffness=point_stiffness
    )
    directory = root / f"hole-{key[:20]}"
    if not (directory / "hole.sdf").is_file():
        text, files = hole_sdf(peg, hole, contact, model=model, point_stiffness=point_stiffness)
        directory = cache.write_model_dir(root, directory.name, {**files, "hole.sdf": text})
    return directory / "hole.sdf"
