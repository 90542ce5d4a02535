"""Contact stiffness of a scenario, identified from its own station simulation.

Quasi-static presses on the station (the scenario's robot, part, hole part,
hydroelastic contact, SAP at the scenario's time step):

- normal: the part's tip pressed straight down onto the hole part's top face,
  beside the hole (lateral offset y = (R_hole + outer_half_width)/2 in H, where
  R_hole = peg radius + clearance + hole chamfer), at 0.8 and 1.2 × the
  operating force; k_normal = Δf_z/Δz of Eo.
- lateral: the part inserted ``lateral_depth`` into its hole, pushed along +y
  of H into the wall at the same two forces; k_lateral = Δf_y/Δy of Eo.

The operating force is the hybrid's |force_reference| for an arm and
:data:`STAGE_OPERATING_FORCE` for the stage (the built-in stage strategy's
push force). The stage is driven by position commands to its servos, the arm
by the scenario's impedance controller with a feed-forward force; each level
is held until the part is at rest (speed below ``rest_speed``). Contact
displacements are those of Eo, so the robot's own compliance is not in k.

Identified values of the shipped presets are kept in
``contact_stiffness.json`` next to this module, keyed by a hash of the
fields that decide the contact (peg, hole, contact, robot, time step,
operating force); :func:`identified_stiffness` simulates on a miss.
"""

import copy
import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

#: N: the push force of the built-in stage strategy (strategies.StageStrategyGains.push_force).
STAGE_OPERATING_FORCE = 1.0
TABLE_PATH = Path(__file__).with_name("contact_stiffness.json")
LEVELS = (0.8, 1.2)


@dataclass
class ContactStiffness:
    """Identified contact stiffness of one scenario.

    Attributes:
        scenario: scenario name.
        key: hash of the contact-deciding fields (see :func:`scenario_key`).
        operating_force: N.
        k_normal: N/m, Δf_z/Δz at the two force levels.
        k_lateral: N/m, Δf_y/Δy against the hole wall (None if not measured).
        normal_points: [[f_z (N), z of Eo (m)], ...] at rest.
        lateral_points: [[f_y (N), y of Eo (m)], ...] at rest.
        method: one line on how it was measured.
    """

    scenario: str
    key: str
    operating_force: float
    k_normal: float
    k_lateral: float | None
    normal_points: list
    lateral_points: list
    method: str

    def to_json(self) -> dict:
        """JSON-ready dict."""
        return dataclasses.asdict(self)


def operating_force(scenario) -> float:
    """N: |hybrid force_reference| (arm) or the stage strategy's push force."""
    if scenario.robot.kind == "arm":
        return abs(float(scenario.controller.hybrid.force_reference))
    return STAGE_OPERATING_FORCE


# fields added after identifications were stored: left out of the key while at these values
_OPT_IN_DEFAULTS = {("hole", "top_face_rings"): False, ("contact", "approximation"): "sap",
                    ("peg", "pin_offsets"): [], ("robot", "hole_rpy"): [0.0, 0.0, 0.0]}


def scenario_key(scenario) -> str:
    """Hash of peg, hole, contact, robot, time step and operating force."""
    fields = {
        k: dataclasses.asdict(getattr(scenario, k)) for k in ("peg", "hole", "contact", "robot")
    }
    for (group, name), default in _OPT_IN_DEFAULTS.items():
        if fields[group].get(name) == default:  # off = the geometry the stored keys were made on
            del fields[group][name]
    fields["time_step"] = scenario.time_step
    fields["operating_force"] = operating_force(scenario)
    text = json.dumps(fields, sort_keys=True, default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _press_offset(scenario) -> float:
    r_hole = scenario.peg.radius + scenario.hole.clearance + scenario.hole.chamfer
    return 0.5 * (r_hole + scenario.hole.outer_half_width)


class _Rig:
    """The station with a driver: stage position commands or the arm's impedance controller."""

    def __init__(self, scenario, p_xy):
        from precise_insert.controllers.wiring import add_arm_controller
        from precise_insert.scenarios import InitialPoseError
        from precise_insert.station import add_insertion_station

        b = DiagramBuilder()
        st = add_insertion_station(
            builder=b, scenario=scenario, initial_pose_error=InitialPoseError(p_xy=p_xy)
        )
        self.st, self.kind = st, st.robot_kind
        if self.kind == "stage":
            b.ExportInput(st.ports["stage_position_commanded"], "command")
        else:
            ctrl = add_arm_controller(
                builder=b,
                station=st,
                kind="impedance",
                gains=scenario.controller.impedance,
                control_period=scenario.control_period,
            )
            b.ExportInput(ctrl.GetInputPort("X_WE_desired"), "X_des")
            b.ExportInput(ctrl.GetInputPort("F_E_W_desired"), "F_ff")
        b.ExportOutput(st.ports["F_E_W_true"], "F")
        b.ExportOutput(st.ports["X_WE"], "X_WE")
        b.ExportOutput(st.ports["V_WE"], "V_WE")
        self.diagram = b.Build()
        self.sim = Simulator(self.diagram)
        self.ctx = self.sim.get_mutable_context()
        self.plant = st.plant
        self.pctx = st.plant.GetMyMutableContextFromRoot(self.ctx)

    def place(self, X_WE: RigidTransform) -> np.ndarray:
        from precise_insert.station import robot_positions_for

        q = robot_positions_for(self.st, X_WE)
        self.plant.SetPositions(self.pctx, self.st.robot_instance, q)
        self.plant.SetVelocities(self.pctx, self.st.robot_instance, np.zeros(q.size))
        return q

    def X_WE(self) -> RigidTransform:
        return self.diagram.GetOutputPort("X_WE").Eval(self.ctx)

    def hold(self, duration: float, rest_speed: float, max_time: float) -> tuple:
        """Advance until at rest (after ``duration``); returns (F (6,), p_WE (3,))."""
        t_end = self.ctx.get_time() + duration
        limit = self.ctx.get_time() + max_time
        while True:
            self.sim.AdvanceTo(t_end)
            v = self.diagram.GetOutputPort("V_WE").Eval(self.ctx)[3:]
            if np.linalg.norm(v) < rest_speed or t_end >= limit:
                break
            t_end += 0.1
        F = self.diagram.GetOutputPort("F").Eval(self.ctx).copy()
        return F, self.X_WE().translation().copy(), bool(np.linalg.norm(v) < rest_speed)


def _slope(points) -> float:
    (f1, x1), (f2, x2) = points
    if x2 == x1:
        raise RuntimeError(f"press did not move between the force levels: {points!r}")
    return float(abs((f2 - f1) / (x2 - x1)))


def _drive(rig: _Rig, scenario, q_or_X, axis: int, force: float, standoff: float) -> None:
    """Set the driver for a push of ``force`` (N) along −z (axis 2) or +y (axis 1) of W."""
    if rig.kind == "stage":
        kp = scenario.robot.stage_kp_linear
        q = np.array(q_or_X, dtype=float)
        sign = -1.0 if axis == 2 else 1.0
        q[axis] += sign * (standoff + force / kp)
        rig.diagram.GetInputPort("command").FixValue(rig.ctx, q)
        return
    F = np.zeros(6)
    F[3 + axis] = -force if axis == 2 else force
    rig.diagram.GetInputPort("X_des").FixValue(rig.ctx, AbstractValue.Make(q_or_X))
    rig.diagram.GetInputPort("F_ff").FixValue(rig.ctx, F)


def identify_contact_stiffness(
    scenario,
    *,
    lateral: bool = True,
    lateral_depth: float | None = None,
    settle: float = 0.4,
    rest_speed: float = 1e-5,
    max_time: float = 3.0,
) -> ContactStiffness:
    """Simulate the presses of the module docstring; see :class:`ContactStiffness`.

    Args:
        scenario: validated Scenario (not mutated).
        lateral: also identify the lateral stiffness.
        lateral_depth: insertion depth of the tip for the lateral press, m
            (default: half the hole depth).
        settle: minimum hold per force level, s of simulated time.
        rest_speed: |v of Eo| below which the press is at rest, m/s.
        max_time: longest hold per level, s.
    """
    scenario = copy.deepcopy(scenario).validate()
    f_op = operating_force(scenario)
    y_off = _press_offset(scenario)
    rig = _Rig(scenario, (0.0, y_off))
    X0 = rig.X_WE()
    q0 = rig.st.q0
    standoff = scenario.robot.standoff
    normal = []
    for level in LEVELS:
        _drive(rig, scenario, q0 if rig.kind == "stage" else X0, 2, level * f_op, standoff)
        F, p, _ = rig.hold(settle, rest_speed, max_time)
        normal.append([float(F[5]), float(p[2])])
    lateral_points = []
    if lateral:
        depth = 0.5 * scenario.hole.depth if lateral_depth is None else float(lateral_depth)
        rig = _Rig(scenario, (0.0, 0.0))
        X_in = RigidTransform(rig.st.X_WH.rotation(), rig.st.X_WH @ np.array([0, 0, -depth]))
        X_in = RigidTransform(rig.X_WE().rotation(), X_in.translation())
        q_in = rig.place(X_in)
        for level in LEVELS:
            target = q_in if rig.kind == "stage" else X_in
            _drive(rig, scenario, target, 1, level * f_op, scenario.hole.clearance)
            F, p, _ = rig.hold(settle, rest_speed, max_time)
            lateral_points.append([float(-F[4]), float(p[1])])
    driver = "stage servo targets" if rig.kind == "stage" else "impedance + feed-forward force"
    return ContactStiffness(
        scenario=scenario.name,
        key=scenario_key(scenario),
        operating_force=f_op,
        k_normal=_slope(normal),
        k_lateral=_slope(lateral_points) if lateral else None,
        normal_points=normal,
        lateral_points=lateral_points,
        method=(
            f"quasi-static press at {LEVELS[0]:g}/{LEVELS[1]:g} x {f_op:g} N, "
            f"k = Δf/Δz of Eo, driven by {driver}"
        ),
    )


def load_table(path: Path = TABLE_PATH) -> dict:
    """The stored identifications, key → dict (empty if the file is absent)."""
    if not Path(path).is_file():
        return {}
    return json.loads(Path(path).read_text())


def identified_stiffness(scenario, *, table: dict | None = None) -> ContactStiffness:
    """The scenario's identified stiffness: from the stored table, else by simulation."""
    table = load_table() if table is None else table
    entry = table.get(scenario_key(scenario))
    if entry is not None:
        return ContactStiffness(**entry)
    return identify_contact_stiffness(scenario)


def save_table(results: list[ContactStiffness], path: Path = TABLE_PATH) -> Path:
    """Merge ``results`` into the table at ``path`` (atomic write)."""
    from precise_insert.atomic import write_text_atomically

    table = load_table(path)
    for r in results:
        if not (math.isfinite(r.k_normal) and r.k_normal > 0):
            raise ValueError(f"refusing to store a non-positive stiffness {r.k_normal!r} N/m")
        table[r.key] = r.to_json()
    return write_text_atomically(path, json.dumps(table, indent=1, sort_keys=True) + "\n")
