"""Discrete linearisation of the shipped controllers' update laws.

Each controller is reduced to the discrete LTI law that its periodic update
implements about the equilibrium, in deviation variables:

    u_k   = C ξ_k + D r_k          (the command computed at t_k, N·m or m/rad)
    ξ_k+1 = A ξ_k + B r_k          (internal state: hybrid integral, admittance state)

with r_k = [x_k (2n: q, v, sampled); F_k (measured world-z force on Eo, N);
references]. The arm controllers are differentiated through their own Drake
discrete update (``EvalUniquePeriodicDiscreteUpdate``) by central differences,
so the law analysed is the one that runs; torque and rate limits are lifted
and allocation is "clip" (inactive limits), and the modal damping is
recomputed at every update. The stage admittance is differentiated through
its reference step :func:`~.admittance.admittance_step`, which follows
``gains.discretization`` (semi-implicit, exact ZOH or backward Euler), so the
law analysed is the one the controller runs (the command quantisation is
left out: it is a nonlinearity of 1 µm / 0.02°; so is the speed clamp).
"""

import dataclasses
from dataclasses import dataclass

import numpy as np
from pydrake.math import RigidTransform

from precise_insert.configs.controllers import AdmittanceGains, HybridGains, ImpedanceGains
from precise_insert.controllers.admittance import admittance_step
from precise_insert.controllers.analysis_model import AnalysisModel, LinearPlant
from precise_insert.controllers.hybrid import HybridForceImpedanceController
from precise_insert.controllers.impedance import CartesianImpedanceController

_EPS = {"x": 1e-6, "F": 1e-3, "xi": 1e-3, "z_des": 1e-6, "f_ref": 1e-3}


@dataclass
class LinearController:
    """u = C ξ + D r, ξ⁺ = A ξ + B r (deviation variables), see the module docstring.

    Attributes:
        A, B, C, D: matrices; ξ has ``len(state_names)`` entries, r has
            ``len(input_names)``, u has n entries.
        input_names: signal names of r (plant outputs, "F_meas", references).
        state_names: names of ξ.
        uses_force: whether the law reads the measured force.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    input_names: list[str]
    state_names: list[str]
    uses_force: bool


def analysis_gains(gains, n: int):
    """Copy of arm gains with inactive limits (the linear regime) and exact modal damping."""
    return dataclasses.replace(
        gains,
        torque_limit=[1e9] * n,
        torque_rate_limit=0.0,
        allocation="clip",
        damping_refresh_tolerance=0.0,
    )


def make_arm_controller(model: AnalysisModel, gains, control_period: float):
    """The shipped impedance or hybrid LeafSystem on the analysis plant, posture q0."""
    n = model.plant.num_velocities(model.instance)
    cls = HybridForceImpedanceController if isinstance(gains, HybridGains) else None
    if cls is None and not isinstance(gains, ImpedanceGains):
        raise TypeError(f"gains must be ImpedanceGains or HybridGains, got {type(gains).__name__}")
    cls = cls or CartesianImpedanceController
    return cls(
        plant=model.plant,
        frame_E=model.frame_E,
        gains=analysis_gains(gains, n),
        control_period=control_period,
        model_instance=model.instance,
        q_posture=model.q0,
    )


class _ArmUpdate:
    """Evaluates one discrete update of an arm controller at given inputs."""

    def __init__(self, ctrl, model: AnalysisModel, X_WE0: RigidTransform, preload: float):
        self.ctrl, self.ctx, self.X_WE0 = ctrl, ctrl.CreateDefaultContext(), X_WE0
        self.hybrid = isinstance(ctrl, HybridForceImpedanceController)
        self.preload = preload
        self.sel = np.flatnonzero(np.asarray(ctrl.gains.force_selection)) if self.hybrid else []

    def __call__(self, x, F_z, xi, dz_des) -> tuple[np.ndarray, np.ndarray]:
        ctrl, ctx = self.ctrl, self.ctx
        ctrl.GetInputPort("robot_state_measured").FixValue(ctx, x)
        X_des = RigidTransform(self.X_WE0.rotation(), self.X_WE0.translation() + [0, 0, dz_des])
        ctrl.GetInputPort("X_WE_desired").FixValue(ctx, X_des)
        if not self.hybrid:
            values = ctrl.EvalUniquePeriodicDiscreteUpdate(ctx)
            return values.get_vector(ctrl.torque_state_index).CopyToVector(), np.zeros(0)
        F = np.zeros(6)
        F[5] = self.preload + F_z
        ctrl.GetInputPort("F_E_W_measured").FixValue(ctx, F)
        full = np.zeros(6)
        full[self.sel] = xi
        ctrl.set_force_integral(ctx, full)
        values = ctrl.EvalUniquePeriodicDiscreteUpdate(ctx)
        tau = values.get_vector(ctrl.torque_state_index).CopyToVector()
        xi_next = values.get_vector(ctrl.force_integral_index).CopyToVector()[self.sel]
        return tau, xi_next


def _central(f, x0: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians of f = (a, b) w.r.t. x at x0 by central differences."""
    cols_a, cols_b = [], []
    for i in range(x0.size):
        d = np.zeros_like(x0)
        d[i] = eps
        ap, bp = f(x0 + d)
        am, bm = f(x0 - d)
        cols_a.append((ap - am) / (2 * eps))
        cols_b.append((bp - bm) / (2 * eps))
    return np.array(cols_a).T, np.array(cols_b).T


def linearize_arm_controller(
    model: AnalysisModel, lp: LinearPlant, gains, control_period: float, *, preload: float
) -> LinearController:
    """Discrete law of the impedance or hybrid controller about (q0, v = 0), see the module."""
    ctrl = make_arm_controller(model, gains, control_period)
    plant = model.plant
    pctx = plant.CreateDefaultContext()
    plant.SetPositions(pctx, model.instance, model.q0)
    X_WE0 = plant.CalcRelativeTransform(pctx, plant.world_frame(), model.frame_E)
    upd = _ArmUpdate(ctrl, model, X_WE0, preload)
    n = lp.B_u.shape[1]
    x0 = np.concatenate([model.q0, np.zeros(n)])
    m = len(upd.sel)
    xi0 = np.zeros(m)
    Dx, Bx = _central(lambda x: upd(x, 0.0, xi0, 0.0), x0, _EPS["x"])
    Dz, Bz = _central(lambda z: upd(x0, 0.0, xi0, z[0]), np.zeros(1), _EPS["z_des"])
    cols_D, cols_B = [Dx], [Bx]
    inputs = [f"y_{s}" for s in lp.state_names]
    if upd.hybrid:
        DF, BF = _central(lambda f: upd(x0, f[0], xi0, 0.0), np.zeros(1), _EPS["F"])
        Dr, Br = _reference_force_derivative(model, gains, control_period, X_WE0, preload, x0)
        C, A = _central(lambda xi: upd(x0, 0.0, xi, 0.0), xi0, _EPS["xi"])
        cols_D += [DF, Dz, Dr]
        cols_B += [BF, Bz, Br]
        inputs += ["F_meas", "z_des", "f_ref"]
    else:
        C, A = np.zeros((n, 0)), np.zeros((0, 0))
        cols_D.append(Dz)
        cols_B.append(Bz)
        inputs += ["z_des"]
    D = np.hstack(cols_D)
    return LinearController(
        A=A.reshape(m, m),
        B=np.hstack(cols_B).reshape(m, D.shape[1]),
        C=C.reshape(n, m),
        D=D,
        input_names=inputs,
        state_names=[f"integral[{i}]" for i in upd.sel],
        uses_force=upd.hybrid,
    )


def _reference_force_derivative(model, gains, h, X_WE0, preload, x0):
    """∂(u, ξ⁺)/∂f_ref from controllers built with force_reference ± ε (N)."""
    eps = _EPS["f_ref"]
    out = []
    for sign in (1.0, -1.0):
        g = dataclasses.replace(gains, force_reference=gains.force_reference + sign * eps)
        upd = _ArmUpdate(make_arm_controller(model, g, h), model, X_WE0, preload)
        out.append(upd(x0, 0.0, np.zeros(len(upd.sel)), 0.0))
    return (
        ((out[0][0] - out[1][0]) / (2 * eps))[:, None],
        ((out[0][1] - out[1][1]) / (2 * eps))[:, None],
    )


def linearize_admittance(
    lp: LinearPlant, gains: AdmittanceGains, control_period: float
) -> LinearController:
    """Discrete law of the stage admittance (state [x_v; ẋ_v], output the next x_v).

    Inputs: the sampled stage state (unused by the law), the measured world-z
    force on Eo (→ f_ext of the z joint) and the z target (m). The step is
    the one ``gains.discretization`` selects.
    """
    if not isinstance(gains, AdmittanceGains):
        raise TypeError(f"gains must be an AdmittanceGains, got {type(gains).__name__}")
    gains.validate()
    h = float(control_period)

    def step(s, f_z, z_des):
        f = np.zeros(6)
        f[2] = f_z
        xd = np.zeros(6)
        xd[2] = z_des
        return admittance_step(s[:6], s[6:], f, xd, gains, h)

    def flat(s, f_z, z_des):
        x, v = step(s, f_z, z_des)
        return x, np.concatenate([x, v])

    s0 = np.zeros(12)
    C, A = _central(lambda s: flat(s, 0.0, 0.0), s0, 1e-9)
    DF, BF = _central(lambda f: flat(s0, f[0], 0.0), np.zeros(1), 1e-3)
    Dz, Bz = _central(lambda z: flat(s0, 0.0, z[0]), np.zeros(1), 1e-9)
    nx = lp.A.shape[0]
    return LinearController(
        A=A,
        B=np.hstack([np.zeros((12, nx)), BF, Bz]),
        C=C,
        D=np.hstack([np.zeros((6, nx)), DF, Dz]),
        input_names=[f"y_{s}" for s in lp.state_names] + ["F_meas", "z_des"],
        state_names=[f"x_virtual[{i}]" for i in range(6)] + [f"v_virtual[{i}]" for i in range(6)],
        uses_force=True,
    )
