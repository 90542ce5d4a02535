"""Sensor, filter and observer configs for the estimation layer.

Plain dataclasses with ``validate()``; nothing here imports the rest of the
package. Units are SI: N, N·m, s, Hz, rad/s.

Defaults and where they come from:

- F/T sensor (seeds 000 and 001, ATI Nano43): force range ±18 N, force
  resolution 1/128 N; seed 003 adds Gaussian noise with σ = 0.2 N to simulated
  forces. The torque channels are not specified in the seeds; the defaults
  (±0.25 N·m range, 1/4000 N·m resolution, σ = 2e-3 N·m) are assumptions of
  the same relative size as the force channels of a Nano43-class sensor.
- Butterworth low-pass (seeds 000, 001 name the filter, not its parameters):
  order 2, cut-off 50 Hz at 1 kHz sampling is an assumption (group delay at DC
  ≈ 4.5 ms, well below the 10 ms lag budget of issue 4).
- Observers (seed 004: EKF-based contact-wrench observer at 1 kHz): the
  period defaults to the plant's own step (``period = 0``). The observers'
  momentum balance is the discrete plant's, exact only at its step; a 1 ms
  observer on the 2 ms shaft_bearing plant sees the held state change every
  other update and read 1.85 N of wrench in free motion (issue 24).
  Momentum observer K_O = 130/s (63 % lag ≈ 7 ms on the arm). EKF:
  measurement and momentum noise from the validation plant's noise levels
  (σ_τ = 0.02 N·m, σ_v = 1e-3 rad/s) and its 20-bit joint encoders
  (σ_q = 2π/2²⁰/√12 ≈ 1.7e-6 rad); the EKF also measures the joint positions.
  The wrench random walk σ_f = 10 N/√s, σ_m = 1.1 N·m/√s (lever 5 cm) and the
  joint floor 0.05 N·m/√s (joint friction is identified and subtracted) were
  swept on the validation run, seeds 0-4 (BENCHMARKS.md, Estimation): σ_f = 10
  keeps the EKF's 6 ms lag (momentum observer 7-8 ms, issue 4's limit 10 ms)
  with the insertion RMS error ≤ 94 % of 5 % of the peak on every seed. Without
  the positions the velocity noise seen through M(q) left the insertion RMS at
  0.94-1.03 × the 5 % limit at the same lag.
"""

import math
from dataclasses import dataclass, field

from precise_insert import checks

WRENCH_SOURCES = ("true", "sensed", "estimated")
_SENSOR_SWITCHES = (
    "saturation_enabled",
    "quantization_enabled",
    "noise_enabled",
    "bias_enabled",
    "drift_enabled",
    "latency_enabled",
)


@dataclass
class SensorConfig:
    """Six-axis force/torque sensor model (Drake order: torque then force).

    Attributes:
        period: sample period, s (1 kHz default).
        force_range: saturation limit of each force channel, ±N (seed 000: 18).
        torque_range: saturation limit of each torque channel, ±N·m (assumed).
        force_resolution: quantisation step of the force channels, N (1/128).
        torque_resolution: quantisation step of the torque channels, N·m.
        force_noise_std: white Gaussian noise σ per force channel, N (seed 003).
        torque_noise_std: white Gaussian noise σ per torque channel, N·m.
        bias: constant offset added to the wrench, 6 values, Drake order
            [τx, τy, τz, fx, fy, fz], N·m and N.
        drift_force_std: random-walk intensity of the force drift, N/√s (the
            drift's σ after t seconds is ``drift_force_std·√t``).
        drift_torque_std: random-walk intensity of the torque drift, N·m/√s.
        latency: delay of the measurement, s; rounded to a whole number of
            sample periods.
        saturation_enabled, quantization_enabled, noise_enabled, bias_enabled,
        drift_enabled, latency_enabled: switch each effect on or off.
    """

    period: float = 1e-3
    force_range: float = 18.0
    torque_range: float = 0.25
    force_resolution: float = 1.0 / 128.0
    torque_resolution: float = 1.0 / 4000.0
    force_noise_std: float = 0.2
    torque_noise_std: float = 2e-3
    bias: list[float] = field(default_factory=lambda: [0.0] * 6)
    drift_force_std: float = 0.01
    drift_torque_std: float = 1e-4
    latency: float = 1e-3
    saturation_enabled: bool = True
    quantization_enabled: bool = True
    noise_enabled: bool = True
    bias_enabled: bool = True
    drift_enabled: bool = True
    latency_enabled: bool = True

    def validate(self, prefix: str = "estimation.sensor") -> "SensorConfig":
        """Raise ValueError/TypeError naming the dotted field and its value."""
        checks.positive(f"{prefix}.period", self.period)
        for name in ("force_range", "torque_range", "force_resolution", "torque_resolution"):
            checks.positive(f"{prefix}.{name}", getattr(self, name))
        for name in (
            "force_noise_std",
            "torque_noise_std",
            "drift_force_std",
            "drift_torque_std",
            "latency",
        ):
            checks.non_negative(f"{prefix}.{name}", getattr(self, name))
        if not isinstance(self.bias, (list, tuple)) or len(self.bias) != 6:
            raise ValueError(f"{prefix}.bias must have 6 entries, got {self.bias!r}")
        for i, value in enumerate(self.bias):
            checks.number(f"{prefix}.bias[{i}]", value)
        for name in _SENSOR_SWITCHES:
            checks.boolean(f"{prefix}.{name}", getattr(self, name))
        return self

    @property
    def latency_steps(self) -> int:
        """Latency in whole sample periods (0 when latency is switched off)."""
        if not self.latency_enabled:
            return 0
        return int(round(self.latency / self.period))


@dataclass
class LowpassConfig:
    """Causal digital Butterworth low-pass filter.

    Attributes:
        order: filter order (1 to 12).
        cutoff_hz: -3 dB cut-off frequency, Hz; must lie below the Nyquist
            frequency 1/(2·period).
        period: sample period, s.
    """

    order: int = 2
    cutoff_hz: float = 50.0
    period: float = 1e-3

    def validate(self, prefix: str = "estimation.lowpass") -> "LowpassConfig":
        """Raise ValueError/TypeError naming the dotted field and its value."""
        if isinstance(self.order, bool) or not isinstance(self.order, int):
            raise TypeError(f"{prefix}.order must be an integer, got {self.order!r}")
        if not 1 <= self.order <= 12:
            raise ValueError(f"{prefix}.order must be in [1, 12], got {self.order!r}")
        checks.positive(f"{prefix}.period", self.period)
        checks.positive(f"{prefix}.cutoff_hz", self.cutoff_hz)
        nyquist = 0.5 / self.period
        if self.cutoff_hz >= nyquist:
            raise ValueError(
                f"{prefix}.cutoff_hz must be below the Nyquist frequency {nyquist!r} Hz "
                f"(period {self.period!r} s), got {self.cutoff_hz!r}"
            )
        return self


@dataclass
class ObserverConfig:
    """Momentum observer and EKF contact-wrench observer (seed 004).

    The EKF state is x = [p; τ_ext] (generalised momentum, N·m·s or N·s, and
    external joint torque, N·m or N), with τ_ext a random walk.

    Attributes:
        period: update period, s; 0 (default) = the plant's discrete step
            (seed 004: 1 kHz on a 1 ms plant). A non-zero period must be a
            whole multiple of the plant step (the observers' discrete model
            is exact at the plant step; see the module docstring).
        momentum_gain: K_O of the first-order momentum observer, 1/s; the
            estimate's time constant is 1/K_O.
        ekf_momentum_process_std: σ of the momentum model error per √s,
            N·m·s/√s (per-step variance ``std²·period``).
        ekf_torque_process_std: joint-space random-walk intensity of τ_ext,
            N·m/√s (per-step variance ``std²·period``), a floor for joint
            friction changes.
        ekf_force_process_std: random-walk intensity of the contact force on
            E, N/√s, mapped to joint torques through Jᵀ; larger is faster and
            noisier (the EKF's bandwidth knob).
        ekf_moment_process_std: the same for the contact moment, N·m/√s.
        ekf_measurement_std: floor σ_z of the momentum "measurement" M(q)·v
            noise, N·m·s (added to the velocity-noise term, keeps R definite).
        ekf_torque_noise_std: σ of the measured joint torque per sample, N·m
            (its integral over a step is momentum process noise).
        ekf_velocity_noise_std: σ of the measured joint velocity per sample,
            rad/s (seen through M(q) as momentum measurement noise).
        ekf_use_positions: also measure the joint positions: the state gains
            q (x = [p; τ_ext; q], q̇ = M(q)⁻¹·p; needs nq = nv). Positions
            constrain the integral of the velocity, so the momentum, and with
            it τ_ext, is known better at the same bandwidth.
        ekf_position_noise_std: σ of the measured joint position, rad (or m);
            default: a 20-bit joint encoder's quantisation 2π/2²⁰/√12.
        ekf_position_process_std: model-error intensity of the position
            prediction, rad/√s (per-step variance ``std²·period``).
        pinv_damping: λ of the damped pseudo-inverse that maps τ_ext to the
            wrench, F = (J·Jᵀ + λ²·I)⁻¹·J·τ_ext, in the units of J (m for the
            translational rows); bounds the wrench near singularities.
        friction_viscous: identified joint friction model the observers
            subtract, τ_f = −(b·v + f_c·tanh(v/v_s)): b per joint,
            N·m·s/rad (or N·s/m). Empty (default) = no friction model; else
            one entry per observed velocity (see
            :mod:`precise_insert.estimation.friction_id`).
        friction_coulomb: f_c per joint, N·m (or N); same length as
            ``friction_viscous``.
        friction_stribeck_velocity: v_s of the tanh, rad/s (or m/s).
    """

    period: float = 0.0
    momentum_gain: float = 130.0
    ekf_momentum_process_std: float = 1e-4
    ekf_torque_process_std: float = 0.05
    ekf_force_process_std: float = 10.0
    ekf_moment_process_std: float = 1.1
    ekf_measurement_std: float = 1e-5
    ekf_torque_noise_std: float = 0.02
    ekf_velocity_noise_std: float = 1e-3
    ekf_use_positions: bool = True
    ekf_position_noise_std: float = 2.0 * math.pi / 2**20 / math.sqrt(12.0)
    ekf_position_process_std: float = 1e-6
    pinv_damping: float = 1e-3
    friction_viscous: list[float] = field(default_factory=list)
    friction_coulomb: list[float] = field(default_factory=list)
    friction_stribeck_velocity: float = 0.01

    def validate(self, prefix: str = "estimation.observer") -> "ObserverConfig":
        """Raise ValueError/TypeError naming the dotted field and its value."""
        checks.non_negative(f"{prefix}.period", self.period)
        checks.positive(f"{prefix}.momentum_gain", self.momentum_gain)
        if self.period > 0:
            self.check_gain_at(self.period, prefix)
        checks.non_negative(f"{prefix}.ekf_momentum_process_std", self.ekf_momentum_process_std)
        checks.positive(f"{prefix}.ekf_torque_process_std", self.ekf_torque_process_std)
        checks.positive(f"{prefix}.ekf_measurement_std", self.ekf_measurement_std)
        checks.non_negative(f"{prefix}.ekf_force_process_std", self.ekf_force_process_std)
        checks.non_negative(f"{prefix}.ekf_moment_process_std", self.ekf_moment_process_std)
        checks.non_negative(f"{prefix}.ekf_torque_noise_std", self.ekf_torque_noise_std)
        checks.non_negative(f"{prefix}.ekf_velocity_noise_std", self.ekf_velocity_noise_std)
        checks.boolean(f"{prefix}.ekf_use_positions", self.ekf_use_positions)
        checks.positive(f"{prefix}.ekf_position_noise_std", self.ekf_position_noise_std)
        checks.non_negative(f"{prefix}.ekf_position_process_std", self.ekf_position_process_std)
        checks.non_negative(f"{prefix}.pinv_damping", self.pinv_damping)
        self._validate_friction(prefix)
        return self

    def check_gain_at(self, period: float, prefix: str = "estimation.observer") -> None:
        """Raise ValueError unless K_O·h < 1 at the update period h (s) the observer runs at."""
        if self.momentum_gain * period >= 1.0:
            raise ValueError(
                f"{prefix}.momentum_gain·period must be < 1 for a stable discrete observer, "
                f"got {self.momentum_gain!r}·{period!r}"
            )

    def _validate_friction(self, prefix: str) -> None:
        for name in ("friction_viscous", "friction_coulomb"):
            values = getattr(self, name)
            if not isinstance(values, (list, tuple)):
                raise TypeError(f"{prefix}.{name} must be a list of numbers, got {values!r}")
            for i, value in enumerate(values):
                checks.non_negative(f"{prefix}.{name}[{i}]", value)
        if len(self.friction_viscous) != len(self.friction_coulomb):
            raise ValueError(
                f"{prefix}.friction_viscous and {prefix}.friction_coulomb must have the same "
                f"length, got {self.friction_viscous!r} and {self.friction_coulomb!r}"
            )
        checks.positive(f"{prefix}.friction_stribeck_velocity", self.friction_stribeck_velocity)


@dataclass
class EstimationConfig:
    """Which wrench controllers and learners see, and how it is produced.

    Attributes:
        wrench_source: "true" (plant's contact wrench), "sensed" (F/T sensor
            model) or "estimated" (EKF observer, arm only).
        sensor: the F/T sensor model.
        lowpass: the Butterworth filter applied to the sensed wrench.
        observer: the momentum and EKF observers.
    """

    wrench_source: str = "true"
    sensor: SensorConfig = field(default_factory=SensorConfig)
    lowpass: LowpassConfig = field(default_factory=LowpassConfig)
    observer: ObserverConfig = field(default_factory=ObserverConfig)

    def validate(self) -> "EstimationConfig":
        """Raise ValueError/TypeError naming the dotted field and its value."""
        if self.wrench_source not in WRENCH_SOURCES:
            raise ValueError(
                f"estimation.wrench_source must be one of {WRENCH_SOURCES}, "
                f"got {self.wrench_source!r}"
            )
        self.sensor.validate("estimation.sensor")
        self.lowpass.validate("estimation.lowpass")
        self.observer.validate("estimation.observer")
        return self
