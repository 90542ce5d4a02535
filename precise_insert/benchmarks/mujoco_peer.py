"""MuJoCo peer of the simulation benchmark: the same stage scene, strategy and probe.

The scene is built from an MJCF string written here:

- the 6-axis stage with the masses, inertias, joint damping and reflected
  rotor inertia (``armature`` = rotor inertia · gear ratio²) read from the
  shipped ``micro_stage.sdf``; its rotary axes pass through the sensor frame
  S, as in the SDF; position actuators with the scenario's PD gains
  (``kp``, ``kv``, force range = the SDF effort limits) and the same static
  gravity feed-forward on z that the Drake station applies;
- the peg: a cylinder plus a convex frustum for its tip chamfer (the same
  sides as the Drake peg's chamfer mesh), mass and inertia from
  :func:`precise_insert.models_sdf.parts.peg.peg_mass_properties`;
- the hole: a ring of ``hole.num_sides`` boxes whose inner faces form the
  polygon of inscribed radius R = peg radius + clearance, a second ring set
  back by the entry chamfer above it, and a ring of boxes tilted 45° whose
  inner faces are the chamfer.

The strategy is the integral-force law of
:class:`precise_insert.strategies.StageForceGuidedInsertion` with the same
:class:`precise_insert.strategies.StageStrategyGains` object (imported, never
copied), and the probe is the Drake benchmark's stage probe
(:class:`precise_insert.benchmarks.sim.ProbeConfig`, same travel and ramp),
re-stated step by step (:func:`strategy_step`, :func:`probe_command`) for a
plain MuJoCo loop; tests check one update against the Drake system and the
free-space command trajectory against the Drake diagram. The controller sees
the sensor of the previous step and its command acts on the next one, as
with Drake's simultaneous discrete updates. The integrator is
``implicitfast`` in every setting so that the actuators' damping is implicit,
like Drake's PD actuators.

Settings: ``default`` (MuJoCo's contact defaults) and ``stiff`` (elliptic
cones, impratio 10, 10 noslip iterations, solref 0.002 s).
"""

import math
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from precise_insert.benchmarks.sim import ProbeConfig, Trial, measure
from precise_insert.scenarios import InitialPoseError, Scenario, sample_initial_pose_error
from precise_insert.strategies import StageStrategyGains, cross3, stage_strategy_step

SETTINGS = {
    "default": {"option": "", "solref": None},
    "stiff": {
        "option": 'cone="elliptic" impratio="10" noslip_iterations="10"',
        "solref": "0.002 1",
    },
}
STAGE_JOINTS = ("stage_x", "stage_y", "stage_z", "stage_rx", "stage_ry", "stage_rz")
WALL_THICKNESS = 2e-3  # m, radial thickness of the hole's box ring


# ---------------------------------------------------------------- stage data


@dataclass(frozen=True)
class StageJoint:
    """One stage joint and the link it moves (from micro_stage.sdf; SI units)."""

    name: str
    kind: str  # "slide" or "hinge"
    axis: tuple[float, float, float]
    mass: float
    inertia: tuple[float, float, float]
    damping: float
    armature: float
    effort: float


def stage_joints() -> list[StageJoint]:
    """Read the stage's joints and links from the shipped SDF."""
    from precise_insert.models_sdf import PACKAGE_DIR

    root = ET.parse(PACKAGE_DIR / "robots" / "micro_stage.sdf").getroot()
    model = root.find("model")
    links = {link.get("name"): link for link in model.findall("link")}
    ns = "{http://drake.mit.edu}"
    joints = []
    for name in STAGE_JOINTS:
        joint = model.find(f"joint[@name='{name}']")
        link = links[joint.find("child").text]
        inertia = link.find("inertial/inertia")
        rotor = float(joint.find(f"{ns}rotor_inertia").text)
        gear = float(joint.find(f"{ns}gear_ratio").text)
        axis = joint.find("axis")
        joints.append(
            StageJoint(
                name=name,
                kind="slide" if joint.get("type") == "prismatic" else "hinge",
                axis=tuple(float(v) for v in axis.find("xyz").text.split()),
                mass=float(link.find("inertial/mass").text),
                inertia=tuple(float(inertia.find(k).text) for k in ("ixx", "iyy", "izz")),
                damping=float(axis.find("dynamics/damping").text),
                armature=rotor * gear * gear,
                effort=float(axis.find("limit/effort").text),
            )
        )
    return joints


# ---------------------------------------------------------------- MJCF


def _v(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in values)


def _box(name: str, size, pos, angle: float, tilt: float = 0.0) -> str:
    """A box with half sizes ``size``, rotated by ``angle`` about z then ``tilt`` about its y."""
    # quaternion of Rz(angle)·Ry(tilt)
    qz = np.array([math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)])
    qy = np.array([math.cos(tilt / 2), 0.0, math.sin(tilt / 2), 0.0])
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qy
    quat = (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )
    return (
        f'<geom name="{name}" type="box" size="{_v(size)}" pos="{_v(pos)}" '
        f'quat="{_v(quat)}" class="part"/>'
    )


def hole_geoms(scenario: Scenario) -> list[str]:
    """Boxes of the hole part (frame H = world, top face at z = 0), MJCF text."""
    peg, hole = scenario.peg, scenario.hole
    if peg.shape != "round" or peg.num_pins != 1:
        raise ValueError(
            f"the MuJoCo peer builds single round pegs, got {peg.shape!r} × {peg.num_pins}"
        )
    n, R, c, D, T = (
        hole.num_sides,
        peg.radius + hole.clearance,
        hole.chamfer,
        hole.depth,
        WALL_THICKNESS,
    )
    geoms = []
    for k in range(n):
        a = 2.0 * math.pi * k / n
        u = np.array([math.cos(a), math.sin(a), 0.0])
        w = (R + T + c) * math.tan(math.pi / n) * 1.02  # covers the polygon edge
        depth_main = D - c
        geoms.append(
            _box(
                f"wall{k}",
                (0.5 * T, w, 0.5 * depth_main),
                u * (R + 0.5 * T) + [0, 0, -c - 0.5 * depth_main],
                a,
            )
        )
        if c > 0:
            geoms.append(
                _box(f"top{k}", (0.5 * T, w, 0.5 * c), u * (R + c + 0.5 * T) + [0, 0, -0.5 * c], a)
            )
            t_c = 0.5 * c  # thickness of the chamfer box, into the material
            centre = u * (R + 0.5 * c) + [0, 0, -0.5 * c]
            normal = (u + [0, 0, -1.0]) / math.sqrt(2.0)  # into the material
            geoms.append(
                _box(
                    f"chamfer{k}",
                    (0.5 * t_c, w, 0.5 * math.sqrt(2.0) * c),
                    centre + normal * 0.5 * t_c,
                    a,
                    tilt=math.pi / 4,
                )
            )
    return geoms


def peg_body(scenario: Scenario) -> str:
    """The peg body (frame E at the tip centre), its geoms and the sensor site S."""
    from precise_insert.models_sdf.parts import meshes
    from precise_insert.models_sdf.parts.peg import frustum_sides, peg_mass_properties

    peg = scenario.peg
    mass, com, I = peg_mass_properties(peg, scenario.contact)
    r, c, L = peg.radius, peg.chamfer, peg.length
    parts = [
        f'<inertial pos="{_v(com)}" mass="{mass:.17g}" '
        f'fullinertia="{_v([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>',
        f'<geom name="peg_shaft" type="cylinder" size="{r:.17g} {0.5 * (L - c):.17g}" '
        f'pos="0 0 {c + 0.5 * (L - c):.17g}" class="part"/>',
        f'<site name="S" pos="0 0 {L:.17g}"/>',
    ]
    if c > 0:
        parts.append('<geom name="peg_chamfer" type="mesh" mesh="chamfer" class="part"/>')
    return f'<body name="peg" pos="0 0 {-L:.17g}">' + "".join(parts) + "</body>", (
        meshes.frustum(r - c, r, 0.0, c, frustum_sides(peg, scenario.contact))[0] if c > 0 else None
    )


def mjcf(scenario: Scenario, setting: str) -> str:
    """The MJCF text of the scene for one contact ``setting``."""
    if setting not in SETTINGS:
        raise ValueError(f"setting must be one of {list(SETTINGS)}, got {setting!r}")
    config, robot, contact = SETTINGS[setting], scenario.robot, scenario.contact
    peg_xml, chamfer_vertices = peg_body(scenario)
    body = peg_xml
    actuators = []
    for j in reversed(stage_joints()):
        kp, kd = (
            (robot.stage_kp_linear, robot.stage_kd_linear)
            if j.kind == "slide"
            else (robot.stage_kp_angular, robot.stage_kd_angular)
        )
        body = (
            f'<body name="{j.name}_link"><inertial pos="0 0 0" mass="{j.mass:.17g}" '
            f'diaginertia="{_v(j.inertia)}"/><joint name="{j.name}" type="{j.kind}" '
            f'axis="{_v(j.axis)}" damping="{j.damping:.17g}" armature="{j.armature:.17g}" '
            f'limited="false"/>{body}</body>'
        )
        actuators.insert(
            0,
            f'<position name="{j.name}" joint="{j.name}" kp="{kp:.17g}" '
            f'kv="{kd:.17g}" forcelimited="true" '
            f'forcerange="{-j.effort:.17g} {j.effort:.17g}"/>',
        )
    solref = f'solref="{config["solref"]}"' if config["solref"] else ""
    mesh = (
        f'<asset><mesh name="chamfer" vertex="{_v(np.ravel(chamfer_vertices))}"/></asset>'
        if chamfer_vertices is not None
        else ""
    )
    return (
        f'<mujoco model="round_peg_{setting}">'
        f'<option timestep="{scenario.time_step:.17g}" integrator="implicitfast" '
        f"{config['option']}/>"
        f'<default><default class="part"><geom friction="{contact.mu_static:.17g} 0.005 0.0001" '
        f'condim="3" {solref}/></default></default>{mesh}'
        f'<worldbody><body name="hole">{"".join(hole_geoms(scenario))}</body>'
        # S at q = 0 sits at (0, 0, L): E at the hole frame's origin
        f'<body name="stage" pos="0 0 {scenario.peg.length:.17g}">{body}</body></worldbody>'
        f"<actuator>{''.join(actuators)}</actuator>"
        f'<sensor><force name="f_S" site="S"/><torque name="tau_S" site="S"/></sensor>'
        "</mujoco>"
    )


# ---------------------------------------------------------------- start pose


def initial_q(
    scenario: Scenario,
    seed: int | None = None,
    initial_pose_error: InitialPoseError | None = None,
) -> np.ndarray:
    """Stage joint positions (m, rad), (6,), of the station's start pose for this chain.

    Same draw (or the exact ``initial_pose_error``) and the station's own rule
    (:func:`precise_insert.station.initial_X_HE`); this chain has S at
    (0, 0, L) at q = 0 and its rotary axes x, y, z through S, so
    R_HE = Rx(q₃)·Ry(q₄)·Rz(q₅) and p_HS = q[:3] + (0, 0, L). A test checks
    X_HE against the station's.
    """
    from precise_insert.station import initial_X_HE

    if initial_pose_error is None:
        rng = np.random.default_rng(scenario.seed if seed is None else seed)
        error = sample_initial_pose_error(scenario.pose_error, rng)
    elif isinstance(initial_pose_error, InitialPoseError):
        error = initial_pose_error
    else:
        raise TypeError(
            f"initial_pose_error must be an InitialPoseError, got {initial_pose_error!r}"
        )
    X_HE = initial_X_HE(scenario, error)
    R = X_HE.rotation().matrix()
    L = np.array([0.0, 0.0, scenario.peg.length])
    q = np.zeros(6)
    q[:3] = X_HE.translation() + R @ L - L
    q[3:] = [
        math.atan2(-R[1, 2], R[2, 2]),
        math.asin(max(-1.0, min(1.0, R[0, 2]))),
        math.atan2(-R[0, 1], R[0, 0]),
    ]
    return q


# ---------------------------------------------------------------- control law


# The peer runs the demo's own law, so the two engines cannot drift apart.
strategy_step = stage_strategy_step


def probe_command(frozen, t, t_switch, *, travel, ramp_time):
    """The LateralProbe's command after it took over at ``t_switch`` (s)."""
    q = np.array(frozen, dtype=float)
    q[0] += travel * (1.0 if ramp_time <= 0 else min(1.0, (t - t_switch) / ramp_time))
    return q


# ---------------------------------------------------------------- simulation


def _sensor_wrench(model, data) -> np.ndarray:
    """Wrench the part exerts on the sensor, about So, in S, [τ; f] (Drake's convention).

    MuJoCo's force/torque sensors give the force the parent exerts on the
    site's body (the peg), in the site frame; the part exerts the opposite.
    """
    f = data.sensor("f_S").data
    tau = data.sensor("tau_S").data
    return -np.concatenate([tau, f])


def _X_HE(data, body_id: int) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = data.xmat[body_id].reshape(3, 3)
    X[:3, 3] = data.xpos[body_id]
    return X


def make_model(
    scenario: Scenario,
    *,
    setting: str = "default",
    seed: int | None = None,
    initial_pose_error: InitialPoseError | None = None,
):
    """Model and data at the start pose, holding it: (model, data, q0 (6,)).

    The actuators' targets are q0 and the z joint carries the static weight
    of everything it moves (the Drake station's gravity feed-forward).
    """
    import mujoco

    model = mujoco.MjModel.from_xml_string(mjcf(scenario, setting))
    data = mujoco.MjData(model)
    q0 = initial_q(scenario, seed, initial_pose_error)
    data.qpos[:] = q0
    data.ctrl[:] = q0
    z_dof = model.joint("stage_z").dofadr[0]
    body_z = model.body("stage_z_link").id
    data.qfrc_applied[z_dof] = -model.opt.gravity[2] * model.body_subtreemass[body_z]
    mujoco.mj_forward(model, data)
    return model, data, q0


def run_trial(
    scenario: Scenario,
    *,
    setting: str = "default",
    seed: int | None = None,
    probe: ProbeConfig | None = None,
    duration: float | None = None,
    force_limit: float | None = None,
    gains: StageStrategyGains | None = None,
    initial_pose_error: InitialPoseError | None = None,
    command_log: list | None = None,
) -> Trial:
    """The benchmark trial (insertion, then lateral probe) in MuJoCo.

    Args:
        scenario: a single round peg on the stage.
        setting: a key of ``SETTINGS``.
        seed: start draw seed (default ``scenario.seed``).
        probe: the same ProbeConfig as the Drake trial.
        duration: time limit of the insertion phase, s.
        force_limit: |f| that aborts the run, N (default ``gains.force_limit``).
        gains: StageStrategyGains of the law (default StageStrategyGains()).
        initial_pose_error: exact start error replacing the draw.
        command_log: if given, q_cmd (6,) is appended before each step and
            at the end (entry k: the command after k strategy updates).
    """
    import mujoco

    gains = gains or StageStrategyGains()
    gains.validate()
    force_limit = gains.force_limit if force_limit is None else float(force_limit)
    probe = (probe or ProbeConfig()).validate()
    duration = scenario.duration if duration is None else float(duration)
    start = time.perf_counter()
    model, data, q0 = make_model(
        scenario, setting=setting, seed=seed, initial_pose_error=initial_pose_error
    )
    build = time.perf_counter() - start
    peg_id = model.body("peg").id
    h = float(model.opt.timestep)
    p_SE = np.array([0.0, 0.0, -scenario.peg.length])
    q_cmd, tare = q0.copy(), _sensor_wrench(model, data).copy()
    log_X, log_F, log_t = [], [], []
    t_inserted = t_switch = probe_index = None
    frozen, reason, inserted = None, "probed", False
    travel = probe.travel(scenario.hole.clearance)
    ramp_time = probe.ramp_duration(scenario.hole.clearance)
    end_probe = probe.duration(scenario.hole.clearance)
    start, start_cpu = time.perf_counter(), time.process_time()
    while True:
        t = float(data.time)
        X_HE = _X_HE(data, peg_id)
        F = _contact_wrench(model, data, peg_id)
        if not (np.all(np.isfinite(X_HE)) and np.all(np.isfinite(data.qpos))):
            reason = "non_finite"
            break
        log_t.append(t)
        log_X.append(X_HE)
        log_F.append(F)
        depth = -X_HE[2, 3]
        inserted |= depth >= scenario.insertion_depth
        if command_log is not None:
            command_log.append(q_cmd.copy())
        if frozen is None:
            if t_inserted is None and depth >= scenario.insertion_depth:
                t_inserted = t
            if t_inserted is not None and t - t_inserted >= probe.settle_time:
                if end_probe <= 0:  # no probe asked for (Drake: "inserted")
                    reason = "inserted"
                    break
                frozen, t_switch, probe_index = q_cmd.copy(), t, len(log_t) - 1
            elif np.linalg.norm(F[3:]) > force_limit:
                reason = "force_limit"
                break
            elif t >= duration:
                reason = "time_limit"
                break
        if frozen is not None:
            if t >= t_switch + end_probe:
                break
            data.ctrl[:] = probe_command(frozen, t, t_switch, travel=travel, ramp_time=ramp_time)
        else:
            data.ctrl[:] = q_cmd
        mujoco.mj_step(model, data)
        if frozen is None:  # sensor of the state just stepped from
            q_cmd = strategy_step(
                q_cmd,
                tare,
                _sensor_wrench(model, data),
                depth,
                p_SE=p_SE,
                insertion_depth=scenario.insertion_depth,
                gains=gains,
                period=h,
                servo_stiffness=scenario.robot.stage_kp_linear,
            )
    wall, cpu = time.perf_counter() - start, time.process_time() - start_cpu
    return Trial(
        inserted=bool(inserted),
        termination=reason,
        t=np.array(log_t),
        X_HE=np.array(log_X).reshape(-1, 4, 4),
        F_E_W=np.array(log_F).reshape(-1, 6),
        probe_index=probe_index,
        sim_time_s=float(data.time),
        wall_time_s=wall,
        build_time_s=build,
        cpu_time_s=cpu,
    )


def _contact_wrench(model, data, peg_id: int) -> np.ndarray:
    """Net contact spatial force on the peg about Eo in W, [τ; f] (N·m, N), (6,)."""
    import mujoco

    total = np.zeros(6)
    p_E = data.xpos[peg_id]
    local = np.zeros(6)
    for i in range(data.ncon):
        con = data.contact[i]
        b1, b2 = model.geom_bodyid[con.geom1], model.geom_bodyid[con.geom2]
        if peg_id not in (b1, b2):
            continue
        mujoco.mj_contactForce(model, data, i, local)
        frame = con.frame.reshape(3, 3)  # rows: normal, tangent1, tangent2 in W
        f_W = frame.T @ local[:3]  # force on geom2 (by geom1)... sign below
        f_on_peg = f_W if b2 == peg_id else -f_W
        total[3:] += f_on_peg
        total[:3] += cross3(con.pos - p_E, f_on_peg)
    return total


#: Insertion only (no probe): the zero-pose-error check.
_NO_PROBE = ProbeConfig(travel_factor=0.0, settle_time=0.1, ramp_time=0.0, hold_time=0.0)


def bench_rows(scenario: Scenario, *, probe: ProbeConfig | None = None) -> list[dict]:
    """Rows with ``engine: "mujoco"`` for every contact setting.

    Each row also says whether the law inserts from the exact zero pose error
    (``inserted_at_zero_error``), like the Drake rows.
    """
    rows = []
    for setting in SETTINGS:
        trial = run_trial(scenario, setting=setting, probe=probe)
        row = measure(scenario, trial, name=f"{scenario.name}/mujoco_{setting}", engine="mujoco")
        # the peg's shaft is an exact cylinder primitive; only the chamfer is faceted
        row["facet_error_m"] = 0.0
        zero = run_trial(
            scenario, setting=setting, probe=_NO_PROBE, initial_pose_error=InitialPoseError()
        )
        row["inserted_at_zero_error"] = bool(zero.inserted)
        row["zero_error_termination"] = zero.termination
        row["zero_error_depth_m"] = float(-zero.X_HE[-1, 2, 3])
        rows.append(row)
    return rows
