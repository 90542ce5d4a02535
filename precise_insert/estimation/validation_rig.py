"""Motion schedule and controller of the estimator validation run (validation only).

The run (times in s; heights z of the part frame E above the hole's top face
along z_W, m; x, y offsets of E from its start position in W, m):

1. ``free_motion``: E moves 10 mm along +x in the air (cosine blend, 0-0.4 s).
2. ``constant_contact``: from 0.5 s E is lowered onto the top face with a
   gentle approach (at most ``FAST_SPEED`` until ``SLOW_ZONE`` above the face,
   then ``SLOW_SPEED``) to a 0.5 mm impedance preload; at ``T_STEP`` a −15 N
   feed-forward force along z_W steps on (the constant part of seed 004's
   hybrid controller).
3. ``sliding``: pressing on, E slides 3 mm along +y.
4. ``insertion``: the force is ramped off, E is lifted back to its start
   height and moved to 0.4 mm off the hole axis (inside the chamfers), then
   the target descends at ``SLOW_SPEED`` from ``SLOW_ZONE`` above the face to
   ``INSERT_DEPTH`` below it, through the chamfer contact into the bore
   (lateral wall contact, friction, wedging on the start tilt), pushed by
   the impedance spring's stretch; once the target stops, the −15 N push
   ramps on over 0.2 s. A feed-forward force during the descent would
   accelerate the free arm ahead of its target (15 N / 2000 N/m = 7.5 mm of
   lead) and slam it into the chamfer or, after it slips past, into a jam.

Why gentle: the arm's reflected inertia along z_W is ≈ 14 kg at E. Hitting
the rigid bearing at speed v delivers an impulse ≈ Λ·v in about one plant
step, a force spike ≈ Λ·v/h (a 4 cm/s hit: > 100 N in one 1 ms sample). The
first version of this rig descended on a cosine blend with the push already
on and an under-damped impedance (ζ ≈ 0.2), and hit the chamfer at ≈ 40 mm/s
laterally and 42 mm/s axially (a 118-291 N single-sample spike, depending on
sub-step timing). This rig approaches at ``SLOW_SPEED`` (the built-in arm
strategy's 4 mm/s) with a critically damped impedance and the target
velocity fed forward; a touch-down at 4 mm/s still transfers ≈ 0.05 N·s in
one or two steps (≈ 25 N), which is the physics of a 14 kg reflected inertia.
"""

import math

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import Context, LeafSystem

FORCE_STEP = -15.0  # N along z_W
FAST_SPEED = 10e-3  # m/s, target speed away from the top face
SLOW_SPEED = 4e-3  # m/s, target speed within SLOW_ZONE of the top face
SLOW_ZONE = 1e-3  # m
ACCEL = 0.1  # m/s², target acceleration limit
PRELOAD = 0.5e-3  # m, press depth of the target below the top face
INSERT_DEPTH = 5e-3  # m, final target depth below the top face in the insertion
T_STEP = 1.1  # s, force step of the constant-contact phase
PHASES = {
    # name: (start, end, time of a force step or None), s
    "free_motion": (0.05, 0.5, None),
    "constant_contact": (T_STEP, 1.6, T_STEP),
    "sliding": (1.6, 2.0, None),
    "insertion": (2.5, 4.8, None),
}
DURATION = 4.8
_T_PRESS = 0.5
_T_LIFT = 2.0
_T_INSERT = 2.5
_DT = 1e-3


def _blend(t: np.ndarray, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """Cosine blend 0 → 1 over [t0, t1] and its time derivative (1/s)."""
    s = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    value = 0.5 - 0.5 * np.cos(np.pi * s)
    rate = np.where((s > 0) & (s < 1), 0.5 * np.pi * np.sin(np.pi * s) / (t1 - t0), 0.0)
    return value, rate


def _descent(z: np.ndarray, v: np.ndarray, k0: int, z_end: float) -> int:
    """Fill z[k0:], v[k0:] with a speed-limited descent to ``z_end``; returns the end index.

    Speed: ``FAST_SPEED`` above ``SLOW_ZONE``, ``SLOW_SPEED`` below it,
    changed at ``ACCEL``; braking starts early enough to enter the slow zone
    at ``SLOW_SPEED``.
    """
    speed, k = 0.0, k0
    brake = SLOW_ZONE + (FAST_SPEED**2 - SLOW_SPEED**2) / (2 * ACCEL)
    while z[k] > z_end and k + 1 < len(z):
        slow = z[k] <= brake
        cruise = SLOW_SPEED if slow else FAST_SPEED
        step = ACCEL * _DT
        speed = min(cruise, speed + step) if speed < cruise else max(cruise, speed - step)
        z[k + 1] = max(z_end, z[k] - speed * _DT)
        v[k + 1] = -speed if z[k + 1] > z_end else 0.0
        k += 1
    z[k:] = z[k]
    v[k:] = 0.0
    return k


def build_schedule(top_height: float, duration: float = DURATION) -> dict:
    """Tabulate the run on a 1 ms grid.

    Args:
        top_height: start height of E above the hole's top face, m (> SLOW_ZONE).
        duration: s.

    Returns:
        dict with ``t`` (N,) s; ``offset`` (3, N) desired offset of E from its
        start position in W, m; ``velocity`` (3, N) its rate, m/s; ``force``
        (N,) feed-forward force along z_W, N.
    """
    if not top_height > SLOW_ZONE:
        raise ValueError(f"top_height must exceed {SLOW_ZONE} m, got {top_height!r}")
    t = np.arange(0.0, duration + 2 * _DT, _DT)
    x1, vx1 = _blend(t, 0.0, 0.4)
    x2, vx2 = _blend(t, _T_LIFT + 0.15, _T_INSERT - 0.05)
    y1, vy1 = _blend(t, 1.6, 1.9)
    dx = 10e-3 * x1 + (0.4e-3 - 10e-3) * x2
    vx = 10e-3 * vx1 + (0.4e-3 - 10e-3) * vx2
    dy = 3e-3 * y1 - 3e-3 * x2
    vy = 3e-3 * vy1 - 3e-3 * vx2
    # Height above the top face: descend, hold, lift (cosine), descend again.
    z = np.full(t.size, float(top_height))
    vz = np.zeros(t.size)
    k_press = int(round(_T_PRESS / _DT))
    k_lift = int(round(_T_LIFT / _DT))
    k_insert = int(round(_T_INSERT / _DT))
    end = _descent(z, vz, k_press, -PRELOAD)
    if end >= k_lift - int(0.3 / _DT):
        raise ValueError("the press descent does not settle before the force step")
    lift, lift_rate = _blend(t, _T_LIFT, _T_LIFT + 0.15)
    z[k_lift:] = -PRELOAD + (top_height + PRELOAD) * lift[k_lift:]
    vz[k_lift:] = (top_height + PRELOAD) * lift_rate[k_lift:]
    end = _descent(z, vz, k_insert, -INSERT_DEPTH)
    if end >= t.size - 1:
        raise ValueError(f"duration {duration!r} s ends before the insertion descent")
    force = np.zeros(t.size)
    on = (t >= T_STEP - 1e-9).astype(float)  # a step at T_STEP
    off, _ = _blend(t, _T_LIFT - 0.02, _T_LIFT)
    force += FORCE_STEP * on * (1.0 - off)
    push, _ = _blend(t, t[end], t[end] + 0.2)  # in the bore (jammed or at depth)
    force += FORCE_STEP * push
    offset = np.vstack([dx, dy, z - top_height])
    return {"t": t, "offset": offset, "velocity": np.vstack([vx, vy, vz]), "force": force}


def impedance_damping(K: np.ndarray, Lambda: np.ndarray, ratio: float = 1.0) -> np.ndarray:
    """(6,) per-axis damping 2ζ√(K_i·Λ_ii) (N·m·s/rad, N·s/m) for stiffness K (6,)."""
    return 2.0 * ratio * np.sqrt(np.asarray(K) * np.diag(Lambda))


class ValidationController(LeafSystem):
    """τ = −τ_g + Jᵀ·(K·e + D·(V_des − V) + F_ff) − d_q·v, updated every period.

    .. pydrake_system::

        name: ValidationController
        input_ports:
        - robot_state_measured
        output_ports:
        - arm_torque_commanded

    ``robot_state_measured`` (2n): [q; v] of the arm (rad, rad/s);
    ``arm_torque_commanded`` (n): joint torques, N·m. e: pose error of E
    (axis-angle, rad; position, m, in W) against the schedule of
    :func:`build_schedule`; V: spatial velocity of E in W (Drake order).
    K = diag(50 N·m/rad ×3, 2000 N/m ×3); D critically damps K against the
    task-space inertia Λ = (J·M⁻¹·Jᵀ)⁻¹ at the start pose
    (:func:`impedance_damping`); d_q = 0.5 N·m·s/rad of joint damping.
    Check of the explicit actuation: D_i·h/Λ_ii = 2·√(K_i/Λ_ii)·h ≈ 0.03 at
    h = 1 ms for the shipped arm (0.06 at 2 ms, 0.15 at 5 ms); the rig runs
    at the scenario's control period over its plant step. The torque lives in the Context (discrete
    state, zero-order hold).
    """

    def __init__(
        self,
        *,
        plant,
        frame_E,
        robot_instance,
        X_WE0,
        top_height: float,
        period: float,
        duration: float = DURATION,
    ) -> None:
        """Args: the finalized plant, E, the arm instance, E's start pose, its
        height above the top face (m), the update period (s), the run length (s)."""
        super().__init__()
        self._plant, self._frame = plant, frame_E
        self._instance = robot_instance
        self._ctx = plant.CreateDefaultContext()
        self._X0 = X_WE0
        n = plant.num_velocities(robot_instance)
        self._n = n
        every_v = np.arange(plant.num_velocities(), dtype=float)
        self._v_index = plant.GetVelocitiesFromArray(robot_instance, every_v).astype(int)
        self._K = np.array([50.0] * 3 + [2000.0] * 3)
        q0 = plant.GetPositions(self._ctx, robot_instance)
        J, M = self._jacobian_and_mass(q0, np.zeros(n))
        Lambda = np.linalg.inv(J @ np.linalg.solve(M, J.T))
        self._D = impedance_damping(self._K, Lambda)
        self._schedule = build_schedule(top_height, duration)
        self._state = self.DeclareVectorInputPort("robot_state_measured", 2 * n)
        index = self.DeclareDiscreteState(n)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareStateOutputPort("arm_torque_commanded", index)

    @property
    def damping(self) -> np.ndarray:
        """(6,) task-space damping, Drake order, N·m·s/rad and N·s/m."""
        return self._D.copy()

    @property
    def schedule(self) -> dict:
        """The tabulated schedule (see :func:`build_schedule`)."""
        return {k: v.copy() for k, v in self._schedule.items()}

    def _jacobian_and_mass(self, q: np.ndarray, v: np.ndarray):
        plant, ctx = self._plant, self._ctx
        plant.SetPositions(ctx, self._instance, q)
        plant.SetVelocities(ctx, self._instance, v)
        world = plant.world_frame()
        J = plant.CalcJacobianSpatialVelocity(
            ctx, JacobianWrtVariable.kV, self._frame, np.zeros(3), world, world
        )
        M = plant.CalcMassMatrix(ctx)
        index = self._v_index
        return J[:, index], M[np.ix_(index, index)]

    def _update(self, context: Context, discrete_state) -> None:
        x = self._state.Eval(context)
        n, plant, ctx = self._n, self._plant, self._ctx
        J, _ = self._jacobian_and_mass(x[:n], x[n:])
        X_WE = plant.CalcRelativeTransform(ctx, plant.world_frame(), self._frame)
        s = self._schedule
        k = min(int(round(context.get_time() / _DT)), s["t"].size - 1)
        e_p = self._X0.translation() + s["offset"][:, k] - X_WE.translation()
        R_err = RotationMatrix(self._X0.rotation().matrix() @ X_WE.rotation().matrix().T)
        aa = R_err.ToAngleAxis()
        e_r = aa.axis() * aa.angle()
        V_des = np.concatenate([np.zeros(3), s["velocity"][:, k]])
        F = self._K * np.concatenate([e_r, e_p]) + self._D * (V_des - J @ x[n:])
        F[5] += s["force"][k]
        tau_g = plant.GetVelocitiesFromArray(
            self._instance, plant.CalcGravityGeneralizedForces(ctx)
        )
        tau = -tau_g + J.T @ F - 0.5 * x[n:]
        discrete_state.get_mutable_vector(0).SetFromVector(tau)


def speed_at_contacts(t: np.ndarray, truth: np.ndarray, V_WE: np.ndarray, threshold=0.5):
    """Speed of E (m/s) one sample before each onset of contact (|f| crossing ``threshold`` N).

    Args:
        t: (N,) s. truth: (6, N) true contact wrench. V_WE: (6, N) E's velocity.

    Returns:
        list of (time s, speed m/s, peak force N over the next 20 ms).
    """
    f = np.linalg.norm(truth[3:], axis=0)
    touching = f > threshold
    onsets = np.flatnonzero(touching[1:] & ~touching[:-1]) + 1
    out = []
    last = -math.inf
    for k in onsets:
        if t[k] - last < 0.05:  # chatter of one contact event
            continue
        last = t[k]
        window = (t >= t[k]) & (t < t[k] + 0.02)
        out.append((float(t[k]), float(np.linalg.norm(V_WE[3:, k - 1])), float(f[window].max())))
    return out
