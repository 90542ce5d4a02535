"""Causal digital Butterworth low-pass filter as a discrete Drake system."""

import copy

import numpy as np
from pydrake.systems.framework import BasicVector, Context, DiscreteValues, LeafSystem
from scipy import signal

from precise_insert.configs.estimation import LowpassConfig


def design_butterworth_sos(config: LowpassConfig) -> np.ndarray:
    """Second-order sections of the digital Butterworth low-pass of ``config``.

    Designed by ``scipy.signal.butter`` at the sample rate 1/period.

    Returns:
        (n_sections, 6) array [b0, b1, b2, 1, a1, a2] per section.
    """
    config.validate("lowpass")
    return signal.butter(
        config.order, config.cutoff_hz, btype="lowpass", output="sos", fs=1.0 / config.period
    )


class ButterworthLowpass(LeafSystem):
    """Filters each channel of a vector signal with a digital Butterworth low-pass.

    .. pydrake_system::

        name: ButterworthLowpass
        input_ports:
        - <name>_measured
        output_ports:
        - <name>_estimated

    The filter is the cascade of second-order sections from
    :func:`design_butterworth_sos`, run in transposed direct form II like
    ``scipy.signal.sosfilt``: it is causal (no zero-phase filtering). Every
    ``config.period`` the input is sampled (u_k) and the output sample y_k,
    which depends on u_0..u_k, is held on the output until the next sample.
    The discrete state holds the section states (n_sections·2·size values)
    followed by the held output (size values).
    """

    def __init__(
        self, config: LowpassConfig | None = None, *, size: int = 6, name: str = "wrench_sensor"
    ) -> None:
        """Build the filter.

        Args:
            config: order, cut-off (Hz) and period (s); validated, copied.
            size: number of channels filtered independently.
            name: quantity name of the ports (``<name>_measured`` in,
                ``<name>_estimated`` out).
        """
        super().__init__()
        config = copy.deepcopy(config) if config is not None else LowpassConfig()
        if not isinstance(config, LowpassConfig):
            raise TypeError(f"config must be a LowpassConfig, got {type(config).__name__}")
        if isinstance(size, bool) or not isinstance(size, int) or size < 1:
            raise ValueError(f"size must be a positive integer, got {size!r}")
        self._config = config
        self._sos = design_butterworth_sos(config)
        self._size = size
        self._n_sections = self._sos.shape[0]
        self._input = self.DeclareVectorInputPort(f"{name}_measured", size)
        self._state_index = self.DeclareDiscreteState(self._n_sections * 2 * size + size)
        self.DeclarePeriodicDiscreteUpdateEvent(config.period, 0.0, self._update)
        self._output = self.DeclareVectorOutputPort(
            f"{name}_estimated", size, self._calc_output, {self.xd_ticket()}
        )

    @property
    def sos(self) -> np.ndarray:
        """(n_sections, 6) second-order sections of the filter (a copy)."""
        return self._sos.copy()

    def filter_step(self, zi: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Advance the filter by one sample.

        Args:
            zi: (n_sections, 2, size) section states.
            u: (size,) input sample.

        Returns:
            (zf, y): new section states and the (size,) output sample.
        """
        x = np.array(u, dtype=float)
        zf = np.empty_like(zi)
        for s, (b0, b1, b2, _a0, a1, a2) in enumerate(self._sos):
            y = b0 * x + zi[s, 0]
            zf[s, 0] = b1 * x - a1 * y + zi[s, 1]
            zf[s, 1] = b2 * x - a2 * y
            x = y
        return zf, x

    def set_steady_state(self, context: Context, u0: np.ndarray) -> None:
        """Put the filter in the steady state of a constant input ``u0``.

        Uses ``scipy.signal.sosfilt_zi``; avoids the start-up transient when
        the signal starts far from zero (e.g. an untared sensor).

        Args:
            context: this system's context.
            u0: (size,) constant input.
        """
        u0 = np.asarray(u0, dtype=float)
        if u0.shape != (self._size,) or not np.all(np.isfinite(u0)):
            raise ValueError(f"u0 must be a finite {self._size}-vector, got {u0!r}")
        zi = signal.sosfilt_zi(self._sos)[:, :, None] * u0[None, None, :]
        context.SetDiscreteState(self._state_index, np.concatenate([zi.ravel(), u0]))

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        state = context.get_discrete_state(self._state_index).get_value()
        zi = state[: -self._size].reshape(self._n_sections, 2, self._size)
        u = np.asarray(self._input.Eval(context), dtype=float)
        if not np.all(np.isfinite(u)):
            return  # hold the filter and its output; never propagate NaN
        zf, y = self.filter_step(zi, u)
        discrete_state.get_mutable_vector(self._state_index).SetFromVector(
            np.concatenate([zf.ravel(), y])
        )

    def _calc_output(self, context: Context, output: BasicVector) -> None:
        state = context.get_discrete_state(self._state_index).get_value()
        output.SetFromVector(state[-self._size :])
