"""A trained run's policy as a Drake system: :func:`policy_system`.

The system observes what the run's env observed, through input ports named
as the station's quantities are, forms the env's observation with the env's
own code (:mod:`precise_insert.envs.observation`: the same selection,
scaling, clip and history), feeds the learner exactly as the training and
evaluation loop does (:class:`~precise_insert.learning.rollout.LearnerPolicy`:
base action appended, residual added, the recurrent window) and outputs the
action in SI units. Wire it with
:func:`precise_insert.envs.learned_controller.add_learned_controller`, which
reproduces the env's own diagram around it (same seeded episode, same
trajectory, bitwise).

Everything that changes during an episode — the env's observation history,
the learner's window of past observations and its length, the held action,
the time of the next policy step — is discrete state in the Context, so a
context copy or a ``SetDefaultContext`` restarts the policy at its first step.
The learner's weights are fixed (the torch modules are held by the system;
they are not state).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from precise_insert.learning.registry import DISCRETE_ID, INSERTION_ID

__all__ = ["LearnedPolicySystem", "policy_system"]


class LearnedPolicySystem(LeafSystem):
    """An off-policy core learner's deterministic policy over its env's observation.

    .. pydrake_system::

        name: LearnedPolicySystem
        input_ports:
        - F_E_W_measured
        - p_EG_W_estimated (Insertion-v0)
        - depth_measured
        - base_action_desired (Insertion-v0)
        output_ports:
        - action_commanded

    ``F_E_W_measured``: 6, the contact wrench on the part from the scenario's
    wrench source, about Eo, in W, Drake order [τ; f] (N·m, N).
    ``p_EG_W_estimated``: 3, P_gc − P_t, the assumed goal relative to Eo, in W, m.
    ``depth_measured``: 1, depth of the tip below the hole's top face, m.
    ``base_action_desired``: the base policy's action in SI units (Insertion-v0).
    ``action_commanded``: Insertion-v0: the residual in SI units (the learner's
    action in [−1, 1] times the env's ``residual_limit``: m for the blend and
    GMR bases, N·m for the hybrid); DiscreteInsertion-v0: the action index in
    [0, 5) (a choice, dimensionless; its stage increment depends on the last
    reward and is formed by
    :class:`~precise_insert.envs.learned_controller.DiscreteStageCommand`).
    Held between policy steps.

    Observation, in the env's order: Insertion-v0: the env's history of
    ``observation_frame`` frames (wrench entries / scale, pose error /
    position_scale, depth / position_scale, clipped), oldest first, then the
    base action / residual_limit; DiscreteInsertion-v0: [F, M, P_z] /
    state_scale clipped to ±10 (:attr:`observation_names`).

    State (Context): the policy clock [t_next, k]
    (:class:`~precise_insert.envs.learned_controller.PolicyClock`: one step at
    the first simulator step at or after each t_k = t_{k−1} + T, T =
    :attr:`policy_period`, the env's step), the env history, the learner's
    window (``seq_len`` rows, the newest last) and how many rows are filled, and
    the action.

    Attributes:
        env_id, env_config, scenario, policy_period (s), gmr_policy (GMR base,
        else None), info (what :func:`~precise_insert.learning.runs.load_trained`
        reports), eval_seeds (``f(n)`` → the run's evaluation seeds).
    """

    def __init__(self, trained, *, name: str = "learned_policy") -> None:
        super().__init__()
        from precise_insert.envs.learned_controller import PolicyClock

        env = getattr(trained.env, "unwrapped", trained.env)
        policy = trained.policy
        self.env_id = trained.info["env_id"]
        self.env_config = env.config
        self.scenario = env.scenario
        self.policy_period = float(env.policy_period)
        self.info = dict(trained.info)
        self.eval_seeds = trained.seeds
        self.observation_names = tuple(env.observation_names)
        self._learner = policy.learner
        self._base_in_obs, self._residual_add = policy.base_in_obs, policy.residual_add
        self._insertion = self.env_id == INSERTION_ID
        self._rng = np.random.default_rng(0)  # the deterministic act draws nothing
        self.gmr_policy = None
        self.set_name(name)
        self._F_port = self.DeclareVectorInputPort("F_E_W_measured", 6)
        self._depth_port = self.DeclareVectorInputPort("depth_measured", 1)
        if self._insertion:
            obs = self.env_config.observation
            from precise_insert.envs.observation import frame_size

            base = env.base_policy
            self._policy_frame = env.policy_frame
            self._blend_base = self.env_config.base_policy == "blend"
            self.gmr_policy = getattr(base, "policy", None)
            self._limit = np.asarray(base.limit, dtype=float)
            self._n = int(env.action_space.shape[0])
            self._frame = frame_size(obs)
            self._history = obs.history
            self._e_port = self.DeclareVectorInputPort("p_EG_W_estimated", 3)
            self._base_port = self.DeclareVectorInputPort("base_action_desired", self._n)
            obs_dim = self._frame * self._history + (self._n if self._base_in_obs else 0)
            action = np.zeros(self._n)
        else:
            self._scale = np.asarray(self.env_config.state_scale, dtype=float)
            self._frame, self._history, obs_dim = 7, 1, 7
            action = np.zeros(1)
        self._obs_dim = obs_dim
        self._L = int(self._learner.seq_len or 1)
        self._hist_index = self.DeclareDiscreteState(BasicVector(np.zeros(self._frame
                                                                           * self._history)))
        self._win_index = self.DeclareDiscreteState(BasicVector(np.zeros(self._L * obs_dim)))
        self._count_index = self.DeclareDiscreteState(BasicVector([0.0]))
        self._a_index = self.DeclareDiscreteState(BasicVector(action))
        self.clock = PolicyClock(self, self.policy_period, self._act)
        self.DeclareStateOutputPort("action_commanded", self._a_index)

    # --------------------------------------------------------------- policy step
    def _observation(self, context, state, k: int) -> tuple[np.ndarray, np.ndarray | None]:
        """(env observation float32, base action / limit float32 or None)."""
        depth = float(self._depth_port.Eval(context)[0])
        F = np.array(self._F_port.Eval(context), dtype=float)
        if not self._insertion:
            from precise_insert.envs.observation import discrete_state, scaled_discrete_state

            return scaled_discrete_state(discrete_state(F, depth), self._scale), None
        from precise_insert.envs.observation import observation_frame

        cfg, H = self.env_config.observation, self._policy_frame
        frame = observation_frame(cfg, H.wrench_to_H(F) if cfg.wrench else np.zeros(6),
                                  H.to_H(np.array(self._e_port.Eval(context), dtype=float)), depth)
        if k == 0:  # the env's History.reset: the window filled with the first frame
            hist = np.tile(frame.astype(float), self._history)
        else:
            old = context.get_discrete_state(self._hist_index).get_value()
            hist = np.concatenate([old[self._frame:], frame.astype(float)])
        state.get_mutable_discrete_state(self._hist_index).SetFromVector(hist)
        base = np.asarray(self._base_port.Eval(context), dtype=float)
        if self._blend_base:  # the env's info["base_action"]: the blend's step in H
            base = H.to_H(base)
        return hist.astype(np.float32), (base / self._limit).astype(np.float32)

    def _act(self, context, state, k: int) -> None:
        obs, base = self._observation(context, state, k)
        lobs = obs
        if self._base_in_obs:
            lobs = np.concatenate([lobs, base])
        # the learner's window: LearnerPolicy's deque of the last seq_len observations
        count = 0 if k == 0 else int(context.get_discrete_state(self._count_index).get_value()[0])
        win = context.get_discrete_state(self._win_index).get_value().reshape(self._L,
                                                                              self._obs_dim)
        win = np.concatenate([win[1:], lobs.astype(float)[None]])
        count = min(count + 1, self._L)
        state.get_mutable_discrete_state(self._win_index).SetFromVector(win.reshape(-1))
        state.get_mutable_discrete_state(self._count_index).SetFromVector([float(count)])
        window = win[self._L - count:].astype(np.float32) if self._learner.seq_len else lobs
        action = self._learner.act(window, explore=False, step=0, rng=self._rng)
        if self._insertion:
            if self._residual_add:
                action = action + base
            from precise_insert.envs.episode import check_action

            value = check_action(action, self._n) * self._limit
        else:
            value = np.array([float(int(action))])
        state.get_mutable_discrete_state(self._a_index).SetFromVector(value)

    def steps(self, context) -> int:
        """Policy steps taken in this system's ``context``."""
        return self.clock.steps(context)


def _checkpoint_folder(out: Path, checkpoint) -> Path:
    from precise_insert.learning.checkpoint import checkpoint_name, checkpoints

    if isinstance(checkpoint, bool) or not isinstance(checkpoint, (int, str, Path)):
        raise TypeError(f"checkpoint must be None, a step count, a folder name or a path, "
                        f"got {checkpoint!r}")
    if isinstance(checkpoint, int):
        folder = out / "checkpoints" / checkpoint_name(checkpoint)
    else:
        path = Path(checkpoint)
        candidates = [path, out / path, out / "checkpoints" / path]
        folder = next((c for c in candidates if c.is_dir()), path)
    if not folder.is_dir():
        have = [p.name for p in checkpoints(out)] + (["final"] if (out / "final").is_dir()
                                                     else [])
        raise ValueError(f"checkpoint {checkpoint!r} is not a checkpoint of {str(out)!r} "
                         f"(it has {have})")
    return folder


def policy_system(run_dir: str | Path, *, checkpoint: int | str | Path | None = None,
                  name: str = "learned_policy") -> LearnedPolicySystem:
    """The trained policy of a run folder as a Drake :class:`LearnedPolicySystem`.

    Reads the run as ``precise-insert evaluate`` does
    (:func:`~precise_insert.learning.runs.load_trained`); any off-policy core
    learner (dqfd, naf, td3, td3-recurrent, ddpg, qg-ddpg) trained on
    ``precise_insert/Insertion-v0`` or ``precise_insert/DiscreteInsertion-v0``.

    Args:
        run_dir: the run folder (``run.json`` and weights).
        checkpoint: None = what ``evaluate`` loads (``final/``, else the newest
            checkpoint); a step count (``checkpoints/step_<N>``), a folder name
            (``"final"``, ``"step_000000100"``) or a checkpoint folder's path.
        name: the system's name in a diagram.

    Raises:
        ValueError: no run.json (naming ``run_dir``), an env or learner this
            system does not cover (stable-baselines3 runs on Skill-v0, toy
            gymnasium envs), an unknown checkpoint.
        TypeError: a ``checkpoint`` of the wrong type.
        CheckpointError: damaged weights (the file named).
    """
    from precise_insert.learning import registry
    from precise_insert.learning.runs import load_trained, read_spec

    if not isinstance(run_dir, (str, Path)):
        raise TypeError(f"run_dir must be a path, got {run_dir!r}")
    out = Path(run_dir)
    if not (out / "run.json").is_file():
        raise ValueError(f"run_dir {str(out)!r} holds no training run (no run.json)")
    spec = read_spec(out) if _core_run(out) else None
    if spec is None:
        import json

        algorithm = json.loads((out / "run.json").read_text()).get("algorithm", "")
        family = registry.algorithm(str(algorithm)).family
        raise ValueError(f"policy_system covers the off-policy core's learners "
                         f"{registry.core_names()}; run_dir {str(out)!r} holds a {family!r} run "
                         f"({algorithm!r})")
    if spec.env_id not in (INSERTION_ID, DISCRETE_ID):
        raise ValueError(f"policy_system needs a run on {INSERTION_ID} or {DISCRETE_ID}; "
                         f"run_dir {str(out)!r} trained on {spec.env_id!r}")
    folder = None if checkpoint is None else _checkpoint_folder(out, checkpoint)
    trained = load_trained(out)
    if folder is not None:
        from precise_insert.learning.checkpoint import load_learner

        state = load_learner(trained.policy.learner, folder)
        trained.info.update(weights=str(folder), obs_shape=list(state["obs_shape"]))
    system = LearnedPolicySystem(trained, name=name)
    trained.env.close()
    return system


def _core_run(out: Path) -> bool:
    import json

    from precise_insert.learning import registry

    try:
        algorithm = str(json.loads((out / "run.json").read_text()).get("algorithm", ""))
    except (json.JSONDecodeError, AttributeError) as err:
        raise ValueError(f"{str(out / 'run.json')!r} is not a run's JSON object ({err})") from None
    return registry.algorithm(algorithm).family == "core"

