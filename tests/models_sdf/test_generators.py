"""facet_error, mesh mass properties (vs Drake) and shipped-file freshness."""

import math
import sys

import numpy as np
import pytest
from pydrake.geometry import Convex
from pydrake.multibody.tree import CalcSpatialInertia

import precise_insert.models_sdf as models_sdf
from precise_insert.models_sdf import PACKAGE_DIR, facet_error
from precise_insert.models_sdf.parts import meshes
from precise_insert.models_sdf.parts.peg import peg_mass_properties
from precise_insert.models_sdf.tools.make_arm import arm_sdf
from precise_insert.models_sdf.tools.make_stage import stage_sdf
from precise_insert.scenarios import make_scenario


def test_facet_error_hand_computed():
    # r = 5 mm, h = 0.5 mm: n = ceil(62.83) = 63, error = 5e-3 (1 - cos(pi/63)).
    assert facet_error(5e-3, 0.5e-3) == pytest.approx(5e-3 * (1 - math.cos(math.pi / 63)))
    assert facet_error(5e-3, 0.5e-3) == pytest.approx(6.2159e-6, rel=1e-4)
    # 64 sides at r = 5 mm (DESIGN.md): h just over 2πr/64 gives n = 64 (≈ 6 µm).
    assert facet_error(5e-3, 2 * math.pi * 5e-3 / 64 * 1.000001) == pytest.approx(
        5e-3 * (1 - math.cos(math.pi / 64))
    )


@pytest.mark.parametrize(
    ("radius", "hint", "field"),
    [(-1.0, 1e-3, "radius"), (1e-3, 0.0, "resolution_hint"), (float("nan"), 1e-3, "radius")],
)
def test_facet_error_rejects_bad_values(radius, hint, field):
    with pytest.raises(ValueError, match=field):
        facet_error(radius, hint)
    with pytest.raises(TypeError, match="radius"):
        facet_error("1", 1e-3)


def test_convex_mass_properties_match_drake(tmp_path):
    V, F = meshes.wall_sector(
        inner=1e-3,
        outer=2e-3,
        depth=1e-3,
        chamfer=0.2e-3,
        centre=0.3,
        half_angle=math.pi / 16,
        x0=2e-3,
    )
    path = tmp_path / "sector.obj"
    path.write_text(meshes.obj_text(V, F))
    volume, centroid, S = meshes.mass_properties(V, F)
    M = CalcSpatialInertia(Convex(str(path)), 1.0)
    assert volume == pytest.approx(M.get_mass(), rel=1e-9), "volume differs from Drake"
    np.testing.assert_allclose(centroid, M.get_com(), rtol=1e-9, err_msg="centroid")
    I_origin = np.trace(S) * np.eye(3) - S  # unit density, about the origin
    np.testing.assert_allclose(
        I_origin,
        M.CalcRotationalInertia().CopyToFullMatrix3(),
        rtol=1e-8,
        err_msg="inertia about the origin",
    )


def test_peg_inertia_of_sharp_cylinder_is_analytic():
    scenario = make_scenario("micro_peg")
    peg = scenario.peg
    peg.chamfer = 0.0
    mass, com, I = peg_mass_properties(peg, scenario.contact)
    r, L = peg.radius, peg.length
    np.testing.assert_allclose(com, [0, 0, L / 2], atol=1e-15)
    expected = np.diag([mass * (3 * r * r + L * L) / 12] * 2 + [mass * r * r / 2])
    np.testing.assert_allclose(I, expected, rtol=1e-12, err_msg="cylinder inertia")


def test_shipped_robot_files_match_generators():
    robots = PACKAGE_DIR / "robots"
    assert (robots / "arm7.sdf").read_text() == arm_sdf(), "rerun tools/make_arm.py"
    assert (robots / "micro_stage.sdf").read_text() == stage_sdf(), "rerun tools/make_stage.py"


def test_import_does_not_pull_drake():
    import subprocess

    code = "import precise_insert.models_sdf, sys; print('pydrake' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", "importing models_sdf must not import pydrake"
    assert models_sdf.ARM_HOME_Q.shape == (7,)
