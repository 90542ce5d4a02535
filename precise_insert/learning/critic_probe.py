"""The critic's mean Q over the replay memory: seed 004 Fig. 6's divergence measure.

Seed 004 §VI-B: "we analyzed the mean Q-value over time" to show DDPG's soft
divergence under unfavourable settings. :func:`mean_q` evaluates the online
critic on the newest transitions of the memory (state and the action that
was taken), with no gradient and no random draw, so logging it changes
nothing in the run.
"""

from __future__ import annotations

import numpy as np

__all__ = ["mean_q", "newest_slots"]


def newest_slots(buffer, count: int) -> np.ndarray:
    """Slots of the ``count`` newest agent transitions of ``buffer``, newest first, (n,) int64."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"count must be an integer >= 1, got {count!r}")
    n = min(count, buffer.agent_size)
    back = (buffer.ptr - 1 - np.arange(n)) % buffer.capacity
    return (buffer.demo_capacity + back).astype(np.int64)


def mean_q(learner, buffer, *, count: int = 1000) -> float:
    """Mean of the first critic's Q(s, a) over the ``count`` newest agent transitions.

    Args:
        learner: a DDPG-family learner (``critics``: Q networks taking (obs, action)).
        buffer: its :class:`~precise_insert.learning.replay.ReplayBuffer`.
        count: how many of the newest transitions (fewer when the memory holds fewer).

    Returns:
        The mean Q; NaN when the memory holds no agent transition yet.
    """
    import torch

    if not getattr(learner, "critics", None):
        raise TypeError(f"learner must have critics (DDPG / TD3 family), got "
                        f"{type(learner).__name__}")
    slots = newest_slots(buffer, count)
    if slots.size == 0:
        return float("nan")
    obs = torch.as_tensor(buffer.data["obs"][slots])
    action = torch.as_tensor(buffer.data["action"][slots])
    with torch.no_grad():
        return float(learner.critics[0](obs, action).mean())
