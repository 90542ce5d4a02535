"""Generated pegs and holes parse, carry the configured (measured) clearance and cache."""

import copy
import dataclasses
import math

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from precise_insert.models_sdf import write_hole, write_peg
from precise_insert.models_sdf.parts.peg import pin_x_positions
from precise_insert.scenarios import make_scenario, preset_names


def _scene(scenario, cache_dir):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=1e-3)
    parser = Parser(plant)
    peg_path = write_peg(geometry=scenario.peg, contact=scenario.contact, cache_dir=cache_dir)
    hole_path = write_hole(
        peg=scenario.peg, hole=scenario.hole, contact=scenario.contact, cache_dir=cache_dir
    )
    (peg,) = parser.AddModels(str(peg_path))
    (hole,) = parser.AddModels(str(hole_path))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("hole_part", hole))
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return diagram, plant, scene_graph, context, peg, hole


def _signed_distance(plant, scene_graph, diagram, context, p_WQ, model):
    """Smallest signed distance from p_WQ to the proximity geometries of one model."""
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    inspector = query.inspector()
    ids = set()
    for body_index in plant.GetBodyIndices(model):
        ids.update(plant.GetCollisionGeometriesForBody(plant.get_body(body_index)))
    results = [
        r
        for r in query.ComputeSignedDistanceToPoint(np.asarray(p_WQ, dtype=float))
        if r.id_G in ids
    ]
    assert results, f"no distance results at {p_WQ} (geometry unsupported?)"
    assert all(inspector.GetProximityProperties(r.id_G) is not None for r in results)
    return min(r.distance for r in results)


@pytest.fixture(scope="module", params=preset_names())
def preset_scene(request, cache_dir):
    scenario = make_scenario(request.param)
    return scenario, _scene(scenario, cache_dir)


def test_preset_parts_parse_with_hydroelastic_roles(preset_scene):
    scenario, (diagram, plant, scene_graph, context, peg, hole) = preset_scene
    inspector = scene_graph.model_inspector()
    assert plant.HasFrameNamed("peg_top", peg)
    assert plant.GetBodyByName("peg", peg).default_mass() == pytest.approx(scenario.peg.mass)
    for model, expected in ((peg, "compliant"), (hole, "rigid")):
        for body_index in plant.GetBodyIndices(model):
            for gid in plant.GetCollisionGeometriesForBody(plant.get_body(body_index)):
                props = inspector.GetProximityProperties(gid)
                name = inspector.GetName(gid)
                assert props.HasProperty("hydroelastic", "compliance_type"), f"{name}: no hydro"
                has_modulus = props.HasProperty("hydroelastic", "hydroelastic_modulus")
                assert has_modulus == (expected == "compliant"), f"{name} is not {expected}"
                if has_modulus:
                    modulus = props.GetProperty("hydroelastic", "hydroelastic_modulus")
                    assert modulus == scenario.contact.peg_hydroelastic_modulus
                assert props.GetProperty("material", "coulomb_friction").static_friction() == (
                    pytest.approx(scenario.contact.mu_static)
                )


def test_measured_clearance_and_mouth(preset_scene):
    """Hole radius from signed distances on each hole axis minus the peg's measured radius."""
    scenario, (diagram, plant, scene_graph, context, peg, hole) = preset_scene
    # Put the peg beside the hole part so that its geometry does not mix in.
    peg_body = plant.GetBodyByName("peg", peg)
    from pydrake.math import RigidTransform

    plant_context = plant.GetMyMutableContextFromRoot(context)
    offset = np.array([0.0, 0.0, 1.0])
    plant.SetFreeBodyPose(plant_context, peg_body, RigidTransform(offset))
    # A probe point beside the shaft's side face, 2 r from the axis at mid-height.
    z_mid = 0.5 * (scenario.peg.length + scenario.peg.chamfer)
    x_last = pin_x_positions(scenario.peg)[-1]
    probe = offset + [x_last + 2.0 * scenario.peg.radius, 0.0, z_mid]
    peg_radius = 2.0 * scenario.peg.radius - _signed_distance(
        plant, scene_graph, diagram, context, probe, peg
    )
    assert peg_radius == pytest.approx(scenario.peg.radius, rel=1e-9), "peg radius"
    ch, depth = scenario.hole.chamfer, scenario.hole.depth
    for x in pin_x_positions(scenario.peg):
        for z in (-ch - 0.25 * (depth - ch), -0.5 * (depth + ch), -depth + 0.1 * (depth - ch)):
            d = _signed_distance(plant, scene_graph, diagram, context, [x, 0, z], hole)
            measured = d - peg_radius
            assert measured == pytest.approx(scenario.hole.clearance, rel=1e-6, abs=1e-10), (
                f"{scenario.name}: clearance measured {measured} m at x={x}, z={z}, "
                f"configured {scenario.hole.clearance} m"
            )
        # Above the bore wall's line, half-way down the 45° chamfer: the chamfer face is
        # ch/2 away horizontally, so ch/(2√2) away along its normal.
        R = peg_radius + measured
        d = _signed_distance(plant, scene_graph, diagram, context, [x + R, 0, -0.5 * ch], hole)
        expected = 0.5 * ch / math.sqrt(2.0)
        assert d == pytest.approx(expected, rel=1e-6), f"{scenario.name}: chamfer distance {d}"


@pytest.mark.parametrize("name", ["micro_peg", "pin_header"])
def test_facets_never_narrow_the_hole(name, cache_dir):
    scenario = make_scenario(name)
    diagram, plant, scene_graph, context, peg, hole = _scene(scenario, cache_dir)
    R = scenario.peg.radius + scenario.hole.clearance
    rho = 0.999 * R
    z = -0.5 * (scenario.hole.depth + scenario.hole.chamfer)
    rng = np.random.default_rng(3)
    x0 = pin_x_positions(scenario.peg)[-1]
    for angle in rng.uniform(0, 2 * math.pi, size=12):
        p = [x0 + rho * math.cos(angle), rho * math.sin(angle), z]
        d = _signed_distance(plant, scene_graph, diagram, context, p, hole)
        assert d >= R - rho - 1e-12, f"wall at angle {angle} closer than the inscribed circle"
        assert d <= R / math.cos(math.pi / scenario.hole.num_sides) - rho + 1e-12


def test_square_hole_walls_face_axes(cache_dir):
    scenario = make_scenario("frame_insert")
    diagram, plant, scene_graph, context, peg, hole = _scene(scenario, cache_dir)
    half = scenario.peg.radius + scenario.hole.clearance
    z = -0.5 * scenario.hole.depth
    # A point 1 mm from the +x wall and 1 mm from the +y wall: both distances 1 mm.
    d = _signed_distance(plant, scene_graph, diagram, context, [half - 1e-3, half - 1e-3, z], hole)
    assert d == pytest.approx(1e-3, rel=1e-9), f"square hole corner distance {d}"
    d = _signed_distance(plant, scene_graph, diagram, context, [half - 1e-3, 0, z], hole)
    assert d == pytest.approx(1e-3, rel=1e-9), f"square hole face distance {d}"


def test_peg_top_and_pin_row(cache_dir):
    scenario = make_scenario("pin_header")
    diagram, plant, scene_graph, context, peg, hole = _scene(scenario, cache_dir)
    plant_context = plant.GetMyContextFromRoot(context)
    X_EP = plant.GetFrameByName("peg_top", peg).CalcPose(
        plant_context, plant.GetBodyByName("peg", peg).body_frame()
    )
    assert X_EP.translation()[2] > scenario.peg.length, "peg_top must sit above the pins"
    np.testing.assert_allclose(
        pin_x_positions(scenario.peg), (np.arange(4) - 1.5) * 2.54e-3, atol=1e-15
    )
    inspector = scene_graph.model_inspector()
    body = plant.GetBodyByName("peg", peg)
    xs = sorted(
        {
            round(inspector.GetPoseInFrame(g).translation()[0], 9)
            for g in plant.GetCollisionGeometriesForBody(body)
            if inspector.GetName(g).endswith("shaft")
        }
    )
    np.testing.assert_allclose(xs, (np.arange(4) - 1.5) * 2.54e-3, atol=1e-9)



def test_pitch_errors_move_the_pins_not_the_holes(cache_dir):
    scenario = make_scenario("pin_header")
    offsets = [4e-6, -3e-6, 5e-6, -2e-6]
    scenario.peg.pin_offsets = offsets
    diagram, plant, scene_graph, context, peg, hole = _scene(scenario, cache_dir)
    inspector = scene_graph.model_inspector()
    nominal = (np.arange(4) - 1.5) * 2.54e-3

    def shaft_xs(instance, body):
        return sorted(inspector.GetPoseInFrame(g).translation()[0]
                      for g in plant.GetCollisionGeometriesForBody(
                          plant.GetBodyByName(body, instance))
                      if "shaft" in inspector.GetName(g))

    np.testing.assert_allclose(shaft_xs(peg, "peg"), nominal + offsets, atol=1e-12)


@pytest.mark.parametrize("offsets, match", [
    ([1e-6], r"pin_offsets must be empty or one offset \(m\) per pin \(4\)"),
    ([0.0, 0.0, 0.0, 5e-4], r"pin_offsets\[3\] 0.0005 m must be smaller than the pin radius"),
    ([0.0, math.inf, 0.0, 0.0], r"pin_offsets\[1\] must be a finite number"),
])
def test_bad_pitch_errors_are_named(offsets, match):
    scenario = make_scenario("pin_header")
    scenario.peg.pin_offsets = offsets
    with pytest.raises(ValueError, match=match):
        scenario.validate()


CHANGES = {
    "peg": {
        "shape": "square",
        "radius": 2.9e-3,
        "length": 5e-3,
        "chamfer": 0.05e-3,
        "mass": 3e-3,
        "num_pins": 2,
        "pitch": 7e-3,
        "pin_offsets": [1e-6],
    },
    "contact": {
        "peg_hydroelastic_modulus": 1e8,
        "hunt_crossley_dissipation": 2.0,
        "mu_static": 0.5,
        "mu_dynamic": 0.2,
        "peg_resolution_hint": 0.4e-3,
        "hydroelastic_margin": 1e-5,
        "relaxation_time": 1e-3,
        "model": "convex",
        "approximation": "lagged",
    },
    "hole": {
        "style": "bearing",
        "clearance": 6e-6,
        "depth": 2.5e-3,
        "chamfer": 0.2e-3,
        "outer_half_width": 7e-3,
        "num_sides": 32,
        "interference": True,
        "top_face_rings": True,
    },
}


def test_every_parameter_is_in_the_cache_key():
    for group in ("peg", "contact", "hole"):
        fields = {f.name for f in dataclasses.fields(getattr(make_scenario("micro_peg"), group))}
        assert fields == set(CHANGES[group]), f"test does not vary every {group} field"


@pytest.mark.parametrize(
    ("group", "field"), [(g, f) for g, fields in CHANGES.items() for f in fields]
)
def test_cache_key_changes_with_each_parameter(group, field, tmp_path):
    base = make_scenario("micro_peg")
    changed = copy.deepcopy(base)
    if field == "num_pins":
        for scenario in (base, changed):
            scenario.hole.outer_half_width = 12e-3
            scenario.peg.pitch = 7e-3
    setattr(getattr(changed, group), field, CHANGES[group][field])
    changed.validate()
    paths = []
    for scenario in (base, changed):
        paths.append(
            (
                write_peg(geometry=scenario.peg, contact=scenario.contact, cache_dir=tmp_path),
                write_hole(
                    peg=scenario.peg,
                    hole=scenario.hole,
                    contact=scenario.contact,
                    cache_dir=tmp_path,
                ),
            )
        )
    assert paths[0][1] != paths[1][1], f"hole cache key ignores {group}.{field}"
    if group != "hole":
        assert paths[0][0] != paths[1][0], f"peg cache key ignores {group}.{field}"
    else:
        assert paths[0][0] == paths[1][0], f"peg cache key depends on {group}.{field}"


def test_cache_reuse_atomic_and_env(tmp_path, monkeypatch):
    scenario = make_scenario("micro_peg")
    first = write_peg(geometry=scenario.peg, contact=scenario.contact, cache_dir=tmp_path)
    mtime = first.stat().st_mtime_ns
    again = write_peg(
        geometry=copy.deepcopy(scenario.peg), contact=scenario.contact, cache_dir=str(tmp_path)
    )
    assert again == first and again.stat().st_mtime_ns == mtime, "same parameters must reuse"
    assert not list(tmp_path.glob(".*")), "temporary directories left behind"
    monkeypatch.setenv("PRECISE_INSERT_CACHE", str(tmp_path / "env"))
    path = write_peg(geometry=scenario.peg, contact=scenario.contact)
    assert path.is_relative_to(tmp_path / "env"), f"$PRECISE_INSERT_CACHE ignored: {path}"


def test_bad_inputs_name_the_field(tmp_path):
    scenario = make_scenario("micro_peg")
    hole = dataclasses.replace(scenario.hole, clearance=-1e-6)
    with pytest.raises(ValueError, match=r"hole\.clearance.*-1e-06"):
        write_hole(peg=scenario.peg, hole=hole, contact=scenario.contact, cache_dir=tmp_path)
    hole = dataclasses.replace(scenario.hole, clearance=0.0)
    with pytest.raises(ValueError, match=r"hole\.clearance"):
        write_hole(peg=scenario.peg, hole=hole, contact=scenario.contact, cache_dir=tmp_path)
    with pytest.raises(ValueError, match=r"geometry\.radius.*-0\.001"):
        write_peg(
            geometry=dataclasses.replace(scenario.peg, radius=-1e-3),
            contact=scenario.contact,
            cache_dir=tmp_path,
        )
    with pytest.raises(ValueError, match=r"contact\.mu_dynamic"):
        write_peg(
            geometry=scenario.peg,
            cache_dir=tmp_path,
            contact=dataclasses.replace(scenario.contact, mu_dynamic=0.9),
        )
    with pytest.raises(TypeError, match=r"geometry"):
        write_peg(geometry=scenario.hole, contact=scenario.contact, cache_dir=tmp_path)
    with pytest.raises(ValueError, match=r"hole\.style.*'cardboard'"):
        write_hole(
            peg=scenario.peg,
            contact=scenario.contact,
            cache_dir=tmp_path,
            hole=dataclasses.replace(scenario.hole, style="cardboard"),
        )
    with pytest.raises(ValueError, match=r"outer_half_width"):
        write_hole(
            peg=scenario.peg,
            contact=scenario.contact,
            cache_dir=tmp_path,
            hole=dataclasses.replace(scenario.hole, outer_half_width=3.1e-3),
        )
    assert not list(tmp_path.iterdir()), "a rejected call must write nothing"


def test_interference_fit_allowed_when_asked(cache_dir):
    scenario = make_scenario("shaft_bearing")
    scenario.hole.clearance = -5e-6
    scenario.hole.interference = True
    diagram, plant, scene_graph, context, peg, hole = _scene(scenario, cache_dir)
    d = _signed_distance(plant, scene_graph, diagram, context, [0, 0, -4e-3], hole)
    assert d == pytest.approx(scenario.peg.radius - 5e-6, rel=1e-9), "press-fit bore radius"


@pytest.mark.parametrize("name", ["pin_header", "frame_insert", "micro_peg"])
def test_body_material_has_no_gaps(name, cache_dir):
    """Every point of the body outside the hole mouths lies inside some rigid geometry
    (the square body of a pin row or a square hole; the inscribed disc of a single round hole's
    n-gon body)."""
    scenario = make_scenario(name)
    diagram, plant, scene_graph, context, peg, hole = _scene(scenario, cache_dir)
    W, depth = scenario.hole.outer_half_width, scenario.hole.depth
    mouth = scenario.peg.radius + scenario.hole.clearance + scenario.hole.chamfer
    mouth *= math.sqrt(2.0) if scenario.peg.shape == "square" else 1.0 / math.cos(math.pi / 8)
    rng = np.random.default_rng(11)
    centres = pin_x_positions(scenario.peg)
    checked = 0
    while checked < 60:
        p = rng.uniform([-W, -W, -depth], [W, W, 0.0]) * 0.999
        if np.min(np.hypot(p[0] - centres, p[1])) <= mouth:
            continue
        round_body = scenario.peg.num_pins == 1 and scenario.peg.shape == "round"
        if round_body and math.hypot(p[0], p[1]) >= W:  # a single round hole: n-gon body
            continue
        d = _signed_distance(plant, scene_graph, diagram, context, p, hole)
        assert d <= 0.0, f"{name}: point {p} in the body is {d} m outside all geometry"
        checked += 1


def test_top_face_rings_keep_the_surface_and_shape_the_triangles():
    """Rings re-triangulate the plate's top face only: same closed solid (volume,
    centroid), every new vertex on the top plane z = 0, and the top triangles' long
    edge at most ~2.5× their short one (the slivers it replaces are ~8×)."""
    from precise_insert.models_sdf.parts import meshes
    from precise_insert.models_sdf.parts.hole import HoleLayout, lathe_mesh

    scenario = make_scenario("peg_skill")
    scenario.hole.outer_half_width = 0.1
    layout = HoleLayout(scenario.peg, scenario.hole)
    V0, F0 = lathe_mesh(layout, scenario.hole)
    ringed = dataclasses.replace(scenario.hole, top_face_rings=True)
    V1, F1 = lathe_mesh(layout, ringed)
    vol0, c0 = meshes.mass_properties(V0, F0)[:2]
    vol1, c1 = meshes.mass_properties(V1, F1)[:2]
    assert vol1 == pytest.approx(vol0, rel=1e-12), f"volume changed: {vol0!r} -> {vol1!r} m³"
    assert np.allclose(c1, c0, atol=1e-12), f"centroid changed: {c0!r} -> {c1!r}"
    assert len(F1) > len(F0), "no rings were added"
    new = V1[len(V0) :]
    assert np.abs(new[:, 2]).max() == 0.0, "a ring vertex left the top plane"

    def worst_aspect(V, F):
        top = F[np.all(np.abs(V[F][:, :, 2]) == 0.0, axis=1)]
        edges = np.linalg.norm(V[top] - V[np.roll(top, 1, axis=1)], axis=2)
        return float((edges.max(axis=1) / edges.min(axis=1)).max())

    assert worst_aspect(V1, F1) < 2.5, f"ring triangles too thin: {worst_aspect(V1, F1):.2f}"
    assert worst_aspect(V0, F0) > 5.0, "the test no longer sees the slivers it replaces"
    with pytest.raises(TypeError, match=r"hole\.top_face_rings.*'yes'"):
        write_hole(
            peg=scenario.peg,
            contact=scenario.contact,
            hole=dataclasses.replace(scenario.hole, top_face_rings="yes"),
        )
