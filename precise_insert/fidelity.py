"""Geometric fidelity of a simulated insertion, measured against the true parts.

A simulator's contact model lets parts overlap (hydroelastic compliance, soft
constraints, faceted meshes). This module measures how much, from nothing but
the recorded pose trajectory ``X_HE`` and the *analytic* part geometry of the
scenario — never the simulator's own meshes:

- :func:`max_penetration`: the deepest point of the true peg surface inside
  the true hole solid over a trajectory.
- :func:`lateral_travel`: how far the part frame's origin Eo moved away from
  the hole axis, to be compared with the true radial clearance.

True geometry (frames as in docs/ARCHITECTURE.md):

- Peg, in E: each pin is a round cylinder of radius r (or a square prism of
  half side r, sides along E's x and y) from the tip face z = 0 to z = L, with
  a 45° tip chamfer of leg c: at height z < c its radius (half side) is
  r − c + z. Pins of a header sit on a row along E's x at
  x_k = (k − (n − 1)/2)·pitch + e_k, e_k the pin's pitch error
  (``peg.pin_offsets``; the bores stay at e_k = 0).
- Hole part, in H: the slab −depth ≤ z ≤ 0 (lateral extent taken as
  unbounded, which changes nothing where a peg can reach), minus one bore per
  pin at (x_k, 0): round of radius R = r + clearance (square of half side R,
  sides along H's x and y), widened by a 45° entry chamfer of leg c_h so that
  at height −c_h ≤ z ≤ 0 the bore radius (half side) is R + c_h + z.

Penetration depth of a point is its distance to the boundary of the hole
solid when it lies inside (0 outside). For round bores it is exact (distance
in the meridian plane); for square bores the distance to the chamfer pyramid
is the largest of its four face-plane distances, exact on the faces and low by
at most a factor √2 next to the pyramid's edges.

All lengths in metres.
"""

import math
from dataclasses import dataclass

import numpy as np

from precise_insert.models_sdf.geometry import HoleGeometry, PegGeometry

__all__ = [
    "PenetrationResult",
    "bore_centres",
    "hole_penetration_depth",
    "lateral_travel",
    "max_penetration",
    "peg_surface_points",
]

_SQRT2 = math.sqrt(2.0)


def bore_centres(peg: PegGeometry) -> np.ndarray:
    """x of each bore axis in H (each pin's nominal place in E), m, (num_pins,)."""
    n = int(peg.num_pins)
    return (np.arange(n) - 0.5 * (n - 1)) * (peg.pitch if n > 1 else 0.0)


def pin_axes(peg: PegGeometry) -> np.ndarray:
    """x of each pin axis in E, m, (num_pins,): its bore's place plus its pitch error."""
    errors = np.asarray(peg.pin_offsets, dtype=float) if peg.pin_offsets else 0.0
    return bore_centres(peg) + errors


# ---------------------------------------------------------------- peg surface
#
# One pin's surface is a profile swept around its axis. The profile is
# parameterised by arc length s: the tip face (radius 0 → r − c at z = 0),
# the chamfer (r − c → r while z goes 0 → c), then the side wall (radius r,
# z from c to L). The cross-section is a circle or a square, parameterised by
# an angle φ ∈ [0, 2π) (for the square: a quarter of the perimeter per π/2).


def _profile_length(peg: PegGeometry) -> float:
    return (peg.radius - peg.chamfer) + _SQRT2 * peg.chamfer + (peg.length - peg.chamfer)


def _profile(peg: PegGeometry, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radius (half side) and height in E of profile points at arc length s, m."""
    r, c = float(peg.radius), float(peg.chamfer)
    s = np.clip(s, 0.0, _profile_length(peg))
    s1, s2 = r - c, r - c + _SQRT2 * c
    half = np.where(s < s1, s, np.where(s < s2, r - c + (s - s1) / _SQRT2, r))
    z = np.where(s < s1, 0.0, np.where(s < s2, (s - s1) / _SQRT2, c + (s - s2)))
    return half, z


def _section(shape: str, phi: np.ndarray) -> np.ndarray:
    """Unit cross-section points (radius or half side 1) at parameter φ, (k, 2)."""
    if shape == "round":
        return np.column_stack([np.cos(phi), np.sin(phi)])
    w = np.mod(phi, 2.0 * math.pi) / (0.5 * math.pi)  # 0..4, one unit per side
    side = np.floor(w).astype(int) % 4
    t = 2.0 * (w - np.floor(w)) - 1.0  # -1..1 along the side
    x = np.choose(side, [np.ones_like(t), -t, -np.ones_like(t), t])
    y = np.choose(side, [t, np.ones_like(t), -t, -np.ones_like(t)])
    return np.column_stack([x, y])


def _surface(peg: PegGeometry, pin: np.ndarray, s: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Points in E for (pin index, arc length, angle) triples, m, (k, 3)."""
    half, z = _profile(peg, s)
    xy = _section(peg.shape, phi) * half[:, None]
    xy[:, 0] += pin_axes(peg)[pin]
    return np.column_stack([xy, z])


def _validate_sampling(n_around: int, n_profile: int) -> None:
    for name, value in (("n_around", n_around), ("n_profile", n_profile)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 2:
            raise ValueError(f"{name} must be an integer >= 2, got {value!r}")


def _surface_grid(peg: PegGeometry, n_around: int, n_profile: int):
    """(pin, s, φ) of a regular grid over every pin's surface, each (k,)."""
    _validate_sampling(n_around, n_profile)
    s = np.linspace(0.0, _profile_length(peg), n_profile)
    # the profile's corners are always sampled exactly
    corners = [peg.radius - peg.chamfer, peg.radius - peg.chamfer + _SQRT2 * peg.chamfer]
    s = np.unique(np.concatenate([s, corners]))
    phi = 2.0 * math.pi * np.arange(n_around) / n_around
    pin, S, P = np.meshgrid(np.arange(peg.num_pins), s, phi, indexing="ij")
    return pin.ravel(), S.ravel(), P.ravel()


def peg_surface_points(
    peg: PegGeometry, *, n_around: int = 128, n_profile: int = 200
) -> np.ndarray:
    """Sample the true surface of the peg (all pins) in its frame E.

    Args:
        peg: the true part geometry (lengths m).
        n_around: samples around the cross-section.
        n_profile: samples along the profile (tip face, chamfer, side wall),
            spread evenly by arc length; the profile's corners are added.

    Returns:
        p_EP: sample points in E, m, (k, 3).
    """
    if not isinstance(peg, PegGeometry):
        raise TypeError(f"peg must be a PegGeometry, got {type(peg).__name__}")
    return _surface(peg, *_surface_grid(peg, n_around, n_profile))


# ---------------------------------------------------------------- hole solid


def _distance_to_round_bore(
    dx: np.ndarray, y: np.ndarray, z: np.ndarray, R: float, c_h: float
) -> np.ndarray:
    rho = np.hypot(dx, y)
    d = np.maximum(rho - R, 0.0)
    if c_h > 0:  # the chamfer cone {rho - z <= R + c_h} in the meridian plane
        d = np.minimum(d, np.maximum((rho - z - (R + c_h)) / _SQRT2, 0.0))
    return d


def _distance_to_square_bore(
    dx: np.ndarray, y: np.ndarray, z: np.ndarray, R: float, c_h: float
) -> np.ndarray:
    ex = np.maximum(np.abs(dx) - R, 0.0)
    ey = np.maximum(np.abs(y) - R, 0.0)
    d = np.hypot(ex, ey)
    if c_h > 0:  # the chamfer pyramid {max(|x|, |y|) - z <= R + c_h}
        worst = np.maximum(np.abs(dx), np.abs(y)) - z - (R + c_h)
        d = np.minimum(d, np.maximum(worst / _SQRT2, 0.0))
    return d


def hole_penetration_depth(p_HP: np.ndarray, peg: PegGeometry, hole: HoleGeometry) -> np.ndarray:
    """Depth of points inside the true hole solid (0 for points outside it).

    Args:
        p_HP: points in the hole frame H, m, (k, 3).
        peg: peg geometry (sets the bore size and the pin layout).
        hole: hole geometry (clearance, depth, entry chamfer).

    Returns:
        Depth below the solid's nearest surface, m, (k,), ≥ 0.
    """
    p = np.asarray(p_HP, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"p_HP must have shape (k, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("p_HP contains non-finite values")
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    R = float(peg.radius + hole.clearance)
    c_h = float(hole.chamfer)
    bore = _distance_to_round_bore if peg.shape == "round" else _distance_to_square_bore
    to_bore = np.full(len(p), np.inf)
    for xc in bore_centres(peg):
        to_bore = np.minimum(to_bore, bore(x - xc, y, z, R, c_h))
    slab = np.minimum(-z, z + float(hole.depth))
    return np.maximum(np.minimum(slab, to_bore), 0.0)


# ---------------------------------------------------------------- trajectories


@dataclass(frozen=True)
class PenetrationResult:
    """The deepest overlap of the true peg with the true hole solid.

    Attributes:
        max_penetration_m: largest depth over samples and poses, m.
        index: index of the pose where it occurred (-1 for an empty trajectory).
        p_HP: the deepest point in H, m, (3,) (zeros if no overlap).
        per_pose_m: largest depth at each pose, m, (N,).
    """

    max_penetration_m: float
    index: int
    p_HP: np.ndarray
    per_pose_m: np.ndarray


def _check_poses(X_HE: np.ndarray) -> np.ndarray:
    X = np.asarray(X_HE, dtype=float)
    if X.ndim != 3 or X.shape[1:] != (4, 4):
        raise ValueError(f"X_HE must have shape (N, 4, 4), got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise ValueError("X_HE contains non-finite values")
    return X


def _deepest_on_grid(T: np.ndarray, grid, peg, hole) -> tuple[float, int]:
    p_H = _surface(peg, *grid) @ T[:3, :3].T + T[:3, 3]
    d = hole_penetration_depth(p_H, peg, hole)
    k = int(np.argmax(d))
    return float(d[k]), k


def _refine(T: np.ndarray, peg, hole, start, steps: tuple[float, float]):
    """Local grid search around (pin, s, φ) = start; returns (depth, p_EP)."""
    pin, s0, phi0 = start
    ds, dphi = steps
    best, point = -1.0, None
    for _ in range(4):
        S, P = np.meshgrid(s0 + ds * np.linspace(-2, 2, 21), phi0 + dphi * np.linspace(-2, 2, 21))
        grid = (np.full(S.size, pin), S.ravel(), P.ravel())
        depth, k = _deepest_on_grid(T, grid, peg, hole)
        s0, phi0 = grid[1][k], grid[2][k]
        best, point = depth, _surface(peg, *(g[k : k + 1] for g in grid))[0]
        ds, dphi = ds / 5.0, dphi / 5.0
    return best, point


def max_penetration(
    X_HE: np.ndarray,
    peg: PegGeometry,
    hole: HoleGeometry,
    *,
    refine_poses: int = 5,
    n_around: int = 96,
    n_profile: int = 160,
) -> PenetrationResult:
    """Largest depth of the true peg surface inside the true hole solid.

    Every pose is checked on a regular surface grid (``n_around`` ×
    ``n_profile`` per pin); for the ``refine_poses`` deepest poses the deepest
    grid point is then refined by a local grid search on the surface (four
    rounds, each 5× finer), which resolves sharp edges to well under 1 nm.

    Args:
        X_HE: poses of E in H, (N, 4, 4) homogeneous matrices (m).
        peg: true peg geometry.
        hole: true hole geometry.
        refine_poses: poses whose deepest point is refined.
        n_around, n_profile: surface grid size per pin.

    Returns:
        PenetrationResult.
    """
    X = _check_poses(X_HE)
    if len(X) == 0:
        return PenetrationResult(0.0, -1, np.zeros(3), np.zeros(0))
    grid = _surface_grid(peg, n_around, n_profile)
    p_E = _surface(peg, *grid)
    per_pose = np.zeros(len(X))
    arg = np.zeros(len(X), dtype=int)
    for i, T in enumerate(X):
        d = hole_penetration_depth(p_E @ T[:3, :3].T + T[:3, 3], peg, hole)
        arg[i] = int(np.argmax(d))
        per_pose[i] = d[arg[i]]
    steps = (_profile_length(peg) / (n_profile - 1), 2.0 * math.pi / n_around)
    best, index, point = 0.0, -1, np.zeros(3)
    for i in np.argsort(per_pose)[::-1][: max(1, int(refine_poses))]:
        if per_pose[i] <= 0.0:
            break
        start = tuple(g[arg[i]] for g in grid)
        depth, p_EP = _refine(X[i], peg, hole, start, steps)
        per_pose[i] = max(per_pose[i], depth)
        if per_pose[i] > best:
            best, index, point = per_pose[i], int(i), p_EP
    if index < 0:
        return PenetrationResult(0.0, int(np.argmax(per_pose)), np.zeros(3), per_pose)
    T = X[index]
    return PenetrationResult(float(best), index, T[:3, :3] @ point + T[:3, 3], per_pose)


def lateral_travel(X_HE: np.ndarray, *, start: int = 0, stop: int | None = None) -> float:
    """Largest distance of Eo from the hole axis over poses ``start:stop``.

    For a single peg this is the lateral travel the hole allowed; a true rigid
    pair gives at most the radial clearance (plus the tilt the bore permits).

    Args:
        X_HE: poses of E in H, (N, 4, 4) (m).
        start, stop: slice of the trajectory to consider.

    Returns:
        max_i sqrt(x_i² + y_i²) of p_HEo, m (0 for an empty slice).
    """
    X = _check_poses(X_HE)[start:stop]
    if len(X) == 0:
        return 0.0
    return float(np.max(np.hypot(X[:, 0, 3], X[:, 1, 3])))
