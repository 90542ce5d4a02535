"""Tetrahedral meshes of solids of revolution for compliant-hydroelastic pegs (VTK).

A profile in the (ρ, z) half plane (ρ ≥ 0 the distance from the z axis) is
triangulated and swept about the z axis in ``n`` sectors; each swept triangle
is a prism split into three tetrahedra. Points on the axis (ρ = 0) are shared
by all sectors, so prisms that touch the axis lose their degenerate tetrahedra.
The split is the "lower index to higher index of the next sector" rule: the
quadrilateral face that a profile edge (p, q), p < q, sweeps in sector j is cut
along the diagonal from p in sector j to q in sector j + 1, the same from both
sides, so the mesh is conforming. Boundary facets are planar trapezoids with
their corners on the circles of the profile points (first corner on +x).

Drake builds the pressure field of a ``.vtk`` compliant mesh from each
vertex's distance to the mesh boundary, scaled so that the farthest vertex has
the hydroelastic modulus E (``MakeVolumeMeshPressureField``). The profiles here
therefore place their interior vertices where that rule reproduces the field of
a solid: an inner layer at depth ``shell`` below the surface (every inner
vertex exactly ``shell`` from the boundary) and one axis vertex at the point of
greatest depth, so the pressure rises as E·depth/d_max through the shell,
d_max = min(r, L/2) like Drake's own cylinder field.

Pure numpy; no Drake.
"""

import math

import numpy as np

_SQRT2 = math.sqrt(2.0)


def revolve(
    points: np.ndarray, triangles: np.ndarray, sectors: int
) -> tuple[np.ndarray, np.ndarray]:
    """Sweep a triangulated (ρ, z) profile about z into a conforming tet mesh.

    Args:
        points: profile points (ρ, z), m, (k, 2); ρ ≥ 0, ρ = 0 on the axis.
        triangles: profile triangles as point indices, (m, 3).
        sectors: number of angular sectors n ≥ 3.

    Returns:
        (V, T): vertices in the part frame, m, (N, 3); tetrahedra as vertex
        indices with positive volume ((v1 − v0) × (v2 − v0) · (v3 − v0) > 0,
        Drake's convention), (M, 4).

    Raises:
        ValueError: bad sizes, a negative ρ, or a degenerate tetrahedron.
    """
    points = np.asarray(points, dtype=float)
    triangles = np.asarray(triangles, dtype=int)
    if points.ndim != 2 or points.shape[1] != 2:
        raise ValueError(f"points must have shape (k, 2), got {points.shape!r}")
    if triangles.ndim != 2 or triangles.shape[1] != 3:
        raise ValueError(f"triangles must have shape (m, 3), got {triangles.shape!r}")
    if isinstance(sectors, bool) or not isinstance(sectors, int) or sectors < 3:
        raise ValueError(f"sectors must be an integer >= 3, got {sectors!r}")
    if np.any(points[:, 0] < 0):
        raise ValueError(f"profile points need rho >= 0, got min rho {points[:, 0].min()!r}")
    on_axis = points[:, 0] == 0.0
    index = -np.ones((len(points), sectors), dtype=int)
    vertices = []
    angles = 2.0 * math.pi * np.arange(sectors) / sectors
    for i, (rho, z) in enumerate(points):
        if on_axis[i]:
            index[i, :] = len(vertices)
            vertices.append((0.0, 0.0, z))
            continue
        index[i, :] = len(vertices) + np.arange(sectors)
        vertices.extend((rho * math.cos(a), rho * math.sin(a), z) for a in angles)
    V = np.array(vertices)
    tets = []
    for tri in triangles:
        a, b, c = sorted(int(v) for v in tri)
        for j in range(sectors):
            k = (j + 1) % sectors
            A, B, C = index[a, j], index[b, j], index[c, j]
            A2, B2, C2 = index[a, k], index[b, k], index[c, k]
            for tet in ((A, B, C, C2), (A, B, B2, C2), (A, A2, B2, C2)):
                if len(set(tet)) == 4:
                    tets.append(tet)
    T = np.array(tets, dtype=int)
    volume = signed_volumes(V, T)
    T[volume < 0] = T[volume < 0][:, [0, 2, 1, 3]]
    size = np.ptp(V, axis=0).max()
    if np.any(np.abs(volume) <= 1e-12 * size**3):
        raise ValueError("the swept profile has a degenerate tetrahedron")
    return V, T


def signed_volumes(V: np.ndarray, T: np.ndarray) -> np.ndarray:
    """Signed volume of each tetrahedron, m³, (M,)."""
    a, b, c, d = (V[T[:, i]] for i in range(4))
    return np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) / 6.0


def boundary_triangles(T: np.ndarray) -> np.ndarray:
    """Faces used by exactly one tetrahedron, oriented outward, (m, 3)."""
    faces = np.vstack([T[:, [0, 2, 1]], T[:, [0, 1, 3]], T[:, [1, 2, 3]], T[:, [0, 3, 2]]])
    keys = np.sort(faces, axis=1)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    return faces[counts[inverse.ravel()] == 1]


def _quad(p: int, q: int, r: int, s: int) -> list[tuple[int, int, int]]:
    """Two triangles of the quadrilateral p, q, r, s (in order around it)."""
    return [(p, q, r), (p, r, s)]


def round_peg_profile(
    radius: float, length: float, chamfer: float, shell: float, layers: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated (ρ, z) profile of a round peg with a 45° tip chamfer.

    The solid spans z ∈ [0, length] (tip at z = 0); its outline is (0, 0),
    (r − c, 0), (r, c), (r, L), (0, L). Interior points: the outline offset
    inward by ``shell`` (each exactly ``shell`` from the boundary) and the
    axis point of greatest depth (0, L/2). The band between outline and
    offset is cut into ``layers`` slices along the shaft; the core is a fan
    from the axis point.

    Args:
        radius: r, m.
        length: L, m.
        chamfer: c, 45° chamfer leg, m (0 = sharp edge).
        shell: depth of the inner layer, m; 0 < shell < min(r − c, L/2).
        layers: slices of the shaft's band along z (≥ 1).

    Returns:
        (points (k, 2) m, triangles (m, 3)).
    """
    r, L, c, t = radius, length, chamfer, shell
    if not 0 < t < min(r - c, 0.5 * L):
        raise ValueError(
            f"shell {shell!r} m must be in (0, min(radius - chamfer, length / 2)) = "
            f"(0, {min(r - c, 0.5 * L)!r})"
        )
    if isinstance(layers, bool) or not isinstance(layers, int) or layers < 1:
        raise ValueError(f"layers must be an integer >= 1, got {layers!r}")
    outline, inner = [(0.0, 0.0)], [(0.0, t)]
    pairs = [(0, 0)]  # (outline index, inner index) along the band, tip to top
    if c > 0 and t < c / (2.0 - _SQRT2):  # the inner chamfer face survives
        outline += [(r - c, 0.0), (r, c)]
        inner += [(r - c + t - _SQRT2 * t, t), (r - t, c - t + _SQRT2 * t)]
        pairs += [(1, 1), (2, 2)]
    elif c > 0:
        outline += [(r - c, 0.0), (r, c)]
        inner += [(r - t, t)]
        pairs += [(1, 1), (2, 1)]
    else:
        outline += [(r, 0.0)]
        inner += [(r - t, t)]
        pairs += [(1, 1)]
    z_out = np.linspace(outline[-1][1], L, layers + 1)[1:]
    z_in = np.linspace(inner[-1][1], L - t, layers + 1)[1:]
    for z_o, z_i in zip(z_out, z_in, strict=True):
        outline.append((r, float(z_o)))
        inner.append((r - t, float(z_i)))
        pairs.append((len(outline) - 1, len(inner) - 1))
    outline.append((0.0, L))
    inner.append((0.0, L - t))
    pairs.append((len(outline) - 1, len(inner) - 1))
    n_out = len(outline)
    points = outline + inner + [(0.0, 0.5 * L)]
    axis_mid = len(points) - 1
    tris: list[tuple[int, int, int]] = []
    for (o0, i0), (o1, i1) in zip(pairs[:-1], pairs[1:], strict=True):
        if i0 == i1:
            tris.append((o0, o1, n_out + i0))
        else:
            tris += _quad(o0, o1, n_out + i1, n_out + i0)
    for i in range(len(inner) - 1):
        tris.append((axis_mid, n_out + i, n_out + i + 1))
    return np.array(points), np.array(tris)


def vtk_text(V: np.ndarray, T: np.ndarray) -> str:
    """Legacy ASCII VTK unstructured grid of tetrahedra (cell type 10)."""
    lines = [
        "# vtk DataFile Version 3.0",
        "precise_insert tetrahedral mesh",
        "ASCII",
        "DATASET UNSTRUCTURED_GRID",
        f"POINTS {len(V)} double",
    ]
    lines += [f"{x:.17g} {y:.17g} {z:.17g}" for x, y, z in V]
    lines.append(f"CELLS {len(T)} {5 * len(T)}")
    lines += [f"4 {a} {b} {c} {d}" for a, b, c, d in T]
    lines.append(f"CELL_TYPES {len(T)}")
    lines += ["10"] * len(T)
    return "\n".join(lines) + "\n"
