"""Generated parts make hydroelastic contact in a SAP simulation (physical outcomes)."""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from precise_insert.models_sdf import write_hole, write_peg
from precise_insert.models_sdf.geometry import ContactProperties, HoleGeometry, PegGeometry

PEG = PegGeometry(shape="round", radius=1e-3, length=4e-3, chamfer=0.1e-3, mass=0.01)
HOLE = HoleGeometry(
    style="plate", clearance=20e-6, depth=3e-3, chamfer=0.1e-3, outer_half_width=6e-3, num_sides=16
)
CONTACT = ContactProperties(peg_resolution_hint=0.5e-3)


def _drop(p_WE, duration, cache_dir):
    builder = DiagramBuilder()
    config = MultibodyPlantConfig(
        time_step=1e-3, discrete_contact_approximation="sap", contact_model="hydroelastic"
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    parser = Parser(plant)
    (peg,) = parser.AddModels(str(write_peg(geometry=PEG, contact=CONTACT, cache_dir=cache_dir)))
    (hole,) = parser.AddModels(
        str(write_hole(peg=PEG, hole=HOLE, contact=CONTACT, cache_dir=cache_dir))
    )
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("hole_part", hole))
    plant.Finalize()
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    body = plant.GetBodyByName("peg", peg)
    plant.SetFreeBodyPose(plant_context, body, RigidTransform(np.asarray(p_WE, dtype=float)))
    simulator.AdvanceTo(duration)
    X_WE = plant.EvalBodyPoseInWorld(plant_context, body)
    results = plant.get_contact_results_output_port().Eval(plant_context)
    return X_WE, results


def test_peg_beside_the_hole_rests_on_the_top_face(cache_dir):
    X_WE, results = _drop([3.5e-3, 0.0, 0.1e-3], 0.15, cache_dir)
    z = X_WE.translation()[2]
    assert results.num_hydroelastic_contacts() > 0, "no hydroelastic contact reported"
    assert results.num_point_pair_contacts() == 0, "contact fell back to point pairs"
    assert -5e-6 < z < 1e-6, f"peg tip at z = {z} m: it should rest on the top face (z≈0)"
    fz = sum(
        results.hydroelastic_contact_info(i).F_Ac_W().translational()[2]
        for i in range(results.num_hydroelastic_contacts())
    )
    assert abs(abs(fz) - PEG.mass * 9.81) < 0.05 * PEG.mass * 9.81, (
        f"contact force {fz} N does not carry the peg's weight {PEG.mass * 9.81} N"
    )


def test_aligned_peg_falls_into_the_hole(cache_dir):
    X_WE, results = _drop([0.0, 0.0, 0.1e-3], 0.03, cache_dir)
    z = X_WE.translation()[2]
    assert z < -2e-3, (
        f"aligned peg tip at z = {z} m: it should fall freely into the 20 µm-clearance hole"
    )
    np.testing.assert_allclose(
        X_WE.translation()[:2],
        0.0,
        atol=1e-9,
        err_msg="aligned peg drifted sideways without touching a wall",
    )
