"""Measure: a rigid hole as convex wall pieces (shipped) vs one rigid surface mesh.

Scene: the ``round_peg_20um`` peg (r = 5 mm, 20 µm radial clearance, 0.2 mm
chamfers, 64-sided hole) as a free body of 1 kg, released 50 µm above the top
face with a 120 µm lateral offset (on the chamfer), SAP at 1 ms, hydroelastic
contact, 0.3 s. Reports the wall time, the final tip position and tilt for both hole
models (the free peg tips over on the chamfer and wedges at ~10°, a physical
outcome that both models must reproduce alike).
Run: ``python -m precise_insert.models_sdf.tools.compare_hole_models``.
"""

import json
import math
import tempfile
import time
from pathlib import Path

from precise_insert.models_sdf import write_peg
from precise_insert.models_sdf.parts.hole import hole_sdf


def write_variant(peg, hole, contact, directory: Path, single_mesh: bool) -> Path:
    """Write one hole variant (SDF + meshes) into ``directory``; returns the SDF path."""
    text, files = hole_sdf(peg, hole, contact, single_mesh=single_mesh)
    directory.mkdir(parents=True)
    for name, content in {**files, "hole.sdf": text}.items():
        (directory / name).write_text(content)
    return directory / "hole.sdf"


def run(hole_path: Path, peg_path: Path) -> dict:
    """Simulate the scene once; wall time (s), real-time factor, final tip pose."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=1e-3, discrete_contact_approximation="sap", contact_model="hydroelastic"
        ),
        builder,
    )
    parser = Parser(plant)
    (peg_model,) = parser.AddModels(str(peg_path))
    (hole_model,) = parser.AddModels(str(hole_path))
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("hole_part", hole_model))
    plant.Finalize()
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    pc = plant.GetMyMutableContextFromRoot(context)
    body = plant.GetBodyByName("peg", peg_model)
    plant.SetFreeBodyPose(pc, body, RigidTransform([120e-6, 0.0, 50e-6]))
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(0.3)
    wall = time.perf_counter() - start
    X = plant.EvalBodyPoseInWorld(pc, body)
    tilt = math.acos(min(1.0, X.rotation().matrix()[2, 2]))
    return {
        "wall_s": round(wall, 3),
        "rtf": round(0.3 / wall, 3),
        "tip_xyz_um": (X.translation() * 1e6).round(2).tolist(),
        "tilt_rad": round(tilt, 5),
    }


def main() -> None:
    """Run both hole models side by side and print JSON."""
    from precise_insert.scenarios import make_scenario

    scenario = make_scenario("round_peg_20um")
    scenario.peg.mass = 1.0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        peg_path = write_peg(geometry=scenario.peg, contact=scenario.contact, cache_dir=tmp)
        pieces = write_variant(scenario.peg, scenario.hole, scenario.contact, tmp / "p", False)
        mesh = write_variant(scenario.peg, scenario.hole, scenario.contact, tmp / "m", True)
        result = {}
        for _ in range(3):  # alternate and keep each variant's fastest run (shared machine)
            for name, path in (("convex_pieces", pieces), ("single_mesh", mesh)):
                run_result = run(path, peg_path)
                if name not in result or run_result["wall_s"] < result[name]["wall_s"]:
                    result[name] = run_result
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
