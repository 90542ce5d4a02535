"""SkillEnv: seed 003's skill-parameter learning; one step = one slide skill.

Episode: on reset the true hole is offset from the ideal (nominal) hole
position by a uniform draw of ±``hole_offset`` per axis x, y; the peg tip
starts ``robot.standoff`` above the plate at the paper's start (seed 003
Fig. 2): ``start_distance`` = 45 mm from the *ideal* hole position in the
direction ``start_angle`` = 45° (about +z_W from +x_W), plus a uniform draw
of ±``start_jitter`` = ±5 mm per axis x, y (§III-B). The (not learned)
approach skill brings it onto the surface. Each step runs one slide skill of
:mod:`precise_insert.controllers.skills` through ``run_skill_sequence`` with
the agent's parameters until its monitors stop it (found, timeout, force).

ω (seed 003 eq 6, "the angle between its linear movement and the ideal
hole position"): the slide moves along the direction from the tip's
measured position at the skill's start to the ideal hole position, rotated
by ω about +z_W (counter-clockwise seen from above); ω = 0 slides straight
at the ideal hole. With the slide's 3.5 s timeout and v_xy ≤ 10 mm/s one
skill covers at most 35 mm, so from 45 mm the straight slide needs two.

Geometry: the hole is welded in the station, so the draw moves the ideal
position and the start pose instead of the hole; relative to the ideal hole
this is the paper's setup. The scenario's pose-error draw
(``scenario.pose_error``: x, y, tilt, yaw) is added on top of the start;
the default overrides zero its xy part (``SKILL_SCENARIO_OVERRIDES``) and
widen peg_skill's plate so that the K = 70 mm zone is plate surface (the
constructor checks that every start lies on the plate).
Each skill starts its reference from the pose commanded last, so the contact
force the impedance controller holds carries over between skills. All
observed positions are expressed relative to the ideal hole position, so
the observation carries no trace of the offset.

Action (Box [−1, 1]): "slide2" [ω, v_xy] or "slide4" [ω, v_xy, k, F_z],
mapped linearly onto ω ∈ [−π/4, π/4] rad, v_xy ∈ [2.5, 10] mm/s,
k ∈ [1e-4, 1e-3] m/(N·s), F_z ∈ [1, 20] N.

Observation (28, seed 003 eq 5): [p_ideal, ô_{t−i} for i in 0, 4, 8, 12, 16]
with ô = [F_xy, F_z, p_e]: the planar and axial contact force on the tip (N,
observed wrench plus the force noise, W) and the tip position the robot
believes (m; the forward kinematics of its noisy joint positions, see
Noise below), sampled every
``sample_period`` during the skills; p_ideal and p_e are relative to the
ideal hole position (so p_ideal is the zero vector, kept for the layout).
Forces are divided by ``force_scale``, positions by ``position_scale``.

Reward: ``rewards.distance_reward`` of the tip's planar distance to
the true hole centre after the skill (or another seed's by ``config.reward``).
Terminations: "inserted" when the slide finds the hole (seed 003's search-phase transition; with
``join_after_found`` a push skill must then reach ``success_depth``, else
"jammed"), "force_limit" from the skill monitor, "left_workspace" outside
the K = 70 mm zone. Truncations: "time_limit" after ``max_skills`` slides,
"simulator_failure".

Reset options: ``{"hole_offset": (dx, dy)}`` places the true hole at that
offset from the ideal position (m, each within ±``hole_offset``) instead of
the draw (the draw is still made, so the start is the same as without it):
evaluations on chosen offsets (seed 003 Table I's radius bins).

Info: reset gives ``hole_offset`` (true minus ideal hole position, x, y, m)
and ``approach_max_force`` (largest |f| contact force sample of the approach,
N, before the force noise); each step gives ``max_radial_force``, the largest
planar contact force sample of the skill before the force noise below, N
(seed 001's figure of merit, logged for every learner), and ``max_force``,
the largest |f|.

Noise (seed 003's two simulation randomisations, all three σ in the config):

- Force (§IV-A, "a randomized component was added to the simulated force
  values from N(0 N, 0.2² N²)"): every wrench sample the skills and the
  observation see gets independent N(0, ``force_noise_std``²) on f_x, f_y,
  f_z (expressed in W; an isotropic draw has the same law in the sensor
  frame). It is added here rather than by the F/T sensor model of
  :mod:`precise_insert.estimation` (``estimation.wrench_source`` "sensed",
  whose ``force_noise_std`` is also 0.2 N): that chain's 2nd-order 50 Hz
  Butterworth at 1 kHz leaves σ = 0.066 N of it (white noise filtered with
  scipy) and its ±18 N range would clip the slide's F_z ≤ 20 N. Skill-v0's
  scenario reads ``F_E_W_true`` (``estimation.wrench_source`` "true"), so
  that model is not in its loop.
- Joint positions (§III-B, "the joint position signals that the robot
  controller receives are randomized by adding a component to them from
  N(0 rad, 0.02² rad²) to model the positioning inaccuracies and the sensor
  noise of the robot"): an error δq on q (v untouched), the sum of a
  per-episode offset N(0, ``joint_offset_std``²) and a per-sample draw
  N(0, ``joint_noise_std``²), renewed every ``sample_period`` (10 ms) or, with
  ``joint_noise_renewal`` "control", at every controller update (5 ms) and
  held in between. The robot believes its tip is at the forward kinematics
  of q + δq: the skills' references and slide directions and the
  observation's p_e use that believed pose; the success monitors ("found",
  push "success"), the reward and the K zone use the true pose. Where the
  per-sample draw goes is ``joint_noise_loop``: "impedance" adds offset +
  draw to the arm controller's ``robot_state_measured``; "skills" gives the
  impedance controller q + offset only, so the draw enters the believed pose
  alone (what the skill layer and the observation read).
  Why the per-sample draw cannot go into the impedance loop (measured, see
  EXPERIMENTS.md s003 "Noise"): one 0.02 rad draw per joint moves the
  believed pose by 23.5 mm RMS (19.8 mm in xy) and 3.05° RMS; the impedance
  law turns that into 14 N RMS of force and 1.6 N·m RMS of torque (600 N/m,
  30 N·m/rad), and with the peg's rim on the plate the torque is reacted at
  its 19.5 mm radius, ≈ 82 N RMS of contact force, so the approach's 50 N
  limit trips (peaks 56–186 N). Renewing the draw at the controller's 5 ms
  rate does not help: in contact the plate reacts the torque statically,
  there is no inertia to average it. The paper's arm had no such loop (its
  joint velocities were written into MuJoCo directly, with a compliant
  flange-peg member), so the noise reached only its skill controller: that
  is the "skills" reading.
  The per-episode offset at 0.02 rad moves the believed tip by ~19 mm RMS
  in xy for a whole episode; the controller starts at rest where its
  impedance loop believes the tip is, so a constant offset commands no force.
  Defaults: the per-episode offset at 0.02 rad, no per-sample draw (s003
  sets its two readings explicitly, :data:`precise_insert.experiments.s003.NOISE_READINGS`).
- The draws come from a generator of their own, seeded with the reset seed
  (``reset(seed=s)``: same seed, same noise), so the hole offset and the
  start of an episode are the same with and without noise.
"""

import copy
import math
from collections import deque

import gymnasium as gym
import numpy as np
from pydrake.math import RigidTransform

from precise_insert.configs.envs import SkillEnvConfig
from precise_insert.controllers import wiring
from precise_insert.controllers.skills import SkillObservation, SkillSpec, run_skill_sequence
from precise_insert.envs._core import build_station_sim, load_env_scenario
from precise_insert.envs.episode import check_action
from precise_insert.envs.observation import SKILL_LAGS, SKILL_OBSERVATION_NAMES
from precise_insert.envs.reward_choice import chosen_reward, step_signals
from precise_insert.envs.spec import EpisodeLimitSpec
from precise_insert.rewards import distance_out_of_zone, distance_reward
from precise_insert.scenarios import sample_initial_pose_error
from precise_insert.station import initial_X_HE

LAGS = SKILL_LAGS
OBS_SIZE = 3 + 5 * len(LAGS)
_OBS_CLIP = 20.0
_RANGES = (
    ("slide_angle", -math.pi / 4, math.pi / 4),
    ("slide_speed", 2.5e-3, 10e-3),
    ("pd_factor", 1e-4, 1e-3),
    ("contact_force", 1.0, 20.0),
)


#: Second entry of the noise generator's seed (the first is the reset seed).
_NOISE_STREAM = 3003


class _SimulatorFailure(Exception):
    pass


def start_position(config: SkillEnvConfig, unit_draw: np.ndarray) -> np.ndarray:
    """Planar start of the peg tip relative to the ideal hole position, m, (2,).

    Args:
        config: the env config (``start_distance``, ``start_angle``, ``start_jitter``).
        unit_draw: (2,) uniform draw in [−1, 1] per axis x, y.

    Returns:
        start_distance·(cos a, sin a) + start_jitter·unit_draw.
    """
    a = config.start_angle
    nominal = config.start_distance * np.array([math.cos(a), math.sin(a)])
    return nominal + config.start_jitter * np.asarray(unit_draw, dtype=float)


def check_start_on_plate(config: SkillEnvConfig, scenario) -> None:
    """Raise ValueError if a start the config can draw leaves the peg off the plate.

    The farthest start from the true hole is start_distance + √2·(start_jitter +
    hole_offset + pose_error.position_xy); with the peg's radius it must lie
    within the plate's inscribed half width (else the approach finds no surface).
    """
    pe = scenario.pose_error
    lateral = pe.position_xy * (1.0 if pe.distribution == "uniform" else 3.0)
    reach = config.start_distance + math.sqrt(2.0) * (
        config.start_jitter + config.hole_offset + lateral
    )
    need = reach + scenario.peg.radius
    if need > scenario.hole.outer_half_width:
        raise ValueError(
            f"hole.outer_half_width {scenario.hole.outer_half_width!r} m is too small for the "
            f"skill env's start: the farthest start ({reach!r} m from the hole) plus the peg "
            f"radius needs {need!r} m (set hole.outer_half_width in env.scenario_overrides)"
        )


def skill_parameters(action: np.ndarray) -> dict:
    """SkillConfig overrides of an action in [−1, 1]^2 or [−1, 1]^4 (linear maps)."""
    out = {}
    for value, (name, lo, hi) in zip(action, _RANGES, strict=False):
        out[name] = float(lo + 0.5 * (float(value) + 1.0) * (hi - lo))
    return out


class SkillEnv(EpisodeLimitSpec, gym.Env):
    """Seed 003's slide-skill parameter environment (see module docstring).

    Args:
        config: SkillEnvConfig (copied, validated).
        render_mode: only None is supported.
    """

    metadata = {"render_modes": []}
    env_id = "precise_insert/Skill-v0"

    def __init__(self, config: SkillEnvConfig | None = None, *, render_mode=None) -> None:
        super().__init__()
        if config is not None and not isinstance(config, SkillEnvConfig):
            raise TypeError(f"config must be a SkillEnvConfig, got {type(config).__name__}")
        if render_mode is not None:
            raise ValueError(f"render_mode must be None, got {render_mode!r}")
        cfg = copy.deepcopy(config) if config is not None else SkillEnvConfig()
        self.config = cfg.validate()
        scenario = load_env_scenario(cfg.scenario, cfg.scenario_overrides)
        self.scenario = scenario
        check_start_on_plate(cfg, scenario)
        self._skills = scenario.controller.skills.validate()
        self._sim = build_station_sim(
            scenario=scenario, add_controller=wiring.add_impedance_with_state_error
        )
        plant = self._sim.handles.plant
        self._fk_context = plant.CreateDefaultContext()
        self._nq = plant.num_positions(self._sim.handles.robot_instance)
        self._nv = plant.num_velocities(self._sim.handles.robot_instance)
        self._q_offset = np.zeros(self._nq)
        self._q_error = np.zeros(self._nq)
        self._noise_rng = np.random.default_rng([cfg.seed, _NOISE_STREAM])
        ratio = cfg.sample_period / scenario.control_period
        self._controls_per_sample = max(1, round(ratio))
        self._control_period = scenario.control_period
        self._period = self._controls_per_sample * scenario.control_period
        self._renew_per_control = cfg.joint_noise_std > 0 and cfg.joint_noise_renewal == "control"
        self._max_force = 0.0
        self._p_WH = self._sim.handles.X_WH.translation().copy()
        self._R_WH = self._sim.handles.X_WH.rotation()
        self._p_ideal = self._p_WH.copy()
        self._samples: deque[np.ndarray] = deque(maxlen=LAGS[-1] + 1)
        self._obs = None
        self.observation_space = gym.spaces.Box(-_OBS_CLIP, _OBS_CLIP, (OBS_SIZE,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (cfg.action_size,), np.float32)
        self._steps = 0
        self._needs_reset = True
        self._last = np.zeros(OBS_SIZE, np.float32)
        self._X_cmd = RigidTransform()
        self.np_random, _ = gym.utils.seeding.np_random(cfg.seed)
        self._reward_fn = chosen_reward(cfg.reward, "distance")
        self._prev_depth = 0.0
        self._set_default_spec(config=self.config)

    def episode_limit(self) -> int:
        """``config.max_skills``."""
        return self.config.max_skills

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Name of each observation entry (before scaling), seed 003 eq 5."""
        return SKILL_OBSERVATION_NAMES

    @property
    def sim(self):
        """The StationSim behind this env."""
        return self._sim

    @property
    def hole_offset(self) -> np.ndarray:
        """(2,) true hole position minus the ideal one in x, y of this episode, m."""
        return (self._p_WH - self._p_ideal)[:2].copy()

    @property
    def joint_error(self) -> np.ndarray:
        """(nq,) error the arm controller adds to the robot's joint positions now, rad."""
        return self._q_error.copy()

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """New hole offset, the paper's start (45 mm at 45° from the ideal hole), approach."""
        super().reset(seed=seed)
        cfg = self.config
        if seed is not None:
            self._noise_rng = np.random.default_rng([int(seed), _NOISE_STREAM])
        offset = self.np_random.uniform(-1.0, 1.0, 2) * cfg.hole_offset
        if options and options.get("hole_offset") is not None:
            offset = self._given_offset(options["hole_offset"])  # the draw above is still made
        self._p_ideal = self._p_WH - np.array([offset[0], offset[1], 0.0])
        # Start (seed 003 Fig. 2): start_distance from the ideal hole at
        # start_angle, ± start_jitter per axis; the scenario's pose error on top.
        p_start = start_position(cfg, self.np_random.uniform(-1.0, 1.0, 2))
        error = sample_initial_pose_error(self.scenario.pose_error, self.np_random)
        p_HE = p_start - offset  # tip start relative to the true hole, m
        start = RigidTransform([p_HE[0], p_HE[1], 0.0]) @ initial_X_HE(self.scenario, error)
        sim = self._sim
        q0, _ = sim.sample_q0(self.np_random, X_HE=start)
        sim.reset(q0)
        self._q_offset = self._noise_rng.normal(0.0, 1.0, self._nq) * cfg.joint_offset_std
        self._draw_joint_error()
        # the controller starts at rest where its impedance loop believes the tip is
        # (FK of the q it receives: with joint_noise_loop "skills", q + the offset only)
        self._X_cmd = self._impedance_X_WE() if self._joint_noisy() else RigidTransform(sim.X_WE())
        sim.fix("X_WE_desired", self._X_cmd)
        sim.simulator.Initialize()
        self._samples.clear()
        self._max_radial_force = self._max_force = 0.0
        self._steps, self._needs_reset = 0, False
        info = {"hole_offset": self.hole_offset}
        try:
            report = self._run([SkillSpec("approach")])
            info["approach_outcome"] = report.outcome
        except _SimulatorFailure as err:
            info["approach_outcome"] = f"simulator_failure: {err}"
        info["approach_max_force"] = self._max_force
        self._last = self._observation()
        self._prev_depth = sim.depth()
        return self._last, info

    def step(self, action):
        """Run one slide skill with the agent's parameters."""
        if self._needs_reset:
            raise RuntimeError("SkillEnv.step called before reset() or after the episode ended")
        params = skill_parameters(check_action(action, self.action_space.shape[0]))
        self._steps += 1
        self._max_radial_force = self._max_force = 0.0
        info = {"skill_parameters": params}
        try:
            report = self._run([SkillSpec("slide", params)])
            outcome = report.outcome
            if outcome == "found" and self.config.join_after_found:
                outcome = self._run([SkillSpec("push")]).outcome
                outcome = (
                    "found"
                    if outcome == "success"
                    else ("jammed" if outcome == "timeout" else outcome)
                )
        except _SimulatorFailure as err:
            self._needs_reset = True
            info.update(truncation_reason="simulator_failure", error=str(err), is_success=False)
            return self._last, -1.0, False, True, info
        d_xy = float(np.hypot(*(self._sim.X_WE().translation() - self._p_WH)[:2]))
        reason = {"found": "inserted", "force_limit": "force_limit", "jammed": "jammed"}.get(
            outcome
        )
        if reason is None and bool(distance_out_of_zone(d_xy)):
            reason = "left_workspace"
        if self._reward_fn is None:
            reward = float(distance_reward(d_xy))
        else:
            depth = self._sim.depth()
            signals = step_signals(
                self._sim,
                success=reason == "inserted",
                steps=self._steps,
                d_z=depth - self._prev_depth,
            )
            reward = float(self._reward_fn(signals))
        self._prev_depth = self._sim.depth()
        terminated = reason is not None
        truncated = not terminated and self._steps >= self.config.max_skills
        self._last = self._observation()
        info.update(
            skill_outcome=outcome,
            d_xy=d_xy,
            is_success=reason == "inserted",
            max_radial_force=self._max_radial_force,
            max_force=self._max_force,
            allocation_fallbacks=self._allocation_fallbacks(),
        )
        if terminated:
            info["termination_reason"] = reason
        if truncated:
            info["truncation_reason"] = "time_limit"
        self._needs_reset = terminated or truncated
        return self._last, reward, terminated, truncated, info

    # ----------------------------------------------------------------- helpers
    def _given_offset(self, value) -> np.ndarray:
        """``options["hole_offset"]`` checked: finite (2,), each |entry| ≤ hole_offset, m."""
        offset = np.asarray(value, dtype=float).reshape(-1)
        bound = self.config.hole_offset
        if offset.shape != (2,) or not np.all(np.isfinite(offset)):
            raise ValueError(f"options['hole_offset'] must be 2 finite numbers (m), got {value!r}")
        if np.any(np.abs(offset) > bound + 1e-12):
            raise ValueError(
                f"options['hole_offset'] must lie within ±env.hole_offset = {bound!r} m per "
                f"axis, got {value!r}"
            )
        return offset

    def _run(self, specs: list[SkillSpec]):
        reports = run_skill_sequence(
            specs, self._skills, self._advance, self._observe(), X_commanded=self._X_cmd
        )
        return reports[-1]

    def _allocation_fallbacks(self) -> int:
        """Control updates of this episode whose OSQP allocation failed (clipped instead)."""
        return int(self._sim.eval(self._sim.controller.GetOutputPort("allocation_failed"))[1])

    def _advance(self, X_WE_desired: RigidTransform) -> SkillObservation:
        sim = self._sim
        self._X_cmd = RigidTransform(X_WE_desired)
        sim.fix("X_WE_desired", self._X_cmd)
        if self._renew_per_control:
            # a fresh joint-noise draw for every controller update of the sample period
            for _ in range(self._controls_per_sample):
                self._draw_joint_error()
                failure = sim.advance(self._control_period)
                if failure is not None:
                    raise _SimulatorFailure(failure)
        else:
            failure = sim.advance(self._period)
            if failure is not None:
                raise _SimulatorFailure(failure)
        return self._observe()

    def _joint_noisy(self) -> bool:
        return self.config.joint_noise_std > 0 or self.config.joint_offset_std > 0

    def _draw_joint_error(self) -> None:
        """New per-sample joint noise; fix the controller's state error [δq; 0].

        ``joint_noise_loop`` "impedance": the impedance controller receives
        offset + noise; "skills": it receives the offset only and the noise
        enters the believed pose alone (what the skills and the observation read).
        """
        noise = self._noise_rng.normal(0.0, 1.0, self._nq) * self.config.joint_noise_std
        self._q_error = self._q_offset + noise
        fed = self._q_error if self.config.joint_noise_loop == "impedance" else self._q_offset
        self._sim.fix(wiring.STATE_ERROR_INPUT, np.concatenate([fed, np.zeros(self._nv)]))

    def _impedance_X_WE(self) -> RigidTransform:
        """Pose of E the impedance loop believes now: FK of the q it receives."""
        if self.config.joint_noise_loop == "impedance":
            return self.believed_X_WE()
        h = self._sim.handles
        plant = h.plant
        q = plant.GetPositions(plant.GetMyContextFromRoot(self._sim.context), h.robot_instance)
        plant.SetPositions(self._fk_context, h.robot_instance, q + self._q_offset)
        return plant.CalcRelativeTransform(self._fk_context, plant.world_frame(), h.frame_E)

    def believed_X_WE(self) -> RigidTransform:
        """Pose of E the robot believes now: forward kinematics of q + :attr:`joint_error`
        (a copy)."""
        h = self._sim.handles
        plant = h.plant
        q = plant.GetPositions(plant.GetMyContextFromRoot(self._sim.context), h.robot_instance)
        plant.SetPositions(self._fk_context, h.robot_instance, q + self._q_error)
        return plant.CalcRelativeTransform(self._fk_context, plant.world_frame(), h.frame_E)

    def _observe(self) -> SkillObservation:
        """One sample: new joint noise, believed pose, wrench + force noise (see module doc)."""
        sim, cfg = self._sim, self.config
        X_true, F = RigidTransform(sim.X_WE()), sim.F_observed()  # copy: X_WE() aliases a cache
        self._max_radial_force = max(self._max_radial_force, math.hypot(F[3], F[4]))
        self._max_force = max(self._max_force, float(np.linalg.norm(F[3:])))
        if cfg.joint_noise_std > 0 and not self._renew_per_control:
            self._draw_joint_error()
        X_WE = self.believed_X_WE() if self._joint_noisy() else X_true
        if cfg.force_noise_std > 0:
            F = F.copy()
            F[3:] += self._noise_rng.normal(0.0, 1.0, 3) * cfg.force_noise_std
        p_rel = X_WE.translation() - self._p_ideal
        self._samples.append(np.array([math.hypot(F[3], F[4]), F[5], *p_rel]))
        return SkillObservation(
            t=sim.time,
            X_WE=X_WE,
            F_E_W=F,
            p_WH=self._p_WH,
            p_WH_ideal=self._p_ideal,
            X_WE_true=X_true,
        )

    def _observation(self) -> np.ndarray:
        cfg = self.config
        samples = list(self._samples)
        scale = np.array([cfg.force_scale] * 2 + [cfg.position_scale] * 3)
        parts = [np.zeros(3)]
        for lag in LAGS:
            parts.append(samples[max(0, len(samples) - 1 - lag)] / scale)
        obs = np.concatenate(parts)
        if not np.all(np.isfinite(obs)):
            raise FloatingPointError(f"non-finite observation {obs!r}")
        return np.clip(obs, -_OBS_CLIP, _OBS_CLIP).astype(np.float32)
