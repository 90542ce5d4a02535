"""Controller configs: gains, selections and limits of every controller.

All arrays of spatial quantities use Drake's order: rotational part first,
then translational (``[rx, ry, rz, x, y, z]``). Units are SI: N/m, N·m/rad,
N·s/m, N·m·s/rad, N, N·m, s. Each dataclass has ``validate()`` which raises
``ValueError`` naming the dotted field and quoting the bad value; it never
mutates the config.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from precise_insert import checks

CONTROLLER_KINDS = ("default", "impedance", "hybrid", "admittance", "zero")
ALLOCATIONS = ("clip", "qp")
ARM_MODES = ("torque", "joint_pd")
#: How the stage admittance integrates its virtual dynamics over one control period.
ADMITTANCE_DISCRETIZATIONS = ("semi_implicit", "exact", "implicit")
ADMITTANCE_REFERENCES = ("spring", "feedforward")


def _diag6(values: Sequence[float]) -> list[list[float]]:
    return np.diag(np.asarray(values, dtype=float)).tolist()


@dataclass
class ImpedanceGains:
    """Cartesian impedance (seed 002 eq 5) for a torque-controlled arm.

    Attributes:
        stiffness: S, 6x6 symmetric positive definite, Drake order
            [rot; trans], N·m/rad (rotational block), N/m (translational).
        damping: D, 6x6 SPD in the same order (N·m·s/rad, N·s/m); empty
            means "from ``damping_ratio`` and the task-space inertia Λ(q)".
        damping_ratio: ζ used when ``damping`` is empty, >= 0.
        damping_refresh_tolerance: the modal damping (``damping`` empty) is
            recomputed once any robot joint has moved more than this since it
            was last computed, rad (revolute) or m (prismatic); it is cached
            in the controller's Context in between. 0 recomputes it at every
            update. At the default 1e-3 the cached D differs from the exact
            one by less than 1 % (spectral norm, relative; 0.7 % worst over
            200 random states of the shipped arm; tests/controllers).
        nullspace_stiffness: joint-space posture stiffness projected into
            the null space of J, N·m/rad.
        nullspace_damping: joint-space posture damping, N·m·s/rad.
        torque_limit: |u_i| bound per joint, N·m; empty = the plant's effort
            limits.
        torque_rate_limit: |du_i/dt| bound, N·m/s; 0 disables it.
        allocation: "clip" (saturate each joint) or "qp" (OSQP weighted
            least-squares wrench tracking under the limits).
    """

    stiffness: list[list[float]] = field(
        default_factory=lambda: _diag6([30.0, 30.0, 30.0, 600.0, 600.0, 600.0])
    )
    damping: list[list[float]] = field(default_factory=list)
    damping_ratio: float = 1.0
    damping_refresh_tolerance: float = 1e-3
    nullspace_stiffness: float = 5.0
    nullspace_damping: float = 1.0
    torque_limit: list[float] = field(default_factory=list)
    torque_rate_limit: float = 1000.0
    allocation: str = "qp"

    def validate(self, prefix: str = "controller.impedance") -> "ImpedanceGains":
        """Raise ValueError naming the field on an impossible value."""
        checks.spd_matrix(f"{prefix}.stiffness", self.stiffness, 6)
        if len(self.damping):
            checks.spd_matrix(f"{prefix}.damping", self.damping, 6)
        checks.non_negative(f"{prefix}.damping_ratio", self.damping_ratio)
        checks.non_negative(f"{prefix}.damping_refresh_tolerance", self.damping_refresh_tolerance)
        checks.non_negative(f"{prefix}.nullspace_stiffness", self.nullspace_stiffness)
        checks.non_negative(f"{prefix}.nullspace_damping", self.nullspace_damping)
        checks.positive_entries(f"{prefix}.torque_limit", self.torque_limit)
        checks.non_negative(f"{prefix}.torque_rate_limit", self.torque_rate_limit)
        if self.allocation not in ALLOCATIONS:
            raise ValueError(
                f"{prefix}.allocation must be one of {ALLOCATIONS}, got {self.allocation!r}"
            )
        return self


@dataclass
class HybridGains:
    """Hybrid force/impedance control (seed 004 §IV-A), tool frame E.

    The selection matrix picks the force-controlled axes of the tool-frame
    wrench (Drake order); the others are impedance-controlled.

    Attributes:
        force_selection: diagonal of the force selection matrix S_f (0/1),
            Drake order [rx, ry, rz, x, y, z] in E. Default: tool z only.
        force_reference: force the tool exerts along E's z axis, N (seed
            004: −15 N, i.e. pushing along −z_E into the part).
        force_kp: proportional gain of the force PI, N/N (dimensionless).
        force_ki: integral gain, 1/s.
        force_damping: velocity damping along the force axis, N·s/m (keeps
            the free-space approach bounded).
        force_limit: bound on the commanded axial force, N; the integrator
            is back-calculated when it binds.
        integrator_limit: clamp of the integral action k_i·ξ, N.
        back_calculation: anti-windup back-calculation gain, 1/s.
        stiffness: diagonal tool-frame stiffness, Drake order; default
            4 N·m/rad rotational, 250 N/m in x/y, 0 in z (seed 004).
        damping_ratio: ζ for the impedance axes, from the task inertia.
        damping_refresh_tolerance: joint motion (rad or m) after which the
            modal damping is recomputed; cached in the Context in between; 0 =
            every update (see ImpedanceGains).
        residual_torque_limit: bound of the feed-forward torques, N·m (±3).
        tilt_limit: maximum angle between E's z axis and world +z, rad (π/4).
        nullspace_stiffness: posture stiffness, N·m/rad.
        nullspace_damping: posture damping, N·m·s/rad.
        torque_limit: per-joint bound, N·m; empty = plant effort limits.
        torque_rate_limit: N·m/s; 0 disables.
        allocation: "clip" or "qp".
    """

    force_selection: list[float] = field(default_factory=lambda: [0, 0, 0, 0, 0, 1])
    force_reference: float = -15.0
    force_kp: float = 0.5
    force_ki: float = 5.0
    force_damping: float = 200.0
    force_limit: float = 60.0
    integrator_limit: float = 10.0
    back_calculation: float = 20.0
    stiffness: list[float] = field(default_factory=lambda: [4.0, 4.0, 4.0, 250.0, 250.0, 0.0])
    damping_ratio: float = 1.0
    damping_refresh_tolerance: float = 1e-3
    residual_torque_limit: float = 3.0
    tilt_limit: float = math.pi / 4
    nullspace_stiffness: float = 5.0
    nullspace_damping: float = 1.0
    torque_limit: list[float] = field(default_factory=list)
    torque_rate_limit: float = 1000.0
    allocation: str = "qp"

    def validate(self, prefix: str = "controller.hybrid") -> "HybridGains":
        """Raise ValueError naming the field on an impossible value."""
        sel = np.asarray(self.force_selection, dtype=float)
        if sel.shape != (6,) or not np.all(np.isin(sel, (0.0, 1.0))):
            raise ValueError(
                f"{prefix}.force_selection must be 6 values in {{0, 1}}, "
                f"got {self.force_selection!r}"
            )
        if not math.isfinite(self.force_reference):
            raise ValueError(
                f"{prefix}.force_reference must be finite, got {self.force_reference!r}"
            )
        for name in (
            "force_kp",
            "force_ki",
            "force_damping",
            "back_calculation",
            "damping_ratio",
            "damping_refresh_tolerance",
            "residual_torque_limit",
            "nullspace_stiffness",
            "nullspace_damping",
            "torque_rate_limit",
        ):
            checks.non_negative(f"{prefix}.{name}", getattr(self, name))
        checks.positive(f"{prefix}.force_limit", self.force_limit)
        checks.positive(f"{prefix}.integrator_limit", self.integrator_limit)
        checks.non_negative_entries(f"{prefix}.stiffness", self.stiffness, 6)
        if not (0.0 < self.tilt_limit <= math.pi):
            raise ValueError(f"{prefix}.tilt_limit must be in (0, π] rad, got {self.tilt_limit!r}")
        checks.positive_entries(f"{prefix}.torque_limit", self.torque_limit)
        if self.allocation not in ALLOCATIONS:
            raise ValueError(
                f"{prefix}.allocation must be one of {ALLOCATIONS}, got {self.allocation!r}"
            )
        return self


@dataclass
class AdmittanceGains:
    """Virtual mass–spring–damper of the 6-axis stage (position-based impedance).

    Joint order of the stage: x, y, z (m), rx, ry, rz (rad).

    Attributes:
        mass: virtual mass per stage joint, kg (x, y, z) and kg·m² (rx, ry, rz).
        stiffness: virtual stiffness to the desired pose, N/m and N·m/rad.
        damping: virtual damping, N·s/m and N·m·s/rad.
        resolution: command quantum per joint (seed 000: 1 µm, 0.02°).
        max_speed: bound on the commanded speed per joint, m/s and rad/s.
        discretization: "semi_implicit" (symplectic Euler; free-space stable
            only for ω·h ≤ 0.3 and d·h/m ≤ 0.5, ``controllers.limits``) or
            "exact" (zero-order hold on f_ext and the target: the 2×2 per-joint
            linear part's matrix exponential, exact in free space at any
            period) or "implicit" (backward Euler in f_ext held over the
            period: unconditionally stable and dissipative in free space).
            Neither of the last two lifts the bound that the contact loop
            (force fed back through the part and servo stiffness) puts on
            the period: see ``precise-insert analyze admittance``.
        reference: how the target enters. "spring" (default): the virtual
            spring pulls the stage toward it, M ẍ + D ẋ + K (x − x_d) = f,
            so free space follows a target step at D/K. "feedforward": the
            command is x_d + e with M ë + D ė + K e = f, the compliant offset
            e alone obeying the admittance (the stage executes each target
            step at once, up to ``max_speed``, and yields to contact force as
            before). The contact loop is the same in both (x_d is an input
            of the loop; ``analyze admittance`` breaks it at the force), so
            the margins carry over. Seed 001's stage executes every GMR step
            (issue 29); see :func:`precise_insert.controllers.admittance`.

    The translational defaults (issue 24) are a damping-dominated admittance
    whose sampled contact loop is stable with PM >= 45° and GM >= 6 dB over
    [k/10, 10 k] of each 2 ms stage preset's identified stiffness
    (``analyze admittance --scenario P``; BENCHMARKS.md, "Shipped loops"): in
    contact the loop crosses over near k_eff/D (k_eff: the 2e5 N/m stage
    servo in series with the contact), so D = 1300 N·s/m puts it near
    150 rad/s, below what a 2 ms period plus a plant step of latency allow.
    K keeps its 2e3 N/m (the push per µm of target offset the seed tasks
    were built with); free space now follows a target at D/K = 0.65 s, so the
    admittance acts as a force-to-velocity law (v = (f + K e)/D). The former
    80 N·s/m left the mode at √(k_eff/M) ≈ 600 rad/s nearly undamped: linearly
    unstable on every stage preset (ρ 1.26–1.82), held to a limit cycle by
    the speed clamp and the 1 µm quantum. The backward-Euler step keeps
    d·h/M = 5.2 (2 ms) stable in free space, where the Euler step is refused
    above 0.5. A 5 ms preset needs more damping (round_peg_20um: 3000).
    """

    mass: list[float] = field(default_factory=lambda: [0.5, 0.5, 0.5, 1e-3, 1e-3, 1e-3])
    stiffness: list[float] = field(default_factory=lambda: [2e3, 2e3, 2e3, 2.0, 2.0, 2.0])
    damping: list[float] = field(default_factory=lambda: [1.3e3, 1.3e3, 1.3e3, 0.1, 0.1, 0.1])
    resolution: list[float] = field(
        default_factory=lambda: [1e-6, 1e-6, 1e-6] + [math.radians(0.02)] * 3
    )
    max_speed: list[float] = field(default_factory=lambda: [5e-3, 5e-3, 5e-3, 0.1, 0.1, 0.1])
    discretization: str = "implicit"
    reference: str = "spring"

    def validate(self, prefix: str = "controller.admittance") -> "AdmittanceGains":
        """Raise ValueError naming the field on an impossible value."""
        if self.reference not in ADMITTANCE_REFERENCES:
            raise ValueError(f"{prefix}.reference must be one of {ADMITTANCE_REFERENCES}, "
                             f"got {self.reference!r}")
        if self.discretization not in ADMITTANCE_DISCRETIZATIONS:
            raise ValueError(
                f"{prefix}.discretization must be one of {ADMITTANCE_DISCRETIZATIONS}, "
                f"got {self.discretization!r}"
            )
        for name in ("mass", "resolution", "max_speed"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (6,) or not np.all(np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(
                    f"{prefix}.{name} must be 6 finite values > 0, got {getattr(self, name)!r}"
                )
        checks.non_negative_entries(f"{prefix}.stiffness", self.stiffness, 6)
        checks.non_negative_entries(f"{prefix}.damping", self.damping, 6)
        return self


@dataclass
class BlendConfig:
    """Nominal controller and decaying blend (seed 002 eqs 7–8).

    Attributes:
        goal_guess: P_gc, assumed goal position of E in W, m, [x, y, z];
            empty = the hole frame origin.
        clip: half-width of the clip of P_gc − P_t per axis, m.
        horizon: T of λ_t = max(0, (T − t)/T) in seconds of simulated time,
            used when ``horizon_steps`` is 0, s.
        horizon_steps: T counted in actions (seed 002 §3.2.2: λ falls
            linearly "at each time step" and the episode is T = 100 actions):
            λ_k = max(0, 1 − k/T) with k the index of the action (whole
            ``action_period`` s since the episode start), held over that
            action; 0 = use ``horizon`` (s) instead.
        action_period: duration of one action, s; 0 = the policy period of
            the environment that drives the blend (an env fills it in); must
            be > 0 when ``horizon_steps`` > 0 and the blend is built alone.
        decay: True: eq 7's decaying blend; False: no decay (seed 002's
            ablation "residual without decay"): λ_t = 0 and the env adds the
            residual to the nominal, a′_t = a_ct + residual.
    """

    goal_guess: list[float] = field(default_factory=list)
    clip: list[float] = field(default_factory=lambda: [0.01, 0.01, 0.01])
    horizon: float = 3.0
    horizon_steps: int = 0
    action_period: float = 0.0
    decay: bool = True

    def validate(self, prefix: str = "controller.blend") -> "BlendConfig":
        """Raise ValueError naming the field on an impossible value."""
        g = np.asarray(self.goal_guess, dtype=float)
        if len(self.goal_guess) and (g.shape != (3,) or not np.all(np.isfinite(g))):
            raise ValueError(
                f"{prefix}.goal_guess must be empty or 3 finite values, got {self.goal_guess!r}"
            )
        c = np.asarray(self.clip, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(c <= 0):
            raise ValueError(f"{prefix}.clip must be 3 finite values > 0, got {self.clip!r}")
        checks.positive(f"{prefix}.horizon", self.horizon)
        checks.int_at_least(f"{prefix}.horizon_steps", self.horizon_steps, 0)
        checks.non_negative(f"{prefix}.action_period", self.action_period)
        checks.boolean(f"{prefix}.decay", self.decay)
        return self


@dataclass
class DiscreteActionConfig:
    """The five stage actions of seed 000 (§IV): [d_x, d_y, d_z, θ_x, θ_y].

    Attributes:
        d_x: lateral step along x, m (3 µm).
        d_y: lateral step along y, m (3 µm).
        d_z: insertion step along −z, m (70 µm).
        theta_x: rotation step about x, rad (0.2°).
        theta_y: rotation step about y, rad (0.2°).
        modulate: scale d_z by K = e^r (r: the last reward).
        k_min: lower clamp of K.
        k_max: upper clamp of K.
    """

    d_x: float = 3e-6
    d_y: float = 3e-6
    d_z: float = 70e-6
    theta_x: float = math.radians(0.2)
    theta_y: float = math.radians(0.2)
    modulate: bool = False
    k_min: float = 0.05
    k_max: float = 3.0

    def validate(self, prefix: str = "controller.discrete") -> "DiscreteActionConfig":
        """Raise ValueError naming the field on an impossible value."""
        for name in ("d_x", "d_y", "d_z", "theta_x", "theta_y", "k_min", "k_max"):
            checks.positive(f"{prefix}.{name}", getattr(self, name))
        if self.k_min > self.k_max:
            raise ValueError(f"{prefix}.k_min {self.k_min!r} must not exceed k_max {self.k_max!r}")
        return self


@dataclass
class SkillConfig:
    """Skill parameters and monitors of seed 003 §III.

    Attributes:
        slide_angle: ω, angle between the slide direction and the direction
            to the ideal hole position, rad, in [−π/4, π/4].
        slide_speed: peg tip speed in the xy plane, m/s, [2.5e-3, 10e-3].
        contact_force: reference contact force along the peg axis, N, [1, 20].
        pd_factor: k of the force law ż_ref = k (F − F_ref), m/(N·s),
            [1e-4, 1e-3] (the paper's range; its unit is our reading).
        slide_tilt: peg tilt in the sliding direction, rad (15°), measured
            from upright (E's z axis along +z_W).
        slide_tilt_time: duration of the smooth (cubic) ramp from the slide's
            start orientation to the tilted one, s; 0 = a step.
        approach_speed: approach speed along −z, m/s (5 mm/s: at 10 mm/s the
            Ø39 mm peg's impact on the rigid plate read 62 N, over the
            50 N force threshold, in 2 of 10 peg_skill episodes).
        pivot_angle: pivot rotation, rad.
        pivot_speed: pivot rate, rad/s.
        push_speed: push speed along the peg axis, m/s.
        timeout: per-skill time limit, s (3.5 s).
        force_threshold: protective force limit, N.
        found_radius: hole found when the tip is within this xy distance of
            the true hole centre, m (2.5 mm)...
        found_depth: ...and dipped at least this far, m (2 mm).
        success_depth: insertion success depth, m (20 mm).
    """

    slide_angle: float = 0.0
    slide_speed: float = 5e-3
    contact_force: float = 5.0
    pd_factor: float = 3e-4
    slide_tilt: float = math.radians(15.0)
    slide_tilt_time: float = 0.5
    approach_speed: float = 5e-3
    pivot_angle: float = math.radians(5.0)
    pivot_speed: float = math.radians(10.0)
    push_speed: float = 5e-3
    timeout: float = 3.5
    force_threshold: float = 50.0
    found_radius: float = 2.5e-3
    found_depth: float = 2.0e-3
    success_depth: float = 20e-3

    def validate(self, prefix: str = "controller.skills") -> "SkillConfig":
        """Raise ValueError naming the field on an impossible value."""
        ranges = {
            "slide_angle": (-math.pi / 4, math.pi / 4),
            "slide_speed": (2.5e-3, 10e-3),
            "contact_force": (1.0, 20.0),
            "pd_factor": (1e-4, 1e-3),
        }
        for name, (lo, hi) in ranges.items():
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not (lo - 1e-12 <= v <= hi + 1e-12):
                raise ValueError(f"{prefix}.{name} must be in [{lo}, {hi}], got {v!r}")
        for name in (
            "approach_speed",
            "pivot_speed",
            "push_speed",
            "timeout",
            "force_threshold",
            "found_radius",
            "found_depth",
            "success_depth",
        ):
            checks.positive(f"{prefix}.{name}", getattr(self, name))
        checks.non_negative(f"{prefix}.slide_tilt_time", self.slide_tilt_time)
        for name in ("slide_tilt", "pivot_angle"):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or not abs(v) < math.pi / 2:
                raise ValueError(f"{prefix}.{name} must be in (−π/2, π/2) rad, got {v!r}")
        return self


@dataclass
class ControllerConfig:
    """Which controller drives the station by default, and its gains.

    Attributes:
        kind: "default" picks the robot's natural controller (stage:
            admittance on position steps; arm: Cartesian impedance),
            "impedance", "hybrid", "admittance" or "zero" (no torque; a
            baseline for benchmarks).
        impedance: Cartesian impedance gains (arm).
        hybrid: hybrid force/impedance gains (arm).
        admittance: stage admittance gains.
        blend: nominal controller + decaying blend.
        discrete: discrete stage action set.
        skills: skill parameters and monitors.
        arm_mode: how the arm's Cartesian impedance is applied: "torque"
            (the eq 5 torque law, explicit, one update per control period;
            seed 002's exact controller) or "joint_pd" (the same S and D as
            joint stiffness/damping on the arm's implicit PD actuators with
            targets from differential IK,
            :mod:`precise_insert.controllers.joint_pd_impedance`). Applies
            to the impedance controller (the arm strategy's); the hybrid
            controller is torque-level only.
    """

    kind: str = "default"
    impedance: ImpedanceGains = field(default_factory=ImpedanceGains)
    hybrid: HybridGains = field(default_factory=HybridGains)
    admittance: AdmittanceGains = field(default_factory=AdmittanceGains)
    blend: BlendConfig = field(default_factory=BlendConfig)
    discrete: DiscreteActionConfig = field(default_factory=DiscreteActionConfig)
    skills: SkillConfig = field(default_factory=SkillConfig)
    arm_mode: str = "torque"

    def validate(self) -> "ControllerConfig":
        """Raise ValueError naming the field on an impossible value."""
        if self.kind not in CONTROLLER_KINDS:
            raise ValueError(
                f"controller.kind must be one of {CONTROLLER_KINDS}, got {self.kind!r}"
            )
        self.impedance.validate()
        self.hybrid.validate()
        self.admittance.validate()
        self.blend.validate()
        self.discrete.validate()
        self.skills.validate()
        if self.arm_mode not in ARM_MODES:
            raise ValueError(
                f"controller.arm_mode must be one of {ARM_MODES}, got {self.arm_mode!r}"
            )
        return self
