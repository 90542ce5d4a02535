"""Contact-wrench estimation: F/T sensor model, Butterworth filter, observers.

Modules (import them directly; this package imports nothing at load time):

- :mod:`.ft_sensor`: :class:`FTSensorModel` (range, resolution, noise, bias,
  drift, latency; seeded).
- :mod:`.lowpass`: :class:`ButterworthLowpass` (scipy design, causal SOS).
- :mod:`.observers`: :class:`MomentumObserver`, :class:`EkfContactWrenchObserver`.
- :mod:`.dynamics`: the rigid-body terms and the damped pseudo-inverse of Jᵀ.
- :mod:`.plant_effects`: joint friction and measurement noise for validation.
- :mod:`.friction_id`, :mod:`.friction_calibration`: friction model, its
  least-squares identification and the free-motion calibration run.
- :mod:`.wrench_source`: :func:`add_wrench_source`, the contact wrench for a
  controller or an env from the scenario's ``estimation.wrench_source`` ("true",
  "sensed" = sensor → low-pass → :class:`.sensed_wrench.SensedContactWrench`,
  "estimated" = EKF), and :func:`reset_wrench_source` for an episode start.
- :mod:`.validation`: the phased arm run scored against ``F_E_W_true``.
"""
