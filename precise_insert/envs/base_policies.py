"""Base policies of :class:`~precise_insert.envs.InsertionEnv` (the residual's partner).

Each base policy names its controller wiring, its action's scale (the
residual limit) and what the env reports of a step; the base action itself
and the residual sum are Drake systems of the env's diagram, the ones
:func:`~precise_insert.envs.learned_controller.add_learned_controller` wires
around a policy system (:class:`~precise_insert.envs.learned_controller.TaskSignals`
forms the base action, :class:`~precise_insert.envs.learned_controller.ResidualCommand`
base + residual; :func:`~precise_insert.envs.learned_controller.add_env_wiring`
is the one wiring of both).

- :class:`BlendBase` (seed 002): a′ = (1 − λ_t)·a_t + λ_t·a_ct with the
  nominal a_ct = P_t + clip(P_gc − P_t) (eqs 7–8): a
  :class:`~precise_insert.controllers.blend.DecayingBlend` in the diagram
  forms it at the control rate from the measured P_t and sends it to the
  Cartesian impedance controller as ``X_WE_desired`` (E aligned to H). The
  learner's a_t = P_t + residual (P_t at the policy step, a position in W)
  is held on the blend's ``residual_desired`` input over the policy period;
  the assumed goal P_gc is re-sampled per reset into the blend's Context
  (a numeric Parameter). The base action reported is a_ct − P_t at the
  policy step, in units of the residual limit.
- :class:`GmrBase` (seed 001): the stage target moves by a_in + residual per
  step, a_in = Π(s) from a fitted :class:`~precise_insert.policies.gmr.GmrPolicy`
  with s = [f_x, f_y, f_z], the force of the observed contact wrench on the
  part in W (N), and a = [d_x, d_y, d_z], the stage target increment (m);
  the stage admittance controller tracks the target compliantly.
- :class:`HybridBase` (seed 004): the hybrid controller pushes with its
  constant force reference (−15 N along the tool axis) and holds x/y and the
  orientation at P_gc; the residual is the tool torque [τx, τy] (N·m) fed
  forward on ``F_E_E_desired``. The base action is zero.
"""

import numpy as np

from precise_insert.configs.envs import InsertionEnvConfig
from precise_insert.controllers import wiring
from precise_insert.envs._core import StationSim
from precise_insert.policies.gmr import GmrPolicy


class _Base:
    """Shared: the residual limit, and the episode's goals as the env last drew them.

    ``p_goal`` (P_g) is E fully in the hole part (depth ``hole.depth`` on the
    hole axis); success is counted earlier, at ``insertion_depth``, so a
    controller with a small steady-state error still reaches it.
    ``p_goal_assumed`` (P_gc) is this episode's draw (the env sets both on
    reset from :meth:`~precise_insert.envs.learned_controller.EnvWiring.start`).
    """

    add_controller = None

    def __init__(self, cfg: InsertionEnvConfig, scenario, limit: np.ndarray) -> None:
        self.limit = np.asarray(limit, dtype=float)
        self.p_goal = np.zeros(3)
        self.p_goal_assumed = np.zeros(3)

    def normalised(self, base: np.ndarray) -> np.ndarray:
        """Base action in units of the residual limit (float32)."""
        return (np.asarray(base, dtype=float) / self.limit).astype(np.float32)

    def axial_feeds(
        self, sim: StationSim, base: np.ndarray, residual: np.ndarray
    ) -> tuple[float, float] | None:
        """Commanded axial feeds (executed, base alone) of one step, m; None when not defined.

        Only a base whose action is a position step of the part defines them
        (:class:`GmrBase`); the blend's reference is a blend over time and the
        hybrid's action is a torque, so they return None.
        """
        return None


class BlendBase(_Base):
    """Seed 002's decaying nominal controller over Cartesian impedance (arm)."""

    add_controller = staticmethod(wiring.add_blend_impedance)

    def __init__(self, cfg: InsertionEnvConfig, scenario) -> None:
        self._blend = scenario.controller.blend.validate()
        limit = cfg.residual_limit or list(self._blend.clip)
        super().__init__(cfg, scenario, limit)

    @staticmethod
    def _system(sim: StationSim):
        """(DecayingBlend, its context) in the env diagram."""
        blend = sim.diagram.GetSubsystemByName(wiring.BLEND_NAME)
        return blend, blend.GetMyMutableContextFromRoot(sim.context)

    def goal_in_context(self, sim: StationSim) -> np.ndarray:
        """(3,) the assumed goal P_gc the blend uses (from its Context), m, in W."""
        blend, ctx = self._system(sim)
        return blend.get_goal(ctx)


class HybridBase(_Base):
    """Seed 004's constant force + hybrid force/impedance controller (arm)."""

    add_controller = staticmethod(wiring.add_hybrid)

    def __init__(self, cfg: InsertionEnvConfig, scenario) -> None:
        gains = scenario.controller.hybrid
        limit = cfg.residual_limit or [gains.residual_torque_limit] * 2
        super().__init__(cfg, scenario, limit)


class GmrBase(_Base):
    """Seed 001's GMM/GMR initial policy of stage steps over the stage admittance."""

    add_controller = staticmethod(wiring.add_admittance)

    def __init__(self, cfg: InsertionEnvConfig, scenario, policy) -> None:
        if policy is None:
            if not cfg.gmr_policy_path:
                raise ValueError(
                    "env.gmr_policy_path must name a GmrPolicy .npz file (or pass gmr_policy=) "
                    "for base_policy 'gmr', got ''"
                )
            policy = GmrPolicy.load(cfg.gmr_policy_path)
        if not isinstance(policy, GmrPolicy):
            raise TypeError(f"gmr_policy must be a GmrPolicy, got {type(policy).__name__}")
        if policy.dim_s != 3 or policy.dim_a != 3:
            raise ValueError(
                f"gmr_policy must map s = [f_x, f_y, f_z] to a = [d_x, d_y, d_z]; got "
                f"dim_s = {policy.dim_s}, dim_a = {policy.dim_a}"
            )
        self._policy = policy
        self._step_limit = np.asarray(cfg.gmr_step_limit, dtype=float)
        limit = cfg.residual_limit or list(cfg.gmr_step_limit)
        super().__init__(cfg, scenario, limit)

    @property
    def policy(self) -> GmrPolicy:
        """The fitted GMR initial policy Π(s)."""
        return self._policy

    def axial_feeds(self, sim, base, residual):
        """Feeds into the hole, −z_H · step (the stage's x, y, z axes are W's), m.

        Returns:
            (executed: base + residual·limit, base alone), each along the
            insertion direction −z_H (positive = deeper), m.
        """
        down = -np.asarray(sim.handles.X_WH.rotation().matrix())[:, 2]
        base = np.asarray(base, dtype=float)
        executed = base + np.asarray(residual, dtype=float) * self.limit
        return float(down @ executed), float(down @ base)


def make_base(cfg: InsertionEnvConfig, scenario, gmr_policy=None) -> _Base:
    """The base policy object named by ``cfg.base_policy``."""
    if cfg.base_policy == "blend":
        return BlendBase(cfg, scenario)
    if cfg.base_policy == "hybrid":
        return HybridBase(cfg, scenario)
    return GmrBase(cfg, scenario, gmr_policy)
