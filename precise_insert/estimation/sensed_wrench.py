"""Contact wrench on the part from an F/T sensor reading, quasi-statically (weight removed)."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, Context, LeafSystem

__all__ = ["SensedContactWrench"]


class SensedContactWrench(LeafSystem):
    """Contact wrench on the part from a sensor reading, quasi-statically.

    .. pydrake_system::

        name: SensedContactWrench
        input_ports:
        - wrench_sensor_estimated
        - X_WE
        output_ports:
        - F_E_W_estimated

    ``wrench_sensor_estimated`` (6): the (filtered) wrench the part exerts on
    the sensor, about So, expressed in S, Drake order [τ; f] (N·m, N).
    ``X_WE``: abstract RigidTransform, the measured part pose.
    ``F_E_W_estimated`` (6): the contact spatial force on the part about Eo,
    expressed in W. With the part at rest (its inertia neglected), the sensor,
    gravity and contact wrenches on the part balance, so

        f_c = R_WS f_r − m g,
        τ_c = R_WS τ_r + (p_WSo − p_WEo) × R_WS f_r − (p_WCm − p_WEo) × m g.

    Args:
        X_SE: pose of E in S (the grasp).
        mass: part mass, kg.
        p_ECm: part centre of mass in E, m, (3,).
        gravity_W: gravity acceleration in W, m/s², (3,).
    """

    def __init__(
        self, *, X_SE: RigidTransform, mass: float, p_ECm: np.ndarray, gravity_W: np.ndarray
    ) -> None:
        super().__init__()
        if not (np.isfinite(mass) and mass > 0):
            raise ValueError(f"mass must be > 0 kg, got {mass!r}")
        self._X_ES = X_SE.inverse()
        self._weight = float(mass) * np.asarray(gravity_W, dtype=float)
        self._p_ECm = np.asarray(p_ECm, dtype=float)
        self._reading = self.DeclareVectorInputPort("wrench_sensor_estimated", 6)
        self._pose = self.DeclareAbstractInputPort("X_WE", AbstractValue.Make(RigidTransform()))
        self.DeclareVectorOutputPort("F_E_W_estimated", 6, self._calc_F_E_W_estimated)

    def contact_wrench(self, reading_S: np.ndarray, X_WE: RigidTransform) -> np.ndarray:
        """(6,) contact wrench about Eo in W from a (6,) reading in S (see class docstring)."""
        X_WS = X_WE @ self._X_ES
        R_WS = X_WS.rotation().matrix()
        tau_r, f_r = R_WS @ reading_S[:3], R_WS @ reading_S[3:]
        p_WEo = X_WE.translation()
        p_EoSo = X_WS.translation() - p_WEo
        p_EoCm = X_WE.rotation().matrix() @ self._p_ECm
        force = f_r - self._weight
        torque = tau_r + np.cross(p_EoSo, f_r) - np.cross(p_EoCm, self._weight)
        return np.concatenate([torque, force])

    def static_reading(self, X_WE: RigidTransform) -> np.ndarray:
        """(6,) reading in S of the part hanging free at rest at X_WE (zero contact).

        The inverse of :meth:`contact_wrench` at zero contact: f_r = m g and
        τ_r = (p_WCm − p_WSo) × m g, re-expressed in S.
        """
        X_WS = X_WE @ self._X_ES
        p_WCm = X_WE @ self._p_ECm
        torque_W = np.cross(p_WCm - X_WS.translation(), self._weight)
        R_SW = X_WS.rotation().matrix().T
        return np.concatenate([R_SW @ torque_W, R_SW @ self._weight])

    def _calc_F_E_W_estimated(self, context: Context, output: BasicVector) -> None:
        reading = np.asarray(self._reading.Eval(context), dtype=float)
        output.SetFromVector(self.contact_wrench(reading, self._pose.Eval(context)))
