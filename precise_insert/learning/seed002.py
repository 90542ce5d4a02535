"""Seed 002's ablations as configurations of ``td3-recurrent`` on frame_insert (Table 1).

| paper's row | here |
|---|---|
| residual recurrent TD3 with decay + IC | ``td3-recurrent`` defaults |
| residual recurrent TD3 + IC | ``--set controller.blend.decay=false`` |
| residual TD3 with decay + IC | ``--set learner.recurrent=false`` |
| residual TD3 + IC | both |
| impedance control without RL | :func:`evaluate_impedance_alone` (no training) |

Without decay the env executes a′ = a_ct + residual (plain residual RL over
the clipped nominal); with decay it executes eq 7's blend. The impedance
controller alone tracks the clipped nominal a_ct throughout
(:class:`~precise_insert.learning.recurrent_td3.NominalPolicy`).
"""

from __future__ import annotations

from precise_insert.learning.runs import RunSpec

__all__ = ["ABLATIONS", "ablation_spec", "evaluate_impedance_alone"]

_NO_DECAY = "controller.blend.decay=false"
ABLATIONS: dict[str, dict] = {
    "residual recurrent TD3 with decay": {"learner": {}, "overrides": []},
    "residual recurrent TD3": {"learner": {}, "overrides": [_NO_DECAY]},
    "residual TD3 with decay": {"learner": {"recurrent": False}, "overrides": []},
    "residual TD3": {"learner": {"recurrent": False}, "overrides": [_NO_DECAY]},
}


def ablation_spec(
    name: str, *, seed: int = 0, overrides: tuple[str, ...] = (), **kwargs
) -> RunSpec:
    """The RunSpec of one learned ablation (``kwargs`` go to RunSpec: loop, learner…).

    Raises:
        ValueError: an unknown ablation name.
    """
    if name not in ABLATIONS:
        raise ValueError(f"unknown seed-002 ablation {name!r}; choose one of {sorted(ABLATIONS)}")
    a = ABLATIONS[name]
    learner = {**a["learner"], **kwargs.pop("learner", {})}
    return RunSpec(algorithm="td3-recurrent", seed=seed, learner=learner,
                   overrides=[*a["overrides"], *overrides], **kwargs)


def evaluate_impedance_alone(*, episodes: int, seed: int = 0,
                             overrides: tuple[str, ...] = ()) -> dict:
    """Seed 002's "impedance control without RL" on the td3-recurrent env, fixed eval seeds.

    Returns:
        :func:`~precise_insert.learning.core.evaluate_policy`'s summary.
    """
    from precise_insert.learning.core import evaluate_policy
    from precise_insert.learning.recurrent_td3 import NominalPolicy
    from precise_insert.learning.runs import build_run

    run = build_run(RunSpec(algorithm="td3-recurrent", seed=seed, overrides=list(overrides)),
                    with_buffer=False)
    policy = NominalPolicy(int(run.env.action_space.shape[0]))
    return evaluate_policy(run.env, policy, episodes=episodes, seed=seed, config=run.loop,
                           radial_force=run.radial_force)
