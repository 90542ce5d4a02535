"""Six-axis force/torque sensor model as a discrete Drake system."""

import copy

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem

from precise_insert.configs.estimation import SensorConfig
from precise_insert.estimation._common import (
    STREAM_SENSOR_DRIFT,
    STREAM_SENSOR_NOISE,
    check_seed,
    standard_normal,
)

_ENTRY = 13  # one delay-line entry: 6 wrench values, 6 saturation flags, invalid-input flag


class FTSensorModel(LeafSystem):
    """Samples a wrench like a real F/T sensor: bias, drift, noise, range, ADC, delay.

    .. pydrake_system::

        name: FTSensorModel
        input_ports:
        - wrench_sensor_true
        output_ports:
        - wrench_sensor_measured
        - sensor_status_measured

    ``wrench_sensor_true`` is the ideal 6-vector wrench in the sensor frame,
    Drake order [τx, τy, τz, fx, fy, fz] (N·m, N), e.g. the station's
    ``wrench_sensor_measured``. Every ``config.period`` the sensor takes one
    sample k of its input u_k and forms

        y_k = Q(sat(u_k + b + d_k + n_k)),   d_{k+1} = d_k + σ_d·√h·w_k,

    with b the constant bias, d the random-walk drift, n white Gaussian noise,
    sat the range clip (torque channels ±torque_range, force channels
    ±force_range) and Q rounding to the resolution. The sample appears on
    ``wrench_sensor_measured`` ``latency_steps`` periods later (zero-order hold
    in between). ``sensor_status_measured`` is a 7-vector: entries 0-5 are 1.0
    where that channel of the output sample was clipped by the range, entry 6
    is 1.0 when the input was not finite (the sensor then repeats its previous
    raw sample rather than emitting NaN).

    Random draws are a function of (seed, stream, step index) only, so the
    same seed gives the same output bitwise. The seed is a numeric parameter
    of the Context (one entry, an integer in [0, 2⁵³) stored exactly as a
    double), defaulting to the constructor's ``seed``: an environment draws a
    fresh one per episode with :meth:`set_seed` on its reset context, and a
    context restored from the default gets the default seed back. State (all
    in the Context's discrete state): group 0 the delay line, group 1 the
    drift, group 2 the step counter and group 3 the last valid raw input.
    """

    def __init__(self, config: SensorConfig | None = None, *, seed: int = 0) -> None:
        """Build the sensor.

        Args:
            config: sensor parameters; validated, copied, never mutated.
            seed: default seed of the noise and drift streams, an integer in
                [0, 2⁵³) (see :meth:`set_seed`).
        """
        super().__init__()
        config = copy.deepcopy(config) if config is not None else SensorConfig()
        if not isinstance(config, SensorConfig):
            raise TypeError(f"config must be a SensorConfig, got {type(config).__name__}")
        config.validate("sensor")
        self._config = config
        self._seed = _check_sensor_seed(seed)
        h = config.period
        self._range = np.array([config.torque_range] * 3 + [config.force_range] * 3)
        self._resolution = np.array([config.torque_resolution] * 3 + [config.force_resolution] * 3)
        self._noise_std = np.array([config.torque_noise_std] * 3 + [config.force_noise_std] * 3)
        self._drift_step_std = np.sqrt(h) * np.array(
            [config.drift_torque_std] * 3 + [config.drift_force_std] * 3
        )
        self._bias = np.asarray(config.bias, dtype=float)
        self._delay = config.latency_steps

        self._input = self.DeclareVectorInputPort("wrench_sensor_true", 6)
        self._buffer_index = self.DeclareDiscreteState((self._delay + 1) * _ENTRY)
        self._drift_index = self.DeclareDiscreteState(6)
        self._step_index = self.DeclareDiscreteState(1)
        self._last_input_index = self.DeclareDiscreteState(6)
        self._seed_index = self.DeclareNumericParameter(BasicVector([float(self._seed)]))
        self.DeclarePeriodicDiscreteUpdateEvent(h, 0.0, self._update)
        self._measured = self.DeclareVectorOutputPort(
            "wrench_sensor_measured",
            6,
            self._calc_wrench_sensor_measured,
            {self.xd_ticket()},
        )
        self._status = self.DeclareVectorOutputPort(
            "sensor_status_measured",
            7,
            self._calc_sensor_status_measured,
            {self.xd_ticket()},
        )

    @property
    def config(self) -> SensorConfig:
        """A copy of the sensor parameters."""
        return copy.deepcopy(self._config)

    @property
    def delay_steps(self) -> int:
        """Latency in sample periods."""
        return self._delay

    def set_seed(self, context: Context, seed: int) -> None:
        """Set the noise/drift seed parameter in this system's ``context``.

        Raises:
            TypeError/ValueError: ``seed`` not an integer in [0, 2⁵³), quoted.
        """
        value = float(_check_sensor_seed(seed))
        context.get_mutable_numeric_parameter(self._seed_index).SetAtIndex(0, value)

    def get_seed(self, context: Context) -> int:
        """The seed parameter in this system's ``context``."""
        return int(context.get_numeric_parameter(self._seed_index).GetAtIndex(0))

    def set_steady_state(self, context: Context, reading: np.ndarray) -> None:
        """Start as if the sensor had read ``reading`` for its whole delay line.

        Every delay-line entry holds ``reading`` with a clear status, and the
        last valid raw input is ``reading``; drift and step counter are kept.

        Args:
            context: this system's Context (``GetMyMutableContextFromRoot``).
            reading: (6,) wrench in S, Drake order [τ; f], N·m / N.
        """
        reading = np.asarray(reading, dtype=float)
        if reading.shape != (6,) or not np.all(np.isfinite(reading)):
            raise ValueError(f"reading must be 6 finite values, got {reading!r}")
        entry = np.concatenate([reading, np.zeros(_ENTRY - 6)])
        context.SetDiscreteState(self._buffer_index, np.tile(entry, self._delay + 1))
        context.SetDiscreteState(self._last_input_index, reading)

    def sample(
        self, raw: np.ndarray, drift: np.ndarray, step: int, seed: int | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """One sensor sample from a raw wrench (pure function of its arguments).

        Args:
            raw: (6,) true wrench, Drake order, N·m and N.
            drift: (6,) current drift, N·m and N.
            step: sample index (selects the noise draw).
            seed: the seed (default: the constructor's).

        Returns:
            (y, flags): (6,) sample and (6,) saturation flags (1.0 where clipped).
        """
        c = self._config
        y = np.array(raw, dtype=float)
        if c.bias_enabled:
            y += self._bias
        if c.drift_enabled:
            y += drift
        if c.noise_enabled:
            seed = self._seed if seed is None else seed
            y += self._noise_std * standard_normal(seed, STREAM_SENSOR_NOISE, step, 6)
        flags = np.zeros(6)
        if c.saturation_enabled:
            flags = (np.abs(y) > self._range).astype(float)
            y = np.clip(y, -self._range, self._range)
        if c.quantization_enabled:
            y = np.round(y / self._resolution) * self._resolution
        return y, flags

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        raw = np.array(self._input.Eval(context), dtype=float)
        step = int(context.get_discrete_state(self._step_index).GetAtIndex(0))
        seed = self.get_seed(context)
        drift = context.get_discrete_state(self._drift_index).CopyToVector()
        invalid = not np.all(np.isfinite(raw))
        if invalid:
            raw = context.get_discrete_state(self._last_input_index).CopyToVector()
        else:
            discrete_state.get_mutable_vector(self._last_input_index).SetFromVector(raw)
        y, flags = self.sample(raw, drift, step, seed)
        buffer = context.get_discrete_state(self._buffer_index).CopyToVector()
        buffer = np.concatenate([buffer[_ENTRY:], y, flags, [float(invalid)]])
        discrete_state.get_mutable_vector(self._buffer_index).SetFromVector(buffer)
        if self._config.drift_enabled:
            drift = drift + self._drift_step_std * standard_normal(
                seed, STREAM_SENSOR_DRIFT, step, 6
            )
            discrete_state.get_mutable_vector(self._drift_index).SetFromVector(drift)
        discrete_state.get_mutable_vector(self._step_index).SetAtIndex(0, step + 1)

    def _calc_wrench_sensor_measured(self, context: Context, output: BasicVector) -> None:
        buffer = context.get_discrete_state(self._buffer_index).get_value()
        output.SetFromVector(buffer[:6])

    def _calc_sensor_status_measured(self, context: Context, output: BasicVector) -> None:
        buffer = context.get_discrete_state(self._buffer_index).get_value()
        output.SetFromVector(buffer[6:_ENTRY])


#: Seeds are stored exactly in a double-valued parameter: [0, 2⁵³).
MAX_SEED = 2**53 - 1


def _check_sensor_seed(seed: object) -> int:
    value = check_seed(seed)
    if value > MAX_SEED:
        raise ValueError(f"seed must be at most 2**53 - 1 = {MAX_SEED}, got {seed!r}")
    return value
