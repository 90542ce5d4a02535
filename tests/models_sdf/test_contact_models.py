"""Alternative peg/hole contact models: one convex compliant piece, and point contact."""

import math

import numpy as np
import pytest
from pydrake.geometry import Role
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from precise_insert.models_sdf import facet_error, write_hole, write_peg
from precise_insert.models_sdf.geometry import ContactProperties, HoleGeometry, PegGeometry
from precise_insert.models_sdf.parts.peg import frustum_sides

PEG = PegGeometry(shape="round", radius=1e-3, length=4e-3, chamfer=0.1e-3, mass=0.01)
HOLE = HoleGeometry(
    style="plate", clearance=20e-6, depth=3e-3, chamfer=0.1e-3, outer_half_width=6e-3, num_sides=16
)
CONTACT = ContactProperties(peg_resolution_hint=0.5e-3)


def _plant(peg_path, hole_path, contact_model="hydroelastic_with_fallback"):
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=1e-3, discrete_contact_approximation="sap", contact_model=contact_model
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    parser = Parser(plant)
    (peg,) = parser.AddModels(str(peg_path))
    (hole,) = parser.AddModels(str(hole_path))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("hole_part", hole))
    plant.Finalize()
    return builder.Build(), plant, scene_graph, peg, hole


def _collision_ids(plant, model):
    ids = []
    for body_index in plant.GetBodyIndices(model):
        ids += plant.GetCollisionGeometriesForBody(plant.get_body(body_index))
    return ids


def test_convex_peg_is_one_compliant_piece_with_the_true_radius(tmp_path):
    path = write_peg(geometry=PEG, contact=CONTACT, cache_dir=tmp_path, model="convex")
    hole = write_hole(peg=PEG, hole=HOLE, contact=CONTACT, cache_dir=tmp_path)
    diagram, plant, scene_graph, peg, _ = _plant(path, hole)
    inspector = scene_graph.model_inspector()
    ids = _collision_ids(plant, peg)
    assert [inspector.GetName(g) for g in ids] == ["peg::pin0_shaft"], "expected one piece"
    props = inspector.GetProximityProperties(ids[0])
    assert props.GetProperty("hydroelastic", "hydroelastic_modulus") == (
        CONTACT.peg_hydroelastic_modulus
    )
    mesh = inspector.maybe_get_hydroelastic_mesh(ids[0])
    n = frustum_sides(PEG, CONTACT)
    # Drake's compliant convex: one centroid vertex + the hull's 3n vertices.
    assert mesh.num_vertices() == 3 * n + 1, f"{mesh.num_vertices()} vertices for n = {n}"
    context = diagram.CreateDefaultContext()
    plant.SetFreeBodyPose(
        plant.GetMyMutableContextFromRoot(context),
        plant.GetBodyByName("peg", peg),
        RigidTransform([0.0, 0.0, 1.0]),
    )
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(context))
    z_mid = 1.0 + 0.5 * PEG.length
    for angle, expected in ((0.0, PEG.radius), (math.pi / n, PEG.radius * math.cos(math.pi / n))):
        p = 3.0 * PEG.radius * np.array([math.cos(angle), math.sin(angle), 0.0])
        d = min(
            r.distance
            for r in query.ComputeSignedDistanceToPoint(p + [0.0, 0.0, z_mid])
            if r.id_G == ids[0]
        )
        assert 3.0 * PEG.radius - d == pytest.approx(expected, rel=1e-9), (
            f"peg surface at angle {angle} rad lies {3 * PEG.radius - d} m from the axis, "
            f"expected {expected} m"
        )
    assert PEG.radius * (1 - math.cos(math.pi / n)) == pytest.approx(
        facet_error(PEG.radius, CONTACT.peg_resolution_hint)
    )


def test_point_model_has_no_hydroelastic_role(tmp_path):
    peg_path = write_peg(geometry=PEG, contact=CONTACT, cache_dir=tmp_path, model="point")
    hole_path = write_hole(peg=PEG, hole=HOLE, contact=CONTACT, cache_dir=tmp_path, model="point")
    diagram, plant, scene_graph, peg, hole = _plant(peg_path, hole_path)
    inspector = scene_graph.model_inspector()
    for model in (peg, hole):
        for gid in _collision_ids(plant, model):
            props = inspector.GetProximityProperties(gid)
            name = inspector.GetName(gid)
            assert not props.HasProperty("hydroelastic", "compliance_type"), f"{name}: hydro"
            assert props.GetProperty("material", "point_contact_stiffness") == 1e8, name
    assert len(_collision_ids(plant, hole)) == HOLE.num_sides + 4, "hole is not convex pieces"
    assert inspector.NumGeometriesWithRole(Role.kProximity) == len(_collision_ids(plant, peg)) + (
        HOLE.num_sides + 4
    )


def test_aligned_point_peg_falls_into_the_hole(tmp_path):
    peg_path = write_peg(geometry=PEG, contact=CONTACT, cache_dir=tmp_path, model="point")
    hole_path = write_hole(peg=PEG, hole=HOLE, contact=CONTACT, cache_dir=tmp_path, model="point")
    diagram, plant, _, peg, _ = _plant(peg_path, hole_path)
    simulator = Simulator(diagram)
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    body = plant.GetBodyByName("peg", peg)
    plant.SetFreeBodyPose(plant_context, body, RigidTransform([0.0, 0.0, 0.05e-3]))
    simulator.AdvanceTo(0.03)
    z = plant.EvalBodyPoseInWorld(plant_context, body).translation()[2]
    assert z < -2e-3, f"aligned point-contact peg stopped at z = {z} m"


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"model": "vtk"}, "model"),
        ({"model": 3}, "model"),
        ({"model": "point", "point_stiffness": 0.0}, "point_stiffness"),
        ({"model": "point", "point_stiffness": "1e8"}, "point_stiffness"),
    ],
)
def test_bad_model_arguments_name_the_field(tmp_path, kwargs, field):
    with pytest.raises((ValueError, TypeError), match=field):
        write_peg(geometry=PEG, contact=CONTACT, cache_dir=tmp_path, **kwargs)
    hole_kwargs = dict(kwargs)
    if hole_kwargs.get("model") == "point":
        with pytest.raises((ValueError, TypeError), match=field):
            write_hole(peg=PEG, hole=HOLE, contact=CONTACT, cache_dir=tmp_path, **hole_kwargs)


def test_models_get_their_own_cache_entries(tmp_path):
    paths = {
        model: write_peg(geometry=PEG, contact=CONTACT, cache_dir=tmp_path, model=model)
        for model in ("primitive", "convex", "point")
    }
    assert len({p.parent for p in paths.values()}) == 3, f"cache keys collide: {paths}"
    assert write_peg(geometry=PEG, contact=CONTACT, cache_dir=tmp_path) == paths["primitive"]
