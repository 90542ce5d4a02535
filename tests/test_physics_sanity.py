"""Physical sanity battery: outcomes a real rigid peg and hole would show.

Small, fast scenes derived from ``round_peg_20um`` (5 mm radius, 20 µm radial
clearance, 0.2 mm chamfers) with a shorter peg and hole and a coarser peg
mesh, started from exact poses. Each case checks a physical outcome (inserted
or not, final depth, travel, force), with geometry measured against the true
parts by :mod:`precise_insert.fidelity`.
"""

import math

import numpy as np
import pytest

from precise_insert.benchmarks.sim import ProbeConfig, run_trial
from precise_insert.fidelity import max_penetration
from precise_insert.scenarios import InitialPoseError, apply_overrides, make_scenario
from precise_insert.strategies import StageStrategyGains

CLEARANCE = 20e-6
# These checks time the physics, not the approach: the strategy's slow
# first-touch band is switched off (contact_speed = max_speed).
BRISK = StageStrategyGains(contact_speed=StageStrategyGains().max_speed)
VERTICAL_PUSH = StageStrategyGains(
    lateral_gain=0.0, tilt_gain=0.0, contact_speed=BRISK.contact_speed
)  # no admittance
NO_PROBE = ProbeConfig(travel_factor=0.0, settle_time=0.02, ramp_time=0.0, hold_time=0.0)


def _scene(*sets: str):
    base = [
        "peg.length=5e-3",
        "hole.depth=3e-3",
        "insertion_depth=1.5e-3",
        "contact.peg_resolution_hint=1e-3",
    ]
    return apply_overrides(make_scenario("round_peg_20um"), [*base, *sets])


def _start(x=0.0, tilt_y=0.0):
    return InitialPoseError(p_xy=(x, 0.0), tilt_xy=(0.0, tilt_y), yaw=0.0)


def _final_depth(trial) -> float:
    return float(-trial.X_HE[-1, 2, 3])


def _descent_speed(trial, window: float = 0.1) -> float:
    """Mean descent speed of the tip over the last ``window`` s, m/s."""
    recent = trial.t >= trial.t[-1] - window
    z, t = trial.X_HE[recent, 2, 3], trial.t[recent]
    return float((z[0] - z[-1]) / (t[-1] - t[0]))


def test_sharp_peg_offset_beyond_clearance_stays_on_rim():
    scenario = _scene("peg.chamfer=0", "hole.chamfer=0")
    trial = run_trial(
        scenario,
        initial_pose_error=_start(x=CLEARANCE + 100e-6),
        gains=VERTICAL_PUSH,
        probe=NO_PROBE,
        duration=0.3,
    )
    depth = _final_depth(trial)
    pen = max_penetration(trial.X_HE, scenario.peg, scenario.hole).max_penetration_m
    assert not trial.inserted, "a sharp peg 100 µm beyond the clearance slid into the hole"
    assert depth < 30e-6, f"peg sank {depth * 1e6:.1f} µm below the rim (softness, not physics)"
    assert pen < 30e-6, f"peg penetrates the rim by {pen * 1e6:.1f} µm"
    push = np.abs(trial.F_E_W[-20:, 5]).mean()
    assert push == pytest.approx(VERTICAL_PUSH.push_force, rel=0.2), (
        f"the rim should carry the 1 N push at the end, carries {push:.3f} N"
    )


def test_chamfered_peg_within_chamfer_inserts():
    # 150 µm offset: inside the 0.2 mm + 0.2 mm chamfers; the admittance lets them guide.
    scenario = _scene()
    trial = run_trial(
        scenario, initial_pose_error=_start(x=150e-6), probe=NO_PROBE, duration=1.0, gains=BRISK
    )
    assert trial.inserted, (
        f"chamfered peg 150 µm off the axis did not insert (depth {_final_depth(trial) * 1e3:.3f}"
        f" mm, {trial.termination})"
    )


def test_aligned_peg_with_clearance_inserts_under_vertical_push():
    scenario = _scene()
    trial = run_trial(
        scenario, initial_pose_error=_start(), gains=VERTICAL_PUSH, probe=NO_PROBE, duration=0.6
    )
    assert trial.inserted, f"aligned peg did not insert: depth {_final_depth(trial)} m"
    pen = max_penetration(trial.X_HE, scenario.peg, scenario.hole).max_penetration_m
    assert pen < 0.25 * CLEARANCE, f"an aligned insertion penetrated {pen * 1e6:.2f} µm"


def test_peg_tilted_beyond_jamming_angle_jams():
    # A rigidly held peg tilted by θ fits into a hole of diametral clearance
    # 2c only to depth l ≈ 2c/tan θ (two-point contact); beyond it the wall's
    # normal forces and friction (μ = 0.3) take the 1 N push. θ = 3° gives
    # l ≈ 0.76 mm, half the 1.5 mm insertion depth. (The compliant stage and
    # peg let a jammed peg creep on slowly; the bounds leave room for that.)
    theta = math.radians(3.0)
    scenario = _scene()
    trial = run_trial(
        scenario,
        initial_pose_error=_start(tilt_y=theta),
        gains=VERTICAL_PUSH,
        probe=NO_PROBE,
        duration=0.6,
    )
    l_jam = 2 * CLEARANCE / math.tan(theta)
    depth = _final_depth(trial)
    assert not trial.inserted, f"peg tilted 3° inserted to {depth * 1e3:.3f} mm"
    assert 0.3e-3 < depth < l_jam + 0.35e-3, (
        f"peg tilted 3° stopped at {depth * 1e3:.3f} mm; two-point contact at {l_jam * 1e3:.2f} mm"
    )
    speed = _descent_speed(trial)
    assert speed < 0.25 * VERTICAL_PUSH.max_speed, (
        f"jammed peg still descends at {speed * 1e3:.2f} mm/s (free descent "
        f"{VERTICAL_PUSH.max_speed * 1e3:.1f} mm/s)"
    )


def test_lateral_travel_bounded_by_clearance():
    scenario = _scene()
    trial = run_trial(
        scenario,
        initial_pose_error=_start(),
        probe=ProbeConfig(settle_time=0.02),
        duration=0.6,
        gains=BRISK,
    )
    assert trial.probe_index is not None, f"no probe phase ({trial.termination})"
    x = trial.X_HE[trial.probe_index :, 0, 3]
    pen = max_penetration(trial.X_HE, scenario.peg, scenario.hole).max_penetration_m
    assert x.max() > 0.8 * CLEARANCE, f"probe moved only {x.max() * 1e6:.1f} µm toward the wall"
    assert x.max() <= CLEARANCE + pen + 3e-6, (
        f"travel {x.max() * 1e6:.1f} µm exceeds clearance 20 µm + penetration {pen * 1e6:.1f} µm"
    )
    assert x.max() < 2 * CLEARANCE, f"travel {x.max() * 1e6:.1f} µm: the wall barely stops it"


def test_oversize_peg_rejected_without_flag_and_jams_with_it():
    with pytest.raises(ValueError, match="hole.clearance"):
        _scene("hole.clearance=-10e-6")
    scenario = _scene("hole.interference=true", "hole.clearance=-10e-6")
    trial = run_trial(
        scenario, initial_pose_error=_start(), gains=VERTICAL_PUSH, probe=NO_PROBE, duration=0.4
    )
    depth = _final_depth(trial)
    assert not trial.inserted, f"a 10 µm oversize peg inserted freely ({depth * 1e3:.3f} mm)"
    # It stops where the chamfers bring the full peg radius to the (narrower)
    # bore: at 0.4 mm, plus what the compliant peg's squeeze lets it go on
    # (≈0.1 mm measured at 5e8 Pa and a 1 N push).
    mouth = scenario.hole.chamfer + scenario.peg.chamfer
    assert mouth - 50e-6 < depth < mouth + 0.25e-3, (
        f"oversize peg stopped at {depth * 1e3:.3f} mm; the chamfers meet the bore at "
        f"{mouth * 1e3:.2f} mm"
    )
    speed = _descent_speed(trial)
    assert speed < 0.25 * VERTICAL_PUSH.max_speed, (
        f"oversize peg still descends at {speed * 1e3:.2f} mm/s: not jammed"
    )


def test_peg_resting_on_plate_feels_its_weight():
    """A free peg dropped on the plate off the hole: F_E_W_true carries m·g within 2%."""
    from pydrake.math import RigidTransform
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from precise_insert import models_sdf
    from precise_insert.station import ContactWrenchOnPart

    scenario = _scene("hole.outer_half_width=20e-3")
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(
        MultibodyPlantConfig(
            time_step=1e-3,
            discrete_contact_approximation="sap",
            contact_model="hydroelastic_with_fallback",
            contact_surface_representation="polygon",
        ),
        builder,
    )
    parser = Parser(plant)
    (peg,) = parser.AddModels(
        file_name=str(models_sdf.write_peg(geometry=scenario.peg, contact=scenario.contact))
    )
    (hole,) = parser.AddModels(
        file_name=str(
            models_sdf.write_hole(peg=scenario.peg, hole=scenario.hole, contact=scenario.contact)
        )
    )
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("hole_part", hole))
    plant.Finalize()
    body = plant.GetBodyByName("peg", peg)
    truth = builder.AddSystem(ContactWrenchOnPart(plant, body.index()))
    builder.Connect(plant.get_contact_results_output_port(), truth.GetInputPort("contact_results"))
    builder.Connect(plant.get_body_poses_output_port(), truth.GetInputPort("body_poses"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    # wholly on the plate: axis 12 mm from the hole axis, tip 5 µm above the top face
    plant.SetFreeBodyPose(context, body, RigidTransform([12e-3, 0.0, 5e-6]))
    simulator.AdvanceTo(0.15)
    F = truth.get_output_port().Eval(truth.GetMyContextFromRoot(simulator.get_context()))
    weight = scenario.peg.mass * -plant.gravity_field().gravity_vector()[2]
    assert F[5] == pytest.approx(weight, rel=0.02), (
        f"resting peg: contact force {F[5]:.6f} N, weight m·g = {weight:.6f} N"
    )
    assert np.linalg.norm(F[3:5]) < 0.02 * weight, f"lateral force {F[3:5]} on a resting peg"


def test_mujoco_peer_starts_where_drake_starts_and_weighs_the_peg():
    """The peer's scene: same start pose X_HE as the Drake station, sensor reads m·g."""
    pytest.importorskip("mujoco")
    from pydrake.systems.framework import DiagramBuilder

    from precise_insert.benchmarks import mujoco_peer
    from precise_insert.station import add_insertion_station

    scenario = make_scenario("round_peg_20um", seed=3)
    h = add_insertion_station(builder=DiagramBuilder(), scenario=scenario)
    context = h.plant.CreateDefaultContext()
    X_HE_drake = (
        h.X_WH.inverse() @ h.plant.CalcRelativeTransform(context, h.plant.world_frame(), h.frame_E)
    ).GetAsMatrix4()
    model, data, _ = mujoco_peer.make_model(scenario, setting="default")
    X_HE_mujoco = mujoco_peer._X_HE(data, model.body("peg").id)
    np.testing.assert_allclose(
        X_HE_mujoco,
        X_HE_drake,
        atol=1e-9,
        err_msg="MuJoCo peer starts at another pose than the station",
    )
    wrench = mujoco_peer._sensor_wrench(model, data)
    weight = scenario.peg.mass * 9.81
    assert wrench[5] == pytest.approx(-weight, rel=0.01), (
        f"hanging peg: sensor f_z {wrench[5]:.5f} N, expected −m·g = {-weight:.5f} N"
    )


# ---------------------------------------------------------------- benchmark plumbing


def test_benchmark_insertion_phase_is_the_demo_run():
    """The benchmark's insertion phase simulates the demo's diagram: same X_HE as run_insertion."""
    from precise_insert.strategies import run_insertion

    scenario = _scene()
    start = _start(x=30e-6)
    trial = run_trial(scenario, initial_pose_error=start, probe=NO_PROBE, duration=0.05)
    demo = run_insertion(scenario, initial_pose_error=start, duration=0.05)
    n = min(len(trial.t), len(demo.t))
    assert n > 0.8 * 0.05 / scenario.time_step, f"only {n} common samples"
    np.testing.assert_array_equal(trial.t[:n], demo.t[:n], err_msg="sample times differ")
    np.testing.assert_array_equal(
        trial.X_HE[:n], demo.X_HE[:n], err_msg="benchmark and demo trajectories differ"
    )
    assert trial.termination == "time_limit", trial.termination


def test_stage_probe_handoff_continues_the_state_exactly():
    """Probe phase with zero travel == the insertion diagram run on (no jump at the switch)."""
    from precise_insert.benchmarks import sim

    scenario = _scene()
    probe = ProbeConfig(travel_factor=0.0, settle_time=0.01, ramp_time=0.0, hold_time=0.02)
    first = sim._insertion_phase(
        scenario,
        seed=None,
        initial_pose_error=_start(),
        gains=VERTICAL_PUSH,
        duration=0.6,
        settle_time=probe.settle_time,
        force_limit=30.0,
    )
    assert first.reason == "settled", first.reason
    root = first.simulator.get_context()
    t_switch = root.get_time()
    strategy_command = first.strategy.get_output_port()
    q_switch = strategy_command.Eval(first.strategy.GetMyContextFromRoot(root)).copy()
    second = sim._probe_phase(scenario, first, probe)
    first.simulator.clear_monitor()  # it would stop the run again
    first.simulator.AdvanceTo(t_switch + probe.hold_time)  # the strategy stays in the loop
    drift = strategy_command.Eval(first.strategy.GetMyContextFromRoot(root)) - q_switch
    t1, X1, _ = first.logs(since=t_switch)
    t2, X2, _ = second.logs(since=t_switch)
    samples = round(probe.hold_time / scenario.time_step) - 1  # one log sample per plant step
    assert len(t2) >= samples and np.array_equal(t1, t2), f"sample times differ: {t1} vs {t2}"
    gap = np.abs(X1[:, :3, 3] - X2[:, :3, 3]).max(axis=1)
    assert gap[0] < 1e-12, f"the probe phase starts {gap[0]:.3e} m away from the insertion"
    # Afterwards the only difference is the strategy's command creeping on
    # (push 0, residual f_z), which the frozen probe command does not follow.
    assert gap.max() <= np.abs(drift).max() + 1e-12, (
        f"probe phase departs by {gap.max():.3e} m; commands differ by {np.abs(drift).max():.3e} m"
    )


def test_arm_probe_travel_bounded_by_clearance():
    """frame_insert: the arm's lateral probe meets the frame's wall at the clearance."""
    scenario = apply_overrides(make_scenario("frame_insert"), ["insertion_depth=5e-3"])
    clearance = scenario.hole.clearance
    # 1.5 × clearance: the target ends 0.75 mm past the wall (≈0.45 N at 600 N/m)
    probe = ProbeConfig(travel_factor=1.5)
    trial = run_trial(scenario, initial_pose_error=_start(), probe=probe, gains=BRISK)
    assert trial.termination == "probed", f"no probe phase ({trial.termination})"
    x = trial.X_HE[trial.probe_index :, 0, 3]
    pen = max_penetration(trial.X_HE, scenario.peg, scenario.hole).max_penetration_m
    assert x.max() > 0.9 * clearance, f"arm probe reached only {x.max() * 1e3:.3f} mm"
    assert x.max() <= clearance + pen + 20e-6, (
        f"arm probe travel {x.max() * 1e3:.4f} mm exceeds clearance {clearance * 1e3} mm"
        f" + penetration {pen * 1e6:.1f} µm"
    )
    assert pen < 0.25 * clearance, f"arm probe penetrates {pen * 1e6:.1f} µm"


@pytest.mark.parametrize(
    "field, value",
    [("travel_factor", -1.0), ("settle_time", float("nan")), ("max_speed", 0.0)],
)
def test_probe_config_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=f"probe.{field}"):
        ProbeConfig(**{field: value}).validate()


def test_probe_ramp_is_speed_limited():
    probe = ProbeConfig()
    assert probe.ramp_duration(20e-6) == pytest.approx(0.05), "a 60 µm step ramps in 50 ms"
    assert probe.ramp_duration(1.5e-3) == pytest.approx(4.5e-3 / 4e-3), (
        "a 4.5 mm step must ramp at 4 mm/s"
    )


# ---------------------------------------------------------------- MuJoCo peer: same law


def test_mujoco_strategy_step_equals_drake_strategy_update():
    """One update of the peer's law == one update of StageForceGuidedInsertion."""
    pytest.importorskip("mujoco")
    from pydrake.math import RigidTransform

    from precise_insert.benchmarks import mujoco_peer
    from precise_insert.strategies import StageForceGuidedInsertion

    gains = StageStrategyGains(lateral_gain=3e-3, tilt_gain=7.0)
    p_SE = np.array([0.0, 0.0, -10e-3])
    system = StageForceGuidedInsertion(
        q0=np.zeros(6),
        X_WH=RigidTransform(),
        X_SE=RigidTransform(p_SE),
        insertion_depth=3e-3,
        period=1e-3,
        gains=gains,
    )
    context = system.CreateDefaultContext()
    rng = np.random.default_rng(7)
    for depth in (1e-3, 4e-3):
        q = rng.normal(scale=1e-3, size=6)
        tare, wrench = rng.normal(size=6), rng.normal(size=6)
        context.SetDiscreteState(0, np.concatenate([q, tare, [1.0]]))
        system.get_input_port(0).FixValue(context, wrench)
        system.get_input_port(1).FixValue(context, RigidTransform([0.0, 0.0, -depth]))
        drake = system.EvalUniquePeriodicDiscreteUpdate(context).get_vector(0).value()[:6]
        peer = mujoco_peer.strategy_step(
            q, tare, wrench, depth, p_SE=p_SE, insertion_depth=3e-3, gains=gains, period=1e-3
        )
        np.testing.assert_allclose(
            peer, drake, rtol=0, atol=1e-15, err_msg=f"law differs at depth {depth}"
        )


def test_mujoco_and_drake_follow_the_same_free_space_commands():
    """Same start, same gains: the same q_cmd after N steps before any contact."""
    pytest.importorskip("mujoco")
    from pydrake.systems.analysis import Simulator

    from precise_insert.benchmarks import mujoco_peer
    from precise_insert.strategies import build_demo_diagram

    # the peer runs at its own 1 ms step (bench sim --peer mujoco does the same)
    h = 1e-3
    scenario, steps = (
        apply_overrides(make_scenario("round_peg_20um"), [f"time_step={h}", f"control_period={h}"]),
        30,
    )
    start = InitialPoseError()
    diagram, handles, strategy, loggers = build_demo_diagram(
        scenario, initial_pose_error=start, log=True
    )
    simulator = Simulator(diagram)
    simulator.AdvanceTo(steps * h)
    root = simulator.get_context()
    q_drake = strategy.GetMyContextFromRoot(root).get_discrete_state(0).value()[:6]
    F = loggers["F_E_W_true"].FindLog(root).data()
    assert np.abs(F).max() == 0.0, "the Drake peg touched the hole: not free space"

    log: list = []
    trial = mujoco_peer.run_trial(
        scenario, initial_pose_error=start, duration=(steps + 5) * h, command_log=log
    )
    assert np.abs(trial.F_E_W).max() == 0.0, "the MuJoCo peg touched the hole"
    d_drake, d_mujoco = q_drake - handles.q0, log[steps] - log[0]
    # free descent: axial_gain · push_force · h per step (5 µm), lateral/tilt ≈ 0
    assert d_drake[2] == pytest.approx(-steps * 5e-6, rel=0.02), d_drake
    # The engines' sensors differ only in the inertial transient of the
    # accelerating peg (measured 0.18 µm of 150 µm); a 1 % change of any
    # gain in the law would move z by 1.5 µm.
    np.testing.assert_allclose(
        d_mujoco,
        d_drake,
        rtol=0,
        atol=5e-7,
        err_msg="MuJoCo and Drake command different free-space trajectories",
    )
