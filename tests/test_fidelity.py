"""Analytic penetration and travel measurement against hand geometry."""

import math

import numpy as np
import pytest

from precise_insert.fidelity import (
    hole_penetration_depth,
    lateral_travel,
    max_penetration,
    peg_surface_points,
)
from precise_insert.models_sdf.geometry import HoleGeometry, PegGeometry

R_PEG = 5e-3
CLEAR = 20e-6


def _peg(chamfer=0.2e-3, shape="round", **kw):
    return PegGeometry(shape=shape, radius=R_PEG, length=10e-3, chamfer=chamfer, mass=5e-3, **kw)


def _hole(chamfer=0.2e-3, **kw):
    return HoleGeometry(
        style="plate", clearance=CLEAR, depth=5e-3, chamfer=chamfer, outer_half_width=10e-3, **kw
    )


def _pose(x=0.0, y=0.0, z=0.0, tilt_y=0.0):
    c, s = math.cos(tilt_y), math.sin(tilt_y)
    T = np.eye(4)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = [x, y, z]
    return T[None]


def _meridian_distance(rho, z, R, c_h, depth):
    """Brute force: distance from (rho, z) inside the wall to the wall's profile polyline."""
    far = 1.0
    profile = [(far, 0.0), (R + c_h, 0.0), (R, -c_h), (R, -depth), (far, -depth)]
    best = np.inf
    for (a0, b0), (a1, b1) in zip(profile[:-1], profile[1:], strict=True):
        d = np.array([a1 - a0, b1 - b0])
        t = np.clip(((rho - a0) * d[0] + (z - b0) * d[1]) / (d @ d), 0.0, 1.0)
        best = min(best, math.hypot(rho - a0 - t * d[0], z - b0 - t * d[1]))
    return best


def test_round_depth_matches_brute_force_profile_distance():
    peg, hole = _peg(), _hole()
    R = R_PEG + CLEAR
    rng = np.random.default_rng(0)
    rho = rng.uniform(R - 0.5e-3, R + 1.0e-3, 400)
    z = rng.uniform(-5.5e-3, 0.5e-3, 400)
    phi = rng.uniform(0, 2 * math.pi, 400)
    p = np.column_stack([rho * np.cos(phi), rho * np.sin(phi), z])
    got = hole_penetration_depth(p, peg, hole)
    for k in range(len(p)):
        inside = -5e-3 < z[k] < 0 and rho[k] > R and rho[k] - z[k] > R + hole.chamfer
        want = _meridian_distance(rho[k], z[k], R, hole.chamfer, 5e-3) if inside else 0.0
        assert got[k] == pytest.approx(want, abs=1e-12), (
            f"depth at rho={rho[k]}, z={z[k]}: got {got[k]}, brute force {want}"
        )


def test_centred_peg_has_no_penetration():
    result = max_penetration(_pose(z=-2e-3), _peg(), _hole())
    assert result.max_penetration_m == 0.0, f"centred peg penetrates {result.max_penetration_m} m"


@pytest.mark.parametrize("delta", [0.0, 1e-6, 5e-6, 30e-6])
def test_shift_beyond_clearance_penetrates_by_the_excess(delta):
    result = max_penetration(_pose(x=CLEAR + delta, z=-2e-3), _peg(), _hole())
    assert result.max_penetration_m == pytest.approx(delta, abs=1e-9), (
        f"peg shifted by clearance + {delta} m: penetration {result.max_penetration_m} m"
    )
    if delta > 0:
        assert result.p_HP[0] > R_PEG, f"deepest point {result.p_HP} is not on the +x wall"


def test_shift_along_y_and_diagonal_is_isotropic():
    delta = 4e-6
    s = (CLEAR + delta) / math.sqrt(2)
    result = max_penetration(_pose(x=s, y=s, z=-2e-3), _peg(), _hole())
    assert result.max_penetration_m == pytest.approx(delta, abs=2e-8), result.max_penetration_m


def test_peg_sunk_into_top_face_off_the_hole():
    delta = 7e-6
    # Sharp peg shifted 3 mm off the axis and pressed delta into the top face:
    # its tip-face points over solid material, away from the bore edge, are
    # exactly delta deep.
    result = max_penetration(_pose(x=-3e-3, z=-delta), _peg(chamfer=0.0), _hole())
    assert result.max_penetration_m == pytest.approx(delta, abs=1e-9), result.max_penetration_m


def test_sharp_peg_on_chamfered_rim_depth_is_normal_to_the_chamfer():
    # Sharp peg (no chamfer) shifted so its tip edge sits over the 45° entry
    # chamfer of the hole, at height z = -u: depth = (rho - z - (R + c_h))/√2.
    peg, hole = _peg(chamfer=0.0), _hole(chamfer=0.2e-3)
    R = R_PEG + CLEAR
    shift, u = 0.2e-3, 40e-6
    rho_edge = R_PEG + shift
    want = (rho_edge + u - (R + hole.chamfer)) / math.sqrt(2)
    assert want > 0
    result = max_penetration(_pose(x=shift, z=-u), peg, hole)
    assert result.max_penetration_m == pytest.approx(want, rel=1e-3), (
        f"got {result.max_penetration_m}, hand geometry {want}"
    )


def test_tilted_peg_in_sharp_hole():
    # Peg tilted by a about y, tip centre at depth d0 on the axis, hole without
    # chamfer. The +x generator crosses the top face at x_top; below it the
    # depth is min(x(u) - R, u) with x(u) = x_top - u·tan(a), so the maximum
    # is u* = (x_top - R)/(1 + tan a).
    a, d0 = math.radians(1.0), 2e-3
    peg, hole = _peg(chamfer=0.0), _hole(chamfer=0.0)
    R = R_PEG + CLEAR
    z_along = (d0 + R_PEG * math.sin(a)) / math.cos(a)  # E-height of the crossing
    x_top = R_PEG * math.cos(a) + z_along * math.sin(a)
    want = (x_top - R) / (1 + math.tan(a))
    assert want > 0
    result = max_penetration(_pose(z=-d0, tilt_y=a), peg, hole)
    assert result.max_penetration_m == pytest.approx(want, rel=2e-3), (
        f"tilted peg: got {result.max_penetration_m}, hand geometry {want}"
    )


def test_small_tilt_within_clearance_does_not_penetrate():
    # Tilt about the tip centre so the +x generator at the top face moves by
    # less than the clearance: tan(a)·d0 < CLEAR (up to the tiny cos terms).
    a = 0.5 * CLEAR / 2e-3
    result = max_penetration(_pose(z=-2e-3, tilt_y=a), _peg(chamfer=0.0), _hole(chamfer=0.0))
    assert result.max_penetration_m == 0.0, result.max_penetration_m


def test_square_peg_shift_and_pin_header():
    sq = max_penetration(_pose(x=CLEAR + 3e-6, z=-2e-3), _peg(shape="square"), _hole())
    assert sq.max_penetration_m == pytest.approx(3e-6, abs=1e-9), sq.max_penetration_m
    pins = PegGeometry(
        shape="round",
        radius=0.44e-3,
        length=3e-3,
        chamfer=0.1e-3,
        mass=1e-3,
        num_pins=4,
        pitch=2.54e-3,
    )
    pcb = HoleGeometry(
        style="pcb", clearance=10e-6, depth=1.6e-3, chamfer=0.05e-3, outer_half_width=6e-3
    )
    aligned = max_penetration(_pose(z=-1e-3), pins, pcb)
    assert aligned.max_penetration_m == 0.0, aligned.max_penetration_m
    shifted = max_penetration(_pose(y=10e-6 + 2e-6, z=-1e-3), pins, pcb)
    assert shifted.max_penetration_m == pytest.approx(2e-6, abs=1e-9), shifted.max_penetration_m
    # a pitch error of 12 µm on one pin: that pin alone is 2 µm into its bore's wall
    pins.pin_offsets = [0.0, 12e-6, 0.0, 0.0]
    bent = max_penetration(_pose(z=-1e-3), pins, pcb)
    assert bent.max_penetration_m == pytest.approx(2e-6, abs=1e-9), bent.max_penetration_m
    pins.pin_offsets = [6e-6, -6e-6, 6e-6, -6e-6]  # inside the 10 µm clearance
    assert max_penetration(_pose(z=-1e-3), pins, pcb).max_penetration_m == 0.0


def test_trajectory_reports_the_deepest_pose():
    X = np.concatenate([_pose(x=CLEAR * f, z=-2e-3) for f in (0.0, 0.5, 1.3, 0.9)])
    result = max_penetration(X, _peg(), _hole())
    assert result.index == 2, f"deepest pose is 2, got {result.index}"
    assert result.max_penetration_m == pytest.approx(0.3 * CLEAR, abs=1e-9)
    assert result.per_pose_m.shape == (4,)


def test_lateral_travel_and_bad_input():
    X = np.concatenate([_pose(x=3e-6, y=4e-6), _pose(x=-1e-6)])
    assert lateral_travel(X) == pytest.approx(5e-6)
    assert lateral_travel(X, start=1) == pytest.approx(1e-6)
    with pytest.raises(ValueError, match="X_HE"):
        lateral_travel(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="n_around"):
        peg_surface_points(_peg(), n_around=1)
    with pytest.raises(ValueError, match="non-finite"):
        hole_penetration_depth(np.full((1, 3), np.nan), _peg(), _hole())
