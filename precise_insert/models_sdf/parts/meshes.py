"""Convex polyhedra (frusta, hole-wall sectors) as vertices + triangles, OBJ text and
mass properties. Pure numpy/scipy; no Drake.

Every polyhedron is returned as ``(V, F)``: ``V`` vertices, m, (k, 3); ``F``
triangles as vertex indices, (m, 3), counter-clockwise seen from outside.
"""

import math

import numpy as np
from scipy.spatial import ConvexHull


def convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hull of ``points`` (k, 3) with outward-oriented triangles; returns (V, F)."""
    points = np.asarray(points, dtype=float)
    hull = ConvexHull(points)
    used = np.unique(hull.simplices)
    remap = -np.ones(len(points), dtype=int)
    remap[used] = np.arange(len(used))
    V = points[used]
    F = remap[hull.simplices]
    centre = V.mean(axis=0)
    for i, (a, b, c) in enumerate(F):
        normal = np.cross(V[b] - V[a], V[c] - V[a])
        if normal @ (V[a] - centre) < 0:
            F[i] = (a, c, b)
    return V, F


def regular_polygon(circumradius: float, n: int, z: float, phase: float) -> np.ndarray:
    """Vertices of a regular n-gon at height z, first vertex at angle ``phase`` rad, (n, 3)."""
    angles = phase + 2.0 * math.pi * np.arange(n) / n
    return np.column_stack(
        [circumradius * np.cos(angles), circumradius * np.sin(angles), np.full(n, z)]
    )


def frustum(
    r_bottom: float, r_top: float, z_bottom: float, z_top: float, n: int, phase: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Regular n-gon frustum; radii are circumradii (vertex distances), m."""
    points = np.vstack(
        [
            regular_polygon(r_bottom, n, z_bottom, phase),
            regular_polygon(r_top, n, z_top, phase),
        ]
    )
    return convex_hull(points)


def wall_sector(
    *,
    inner: float,
    outer: float,
    depth: float,
    chamfer: float,
    centre: float,
    half_angle: float,
    x0: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """One convex wall piece of a polygonal hole whose top face is at z = 0.

    The piece spans the angles ``centre ± half_angle`` about the hole axis (at
    x = ``x0``, y = 0). Its inner face is the polygon edge at distance ``inner``
    from the axis (the hole's inscribed radius), cut by a 45° entry chamfer of
    leg ``chamfer`` (inner distance ``inner + chamfer`` at z = 0, ``inner`` at
    z = −chamfer); its outer face is at distance ``outer``; it runs from z = 0
    down to z = −depth. All lengths m, angles rad.
    """
    scale = 1.0 / math.cos(half_angle)
    profile = [(outer, 0.0), (outer, -depth), (inner, -depth)]
    profile += [(inner + chamfer, 0.0), (inner, -chamfer)] if chamfer > 0 else [(inner, 0.0)]
    points = []
    for phi in (centre - half_angle, centre + half_angle):
        for distance, z in profile:
            rho = distance * scale
            points.append((x0 + rho * math.cos(phi), rho * math.sin(phi), z))
    return convex_hull(np.array(points))


def obj_text(V: np.ndarray, F: np.ndarray) -> str:
    """Wavefront OBJ text of a triangle mesh (1-based indices)."""
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in V]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F]
    return "\n".join(lines) + "\n"


def mass_properties(V: np.ndarray, F: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Volume, centroid and second moment of a closed, outward-oriented triangle mesh.

    Sums signed tetrahedra (origin, a, b, c).

    Returns:
        volume (m³), centroid (m, (3,)), and S = ∫ x xᵀ dV about the origin (m⁵, (3, 3)).
    """
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    volume = float(vol.sum())
    centroid = (vol[:, None] * (a + b + c) / 4.0).sum(axis=0) / volume
    s = a + b + c
    outer = (
        np.einsum("ni,nj->nij", a, a)
        + np.einsum("ni,nj->nij", b, b)
        + np.einsum("ni,nj->nij", c, c)
        + np.einsum("ni,nj->nij", s, s)
    )
    S = (vol[:, None, None] * outer).sum(axis=0) / 20.0
    return volume, centroid, S
