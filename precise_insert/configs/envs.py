"""Environment configs: one dataclass per environment, each with ``validate()``.

An env config is not nested in :class:`~precise_insert.scenarios.Scenario`: its
``scenario`` is a preset name, the path of a scenario YAML file (ending in
``.yaml``/``.yml``, or an ``os.PathLike``) or a ``Scenario`` object, and it
holds ``dotted.key=value`` overrides (``scenario_overrides``, the syntax of
``--set``) applied on top of it. ``reward`` picks one of the seeds' rewards
(:data:`ENV_REWARDS`; empty = the env's own seed's). Units are SI: m, N,
N·m, s, Hz. ``validate()`` raises ValueError or TypeError naming the dotted
field and quoting the bad value; it never mutates the config.
"""

import math
import os
from dataclasses import dataclass, field

from precise_insert.checks import int_at_least as _int_at_least
from precise_insert.checks import non_negative as _non_negative
from precise_insert.checks import number as _number
from precise_insert.checks import positive as _positive
from precise_insert.checks import seed as _seed
from precise_insert.checks import vector as _checks_vector

BASE_POLICIES = ("blend", "gmr", "hybrid")
SAFETY_STOPS = ("terminate", "truncate")
SKILL_ACTION_SETS = ("slide2", "slide4")
#: SkillEnvConfig.joint_noise_renewal: a fresh per-sample joint draw every
#: ``sample_period`` ("sample") or every controller update ("control").
JOINT_NOISE_RENEWALS = ("sample", "control")
#: SkillEnvConfig.joint_noise_loop: where the per-sample joint draw goes.
JOINT_NOISE_LOOPS = ("impedance", "skills")
#: SkillEnvConfig's default overrides of peg_skill: the start is the env's own
#: draw (no lateral pose error), and the plate covers the K = 70 mm zone.
SKILL_SCENARIO_OVERRIDES = ("pose_error.position_xy=0", "hole.outer_half_width=0.1")
OBSERVATION_WRENCH_AXES = ("all", "force", "xy")

#: Rewards an env can use (names of ``precise_insert.rewards.make_reward``):
#: seed 002/004 sparse, seed 004 dense pose, seed 001 hierarchical + fuzzy,
#: seed 003 distance, seed 000 log-ratio.
ENV_REWARDS = ("sparse", "pose", "hierarchical", "distance", "log_ratio")

_DEFAULT_SCENARIO = {"blend": "frame_insert", "gmr": "pin_header", "hybrid": "shaft_bearing"}


def _scenario(name: str, value: object, *, allow_empty: bool = False) -> None:
    """A preset name, a YAML path or a Scenario (duck-typed: configs sit below scenarios)."""
    if isinstance(value, os.PathLike) or hasattr(value, "robot") and hasattr(value, "validate"):
        return
    if not isinstance(value, str) or (not value and not allow_empty):
        raise ValueError(
            f"{name} must be a preset name, a scenario YAML file or a Scenario, got {value!r}"
        )


def _reward(name: str, value: object) -> None:
    if value != "" and value not in ENV_REWARDS:
        raise ValueError(f"{name} must be '' or one of {ENV_REWARDS}, got {value!r}")


def _overrides(name: str, value: object) -> None:
    if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
        raise TypeError(f"{name} must be a list of 'dotted.key=value' strings, got {value!r}")


@dataclass
class ObservationConfig:
    """What an :class:`~precise_insert.envs.InsertionEnv` observation holds.

    Every entry is divided by its scale, so values of order 1 are typical;
    the observation space is the box ``[-clip, clip]``.

    Attributes:
        wrench: include the contact wrench on the part (source:
            ``scenario.estimation.wrench_source``), expressed in W.
        wrench_axes: which wrench entries: "all" [τx, τy, τz, fx, fy, fz],
            "force" [fx, fy, fz], or "xy" [fx, fy, τx, τy] (seed 004's
            state, here expressed in W; for the vertical insertion W ≈ E up
            to the flip of z).
        pose_error: include P_gc − P_t, assumed goal minus tip position, in W.
        depth: include the depth of the tip below the hole's top face.
        history: number of stacked observations (the newest last), >= 1.
        force_scale: N per unit of observation.
        torque_scale: N·m per unit.
        position_scale: m per unit (pose error and depth).
        clip: bound of the observation box after scaling.
    """

    wrench: bool = True
    wrench_axes: str = "all"
    pose_error: bool = True
    depth: bool = True
    history: int = 1
    force_scale: float = 10.0
    torque_scale: float = 1.0
    position_scale: float = 0.05
    clip: float = 10.0

    def validate(self, prefix: str = "observation") -> "ObservationConfig":
        """Raise ValueError/TypeError naming the field; returns self."""
        for name in ("wrench", "pose_error", "depth"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(
                    f"{prefix}.{name} must be true or false, got {getattr(self, name)!r}"
                )
        if self.wrench_axes not in OBSERVATION_WRENCH_AXES:
            raise ValueError(
                f"{prefix}.wrench_axes must be one of {OBSERVATION_WRENCH_AXES}, "
                f"got {self.wrench_axes!r}"
            )
        if not (self.wrench or self.pose_error or self.depth):
            raise ValueError(f"{prefix} selects nothing: enable wrench, pose_error or depth")
        _int_at_least(f"{prefix}.history", self.history, 1)
        for name in ("force_scale", "torque_scale", "position_scale", "clip"):
            _positive(f"{prefix}.{name}", getattr(self, name))
        return self


@dataclass
class TerminationConfig:
    """When an episode ends (checked at every policy step).

    Attributes:
        force_limit: |f| of the contact force on the part above which the
            episode terminates with reason "force_limit", N.
        workspace_radius: lateral distance of the tip from the hole axis
            above which it terminates with "left_workspace", m.
        workspace_height: height of the tip above the hole's top face above
            which it terminates with "left_workspace", m.
        jam_steps: consecutive policy steps without ``jam_progress`` of
            depth while in contact (|f| > ``jam_force``) that terminate with
            "jammed"; 0 disables the check.
        jam_progress: depth gain that counts as progress, m.
        jam_force: contact force magnitude that counts as pressing, N.
        radial_force_limit: radial force ‖(f_x, f_y)‖ of the observed
            contact force above which the episode fails with "radial_force",
            N; 0 disables it (seed 001 §IV-A stops at 30 mN).
        step_limit_failure: reaching ``max_episode_steps`` without inserting is
            a failure termination "step_limit" (seed 001 §IV-A and eq 21: k >
            k_max is a violation, r = −1) instead of the "time_limit" truncation
            the learners bootstrap through (InsertionEnv; off by default).
    """

    force_limit: float = 50.0
    workspace_radius: float = 0.05
    workspace_height: float = 0.05
    jam_steps: int = 0
    jam_progress: float = 1e-5
    jam_force: float = 1.0
    radial_force_limit: float = 0.0
    step_limit_failure: bool = False

    def validate(self, prefix: str = "termination") -> "TerminationConfig":
        """Raise ValueError/TypeError naming the field; returns self."""
        for name in ("force_limit", "workspace_radius", "workspace_height", "jam_force"):
            _positive(f"{prefix}.{name}", getattr(self, name))
        _int_at_least(f"{prefix}.jam_steps", self.jam_steps, 0)
        _non_negative(f"{prefix}.jam_progress", self.jam_progress)
        _non_negative(f"{prefix}.radial_force_limit", self.radial_force_limit)
        if not isinstance(self.step_limit_failure, bool):
            raise TypeError(f"{prefix}.step_limit_failure must be a bool, got "
                            f"{self.step_limit_failure!r}")
        return self


@dataclass
class InsertionEnvConfig:
    """Continuous residual environment over one of three base policies.

    Attributes:
        base_policy: "blend" (seed 002: nominal controller + decaying blend
            over the Cartesian impedance controller; arm), "gmr" (seed 001:
            a fitted GMM/GMR policy of stage steps; stage) or "hybrid"
            (seed 004: constant −15 N along the tool axis + hybrid
            force/impedance controller, residual tool torques; arm).
        scenario: scenario preset, YAML file or Scenario; empty = the base
            policy's task (frame_insert, pin_header, shaft_bearing).
        scenario_overrides: ``dotted.key=value`` assignments on the preset.
        policy_hz: policy rate, Hz; the 1 kHz controller runs underneath.
        max_episode_steps: policy steps before the "time_limit" truncation.
        residual_limit: physical value of action +1 per action entry:
            blend: 3 entries, m (position residual in W);
            gmr: 3 entries, m (stage step increment [dx, dy, dz]);
            hybrid: 2 entries, N·m (tool torques [τx, τy]); empty = the
            base policy's default (10 mm; [20, 20, 40] µm; the controller's
            residual_torque_limit).
        goal_noise_std: σ of the Gaussian error of the assumed goal P_gc
            per W axis [x, y, z], m, drawn on every reset (seed 002: 15 mm on
            each axis; default for "hybrid" and "gmr" is zero).
        start_above_goal: > 0: every reset puts the part this far along the
            approach (+z of the hole frame) from the episode's assumed goal
            P_gc, at the scenario's orientation error (seed 002 §4.1: ≈ 0.1 m
            "in front of the assumed goal position"), m; 0 = the scenario's
            start (``robot.standoff`` above the hole plus its pose error).
            The start is never lower than the scenario's own start height.
            Widen ``termination.workspace_*`` to match.
        gmr_policy_path: .npz file written by ``GmrPolicy.save`` (for "gmr";
            or pass the policy object to the env constructor).
        gmr_step_limit: bound of each GMR base step [dx, dy, dz], m.
        observation: the observation layout.
        termination: termination thresholds.
        success_reward: reward of the step that inserts (seed 002: +100).
        step_reward: reward of every other step (seed 002: −1).
        failure_reward: sparse reward of the step that ends the episode by a
            failure termination (force_limit, radial_force, left_workspace, jammed); None =
            ``step_reward``. Seed 002's episodes end only at the goal or after
            T steps, so a failure termination (terminal: no bootstrap) pays a
            learner whose steps cost −1 for crashing out early; a whole-episode
            cost (``step_reward × max_episode_steps`` = −100) removes that; on
            s002 (5 seeds × 100 insertions) it lifted recurrent TD3 with decay
            from 10.2 to 34.6 % and lowered TD3 with decay from 17.4 to 12.4 %
            (EXPERIMENTS.md), so it is an option, not the default.
        failure_remaining_step_reward: reward of each step a failure termination cuts
            off (None = none): the failing step k also pays this ×
            (``max_episode_steps`` − k), whatever ``reward`` is. With −1, the worst
            per-step reward of seed 001's fuzzy r₂, a failure costs what running out
            the episode at the worst rate would; without it, seed 001's reward (−1
            once at the stop) pays a learner for failing early (the s001 run of
            2026-12-23: DDPG's failed training episodes returned −3.67, its
            successful ones −4.36). Only with ``safety_stops="terminate"`` (a
            truncation bootstraps the cut-off steps' value instead).
        safety_stops: how a failure (force_limit, radial_force, left_workspace, jammed)
            ends the episode: "terminate" (``terminated``, no bootstrap) or
            "truncate" (``truncated`` with ``truncation_reason`` = the failure:
            a learner bootstraps the last state's value as if the episode went
            on, which is seed 002's MDP, whose episodes end only at the goal or
            after T steps, with the safety stop kept for the simulator's sake).
            The failure step pays ``failure_reward`` either way. On s002 (5
            seeds) it left the workspace exits in place (EXPERIMENTS.md).
        reward: one of :data:`ENV_REWARDS`; empty = seed 002's sparse reward
            with ``success_reward``, ``step_reward`` and ``failure_reward``.
        seed: default seed of the env's generator (used when reset gets none).
    """

    base_policy: str = "blend"
    scenario: object = ""
    scenario_overrides: list[str] = field(default_factory=list)
    policy_hz: float = 15.0
    max_episode_steps: int = 100
    residual_limit: list[float] = field(default_factory=list)
    goal_noise_std: list[float] | None = None
    start_above_goal: float = 0.0
    gmr_policy_path: str = ""
    gmr_step_limit: list[float] = field(default_factory=lambda: [20e-6, 20e-6, 40e-6])
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    termination: TerminationConfig = field(default_factory=TerminationConfig)
    success_reward: float = 100.0
    step_reward: float = -1.0
    failure_reward: float | None = None
    failure_remaining_step_reward: float | None = None
    safety_stops: str = "terminate"
    reward: str = ""
    seed: int = 0

    def resolved_failure_reward(self) -> float:
        """``failure_reward``, or ``step_reward`` when it is None."""
        return float(self.step_reward if self.failure_reward is None else self.failure_reward)

    @property
    def scenario_name(self):
        """The scenario used: ``scenario`` or the base policy's default preset."""
        return self.scenario or _DEFAULT_SCENARIO.get(self.base_policy, "")

    @property
    def action_size(self) -> int:
        """Number of action entries: 2 for "hybrid", else 3."""
        return 2 if self.base_policy == "hybrid" else 3

    def resolved_goal_noise(self) -> list[float]:
        """σ per axis, m: ``goal_noise_std`` or the base policy's default."""
        if self.goal_noise_std is not None:
            return list(self.goal_noise_std)
        return [0.015] * 3 if self.base_policy == "blend" else [0.0] * 3

    def validate(self, prefix: str = "env") -> "InsertionEnvConfig":
        """Raise ValueError/TypeError naming the field; returns self."""
        if self.base_policy not in BASE_POLICIES:
            raise ValueError(
                f"{prefix}.base_policy must be one of {BASE_POLICIES}, got {self.base_policy!r}"
            )
        _scenario(f"{prefix}.scenario", self.scenario, allow_empty=True)
        _overrides(f"{prefix}.scenario_overrides", self.scenario_overrides)
        _positive(f"{prefix}.policy_hz", self.policy_hz)
        _int_at_least(f"{prefix}.max_episode_steps", self.max_episode_steps, 1)
        _reward(f"{prefix}.reward", self.reward)
        if len(self.residual_limit):
            _checks_vector(
                f"{prefix}.residual_limit",
                self.residual_limit,
                self.action_size,
                positive_entries=True,
            )
        if self.goal_noise_std is not None:
            _checks_vector(f"{prefix}.goal_noise_std", self.goal_noise_std, 3)
        _non_negative(f"{prefix}.start_above_goal", self.start_above_goal)
        if not isinstance(self.gmr_policy_path, str):
            raise TypeError(
                f"{prefix}.gmr_policy_path must be a string, got {self.gmr_policy_path!r}"
            )
        _checks_vector(f"{prefix}.gmr_step_limit", self.gmr_step_limit, 3, positive_entries=True)
        self.observation.validate(f"{prefix}.observation")
        self.termination.validate(f"{prefix}.termination")
        _number(f"{prefix}.success_reward", self.success_reward)
        _number(f"{prefix}.step_reward", self.step_reward)
        if self.failure_reward is not None:
            _number(f"{prefix}.failure_reward", self.failure_reward)
        if self.safety_stops not in SAFETY_STOPS:
            raise ValueError(f"{prefix}.safety_stops must be one of {SAFETY_STOPS}, "
                             f"got {self.safety_stops!r}")
        if self.failure_remaining_step_reward is not None:
            _number(f"{prefix}.failure_remaining_step_reward",
                    self.failure_remaining_step_reward)
            if self.safety_stops != "terminate":
                raise ValueError(
                    f"{prefix}.failure_remaining_step_reward needs safety_stops='terminate' "
                    f"(a truncation bootstraps the cut-off steps), got "
                    f"{self.safety_stops!r}")
        _seed(f"{prefix}.seed", self.seed)
        return self


@dataclass
class DiscreteEnvConfig:
    """Seed 000's five-action environment on the micro stage.

    The state s = [F_x, F_y, F_z, M_x, M_y, M_z, P_z] (contact wrench on the
    part in W, N and N·m; P_z the depth of the tip below the hole's top
    face, m) is rescaled linearly: s_scaled = s / state_scale.

    Attributes:
        scenario: scenario preset, YAML file or Scenario (seed 000: micro_peg).
        scenario_overrides: ``dotted.key=value`` assignments on the preset.
        policy_hz: action rate, Hz (one stage step per action).
        max_episode_steps: actions before the "time_limit" truncation.
        modulate: scale the insertion step by K = e^r (r: last reward).
        state_scale: divisor of each state entry (7 values, SI).
        inserted_force: F_z that ends an inserted episode, N (seed 000: 0.8).
        require_bottom_force: end "inserted" only once F_z exceeds
            ``inserted_force`` at depth (seed 000's wording, for a blind
            hole); False ends at ``insertion_depth`` (the shipped holes are
            through holes, which have no bottom to press on).
        force_limit: |f| that terminates with "force_limit", N.
        jam_steps: consecutive actions without depth progress while
            |f| > ``jam_force`` that terminate with "jammed" (0: off).
        jam_force: N.
        reward: one of :data:`ENV_REWARDS`; empty = seed 000's log-ratio
            reward (eq 8), which also sets the step modulation K = e^r.
        seed: default seed.
    """

    scenario: object = "micro_peg"
    scenario_overrides: list[str] = field(default_factory=list)
    policy_hz: float = 10.0
    max_episode_steps: int = 60
    modulate: bool = True
    state_scale: list[float] = field(
        default_factory=lambda: [0.5, 0.5, 2.0, 2e-3, 2e-3, 2e-3, 3e-3]
    )
    inserted_force: float = 0.8
    require_bottom_force: bool = False
    force_limit: float = 10.0
    jam_steps: int = 10
    jam_force: float = 2.0
    reward: str = ""
    seed: int = 0

    def validate(self, prefix: str = "env") -> "DiscreteEnvConfig":
        """Raise ValueError/TypeError naming the field; returns self."""
        _scenario(f"{prefix}.scenario", self.scenario)
        _overrides(f"{prefix}.scenario_overrides", self.scenario_overrides)
        _positive(f"{prefix}.policy_hz", self.policy_hz)
        _int_at_least(f"{prefix}.max_episode_steps", self.max_episode_steps, 1)
        for name in ("modulate", "require_bottom_force"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(
                    f"{prefix}.{name} must be true or false, got {getattr(self, name)!r}"
                )
        _checks_vector(f"{prefix}.state_scale", self.state_scale, 7, positive_entries=True)
        for name in ("inserted_force", "force_limit", "jam_force"):
            _positive(f"{prefix}.{name}", getattr(self, name))
        _int_at_least(f"{prefix}.jam_steps", self.jam_steps, 0)
        _reward(f"{prefix}.reward", self.reward)
        _seed(f"{prefix}.seed", self.seed)
        return self


@dataclass
class SkillEnvConfig:
    """Seed 003's skill-parameter environment (one step = one slide skill).

    Attributes:
        scenario: scenario preset, YAML file or Scenario (seed 003: peg_skill, arm).
        scenario_overrides: ``dotted.key=value`` assignments on the preset;
            default :data:`SKILL_SCENARIO_OVERRIDES`: no lateral pose-error draw
            (the start is drawn by ``start_*`` below; the preset's tilt error
            stays) and a plate of inscribed half width 0.1 m, wide enough that
            the whole K = 70 mm zone (plus the peg's radius) is plate surface.
        start_distance: planar distance of the nominal start of the peg tip
            from the *ideal* hole position, m (seed 003 Fig. 2: 45 mm).
        start_angle: direction of the nominal start seen from the ideal hole
            position, rad about +z_W from +x_W (seed 003 Fig. 2: 45°).
        start_jitter: half width of the uniform draw added to the nominal
            start per axis x and y, m (seed 003 §III-B: ±5 mm).
        action_set: "slide2" [ω, v_xy] or "slide4" [ω, v_xy, k, F_z]; each
            action entry in [−1, 1] maps linearly onto the SkillConfig range
            (ω ∈ [−π/4, π/4] rad, v_xy ∈ [2.5, 10] mm/s, k ∈ [1e-4, 1e-3]
            m/(N·s), F_z ∈ [1, 20] N).
        max_skills: slides per episode before the "time_limit" truncation
            (seed 003: N = 15).
        hole_offset: half width of the uniform draw of the true hole
            position around the ideal one, per axis x and y, m (±10 mm).
        sample_period: spacing of the force/position samples of the
            observation history, s; the history holds the samples at lags
            0, 4, 8, 12, 16 sample periods (seed 003 eq 5).
        join_after_found: once the slide finds the hole, run the push skill
            and terminate "inserted" on success or "jammed" if it stops
            short; False terminates "inserted" as soon as the hole is found.
        force_scale: N per unit of the observed forces.
        position_scale: m per unit of the observed positions (relative to
            the ideal hole position).
        reward: one of :data:`ENV_REWARDS`; empty = seed 003's distance reward.
        seed: default seed.
        force_noise_std: σ of the zero-mean Gaussian noise added to each force
            channel (f_x, f_y, f_z) of every wrench sample the skills and the
            observation see, N; a fresh draw per sample (``sample_period``);
            torques untouched. Seed 003 §IV-A: "a randomized component was
            added to the simulated force values from N(0 N, 0.2² N²)" (0.2).
            0 = off.
        joint_offset_std: σ of a per-episode (per reset) Gaussian offset of
            each joint position the arm controller receives, rad: seed 003
            §III-B's "joint position signals that the robot controller
            receives are randomized by adding a component ... N(0 rad,
            0.02² rad²) to model the positioning inaccuracies" read as a
            positioning inaccuracy (the controller's forward kinematics puts
            the tip elsewhere than it is; ~19 mm RMS in xy at 0.02 rad on
            the shipped arm). Default 0.02, the paper's σ. 0 = off.
        joint_noise_std: σ of a per-sample Gaussian draw added on top, rad
            (the "sensor noise" reading). Default 0. Fed into the impedance
            loop at the paper's 0.02 rad it trips the 50 N force limit
            (approach peaks 56–186 N on 8 reset seeds); s003's main reading
            feeds it to the skills only (``joint_noise_loop``). 0 = off.
        joint_noise_renewal: "sample": a fresh per-sample draw every
            ``sample_period``, held in between; "control": a fresh draw at
            every controller update (``scenario.control_period``).
        joint_noise_loop: where the per-sample draw goes: "impedance" (the
            arm controller's measured state and the believed pose) or
            "skills" (the believed pose only: the skills and the
            observation; the impedance controller receives q + the
            per-episode offset).
    """

    scenario: object = "peg_skill"
    scenario_overrides: list[str] = field(default_factory=lambda: list(SKILL_SCENARIO_OVERRIDES))
    start_distance: float = 45e-3
    start_angle: float = math.pi / 4
    start_jitter: float = 5e-3
    action_set: str = "slide2"
    max_skills: int = 15
    hole_offset: float = 10e-3
    sample_period: float = 0.01
    join_after_found: bool = False
    force_scale: float = 20.0
    position_scale: float = 0.02
    reward: str = ""
    seed: int = 0
    force_noise_std: float = 0.2
    joint_offset_std: float = 0.02
    joint_noise_std: float = 0.0
    joint_noise_renewal: str = "sample"
    joint_noise_loop: str = "impedance"

    @property
    def action_size(self) -> int:
        """2 for "slide2", 4 for "slide4"."""
        return 2 if self.action_set == "slide2" else 4

    def validate(self, prefix: str = "env") -> "SkillEnvConfig":
        """Raise ValueError/TypeError naming the field; returns self."""
        _scenario(f"{prefix}.scenario", self.scenario)
        _overrides(f"{prefix}.scenario_overrides", self.scenario_overrides)
        if self.action_set not in SKILL_ACTION_SETS:
            raise ValueError(
                f"{prefix}.action_set must be one of {SKILL_ACTION_SETS}, got {self.action_set!r}"
            )
        _int_at_least(f"{prefix}.max_skills", self.max_skills, 1)
        _non_negative(f"{prefix}.start_distance", self.start_distance)
        if not -math.pi <= _number(f"{prefix}.start_angle", self.start_angle) <= math.pi:
            raise ValueError(
                f"{prefix}.start_angle must be in [-pi, pi] rad, got {self.start_angle!r}"
            )
        _non_negative(f"{prefix}.start_jitter", self.start_jitter)
        _non_negative(f"{prefix}.hole_offset", self.hole_offset)
        _positive(f"{prefix}.sample_period", self.sample_period)
        if not isinstance(self.join_after_found, bool):
            raise TypeError(
                f"{prefix}.join_after_found must be true or false, got {self.join_after_found!r}"
            )
        for name in ("force_scale", "position_scale"):
            _positive(f"{prefix}.{name}", getattr(self, name))
        _reward(f"{prefix}.reward", self.reward)
        _seed(f"{prefix}.seed", self.seed)
        for name in ("force_noise_std", "joint_offset_std", "joint_noise_std"):
            _non_negative(f"{prefix}.{name}", getattr(self, name))
        for name, choices in (("joint_noise_renewal", JOINT_NOISE_RENEWALS),
                              ("joint_noise_loop", JOINT_NOISE_LOOPS)):
            if getattr(self, name) not in choices:
                raise ValueError(
                    f"{prefix}.{name} must be one of {choices}, got {getattr(self, name)!r}"
                )
        return self
