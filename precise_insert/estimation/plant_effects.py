"""Effects added to the simulated plant so that the observers have real work to do.

- :class:`JointFriction`: viscous + smoothed Coulomb friction on every joint,
  applied through the plant's ``applied_generalized_force`` input. The
  observers' model does not contain it, so it shows up in τ_ext exactly as
  unmodelled friction does on a real arm.
- :class:`AdditiveNoise`: seeded white Gaussian noise on a vector signal,
  sampled and held at a period, optionally quantised per channel
  (joint-torque and joint-velocity measurement noise, joint-encoder
  quantisation of the positions).
- :class:`Disturbances` and :func:`add_arm_disturbances`: both, wired into a
  station diagram the way the validation and the friction calibration use them.
"""

from dataclasses import dataclass

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiagramBuilder, LeafSystem, OutputPort

from precise_insert.estimation._common import (
    STREAM_ADDITIVE_NOISE,
    as_vector,
    check_period,
    check_seed,
    standard_normal,
)
from precise_insert.estimation.friction_id import friction_torque


class JointFriction(LeafSystem):
    """Joint friction τ_f = −(b·v + f_c·tanh(v / v_s)), per joint.

    .. pydrake_system::

        name: JointFriction
        input_ports:
        - robot_state_true
        output_ports:
        - friction_torque_true

    The tanh makes the Coulomb term smooth: below |v| ≈ v_s it acts like a
    viscous damper of slope f_c/v_s. Check (b + f_c/v_s)·h/I ≪ 1 for the
    plant's step h and the smallest joint inertia I (Drake applies this force
    explicitly). Stateless: the output is a function of the input only.
    """

    def __init__(
        self, *, num_positions: int, viscous, coulomb, stribeck_velocity: float = 0.01
    ) -> None:
        """Build the friction model.

        Args:
            num_positions: nq; the input is [q; v] with nv = len(viscous).
            viscous: b per joint, (nv,) or scalar, N·m·s/rad.
            coulomb: f_c per joint, (nv,) or scalar, N·m.
            stribeck_velocity: v_s, rad/s, > 0.
        """
        super().__init__()
        nv = np.size(viscous) if np.ndim(viscous) else np.size(coulomb)
        self._b = as_vector(viscous, nv, "viscous")
        self._fc = as_vector(coulomb, nv, "coulomb")
        if np.any(self._b < 0) or np.any(self._fc < 0):
            raise ValueError(f"friction must be >= 0, got viscous {viscous!r}, coulomb {coulomb!r}")
        if not (isinstance(stribeck_velocity, (int, float)) and 0 < stribeck_velocity < np.inf):
            raise ValueError(
                f"stribeck_velocity must be a finite speed > 0 rad/s, got {stribeck_velocity!r}"
            )
        self._vs = float(stribeck_velocity)
        ok = isinstance(num_positions, (int, np.integer)) and not isinstance(num_positions, bool)
        if not ok or num_positions < 0 or nv < 1:
            raise ValueError(
                f"num_positions must be an integer and viscous/coulomb name >= 1 joint, got "
                f"num_positions {num_positions!r}, viscous {viscous!r}, coulomb {coulomb!r}"
            )
        self._nq = int(num_positions)
        self._nv = nv
        self.DeclareVectorInputPort("robot_state_true", self._nq + nv)
        self.DeclareVectorOutputPort("friction_torque_true", nv, self._calc_friction_torque_true)

    def torque(self, v: np.ndarray) -> np.ndarray:
        """(nv,) friction torque, N·m, at joint velocities v (rad/s)."""
        return friction_torque(v, self._b, self._fc, self._vs)

    def _calc_friction_torque_true(self, context: Context, output: BasicVector) -> None:
        x = self.get_input_port().Eval(context)
        output.SetFromVector(self.torque(np.asarray(x[self._nq :])))


class AdditiveNoise(LeafSystem):
    """y(t) = Δ ⊙ round((u(t) + σ ⊙ n_k) / Δ), k = ⌊t / period⌋, n_k ~ N(0, I).

    Channels with Δ = 0 are not quantised (y = u + σ ⊙ n_k).

    .. pydrake_system::

        name: AdditiveNoise
        input_ports:
        - <name>_true
        output_ports:
        - <name>_measured

    Direct feedthrough without delay: the noise sample changes every period
    and is a function of (seed, k) only, so the same seed gives the same
    signal bitwise and the system needs no state.
    """

    def __init__(
        self,
        *,
        std,
        period: float,
        seed: int,
        stream: int = 0,
        name: str = "signal",
        resolution=None,
    ) -> None:
        """Build the noise source.

        Args:
            std: σ per channel, (size,), in the signal's unit; zeros allowed.
            period: noise sample period, s.
            seed: seed of the draws.
            stream: index that makes two noise sources with one seed independent.
            name: quantity name of the ports.
            resolution: quantisation step Δ per channel, (size,) or scalar, in
                the signal's unit, >= 0 (0 or None: not quantised).
        """
        super().__init__()
        std = np.asarray(std, dtype=float)
        if std.ndim != 1 or std.size == 0:
            raise ValueError(f"std must be a non-empty vector, got {std!r}")
        self._std = as_vector(std, std.size, "std")
        if np.any(self._std < 0):
            raise ValueError(f"std must be >= 0, got {std!r}")
        self._seed = check_seed(seed)
        self._stream = 1000 * STREAM_ADDITIVE_NOISE + check_seed(stream, "stream")
        self._period = check_period(period)
        self._size = self._std.size
        step = 0.0 if resolution is None else resolution
        self._step = as_vector(step, self._size, "resolution")
        if np.any(self._step < 0):
            raise ValueError(f"resolution must be >= 0, got {resolution!r}")
        self._input = self.DeclareVectorInputPort(f"{name}_true", self._size)
        self.DeclareVectorOutputPort(f"{name}_measured", self._size, self._calc_measured)

    def _calc_measured(self, context: Context, output: BasicVector) -> None:
        step = int(np.floor(context.get_time() / self._period + 1e-6))
        u = np.asarray(self._input.Eval(context), dtype=float)
        noise = self._std * standard_normal(self._seed, self._stream, step, self._size)
        y = u + noise
        quantised = self._step > 0
        if np.any(quantised):
            step = self._step[quantised]
            y[quantised] = step * np.round(y[quantised] / step)
        output.SetFromVector(y)


@dataclass
class Disturbances:
    """Unmodelled effects on the simulated arm (SI units)."""

    viscous: float = 0.05  # N·m·s/rad, every joint
    coulomb: float = 0.1  # N·m, every joint
    stribeck_velocity: float = 0.01  # rad/s
    torque_noise_std: float = 0.02  # N·m
    velocity_noise_std: float = 1e-3  # rad/s
    # Joint encoders: 20-bit absolute encoder on the joint output (2π/2²⁰ ≈ 6.0e-6
    # rad, the class of e.g. a 7-DOF torque-controlled arm's joint-side encoders),
    # plus white noise for interpolation error; q was perfect before.
    position_resolution: float = 2.0 * np.pi / 2**20  # rad
    position_noise_std: float = 0.0  # rad


def add_arm_disturbances(
    *,
    builder: DiagramBuilder,
    plant,
    state: OutputPort,
    torque: OutputPort,
    num_joints: int,
    disturbances: Disturbances,
    period: float,
    seed: int,
    stream_offset: int = 0,
) -> tuple[OutputPort, OutputPort]:
    """Add joint friction to the plant and noise to the measured state and torque.

    The measured positions are quantised with ``position_resolution`` (after
    ``position_noise_std``), the measured velocities and torques get white noise.

    Args:
        builder: the diagram builder holding ``plant``.
        plant: the station's plant; friction goes to its
            ``applied_generalized_force`` input (all its velocities are the arm's).
        state: the arm's true [q; v] port (rad, rad/s).
        torque: the commanded joint torque port (N·m).
        num_joints: n (arm joints).
        disturbances: friction and noise levels.
        period: noise sample period, s.
        seed: seed of the noise.
        stream_offset: added to the noise streams (1, 2) so that two runs with
            one seed (calibration, validation) draw independent noise.

    Returns:
        (robot_state_measured, joint_torque_measured) noisy ports.
    """
    n, dist = num_joints, disturbances
    friction = builder.AddSystem(
        JointFriction(
            num_positions=n,
            viscous=[dist.viscous] * n,
            coulomb=[dist.coulomb] * n,
            stribeck_velocity=dist.stribeck_velocity,
        )
    )
    builder.Connect(state, friction.get_input_port())
    builder.Connect(friction.get_output_port(), plant.get_applied_generalized_force_input_port())
    torque_noise = builder.AddSystem(
        AdditiveNoise(
            std=[dist.torque_noise_std] * n,
            period=period,
            seed=seed,
            stream=1 + stream_offset,
            name="joint_torque",
        )
    )
    state_noise = builder.AddSystem(
        AdditiveNoise(
            std=[dist.position_noise_std] * n + [dist.velocity_noise_std] * n,
            period=period,
            seed=seed,
            stream=2 + stream_offset,
            name="robot_state",
            resolution=[dist.position_resolution] * n + [0.0] * n,
        )
    )
    builder.Connect(torque, torque_noise.get_input_port())
    builder.Connect(state, state_noise.get_input_port())
    return state_noise.get_output_port(), torque_noise.get_output_port()
