"""Scripted force-guided demonstrations (seeds 000 and 001) and their ``.npz`` format.

Above ``envs`` in the layering (it drives the environments), below
``learning``; numpy, gymnasium and pydrake only, never torch.

- :mod:`~precise_insert.demos.demonstrators`: the scripted demonstrators
  (:class:`StageStepDemonstrator` for seed 001, :class:`DiscreteDemonstrator`
  for seed 000) and their parameters.
- :mod:`~precise_insert.demos.environments`: :func:`make_demo_env`, the envs
  set up for recording, and their ids.
- :mod:`~precise_insert.demos.npz_format`: the :class:`Demonstrations`
  container, :func:`save_demonstrations` and :func:`load_demonstrations`.
- :mod:`~precise_insert.demos.recorder`: :func:`record_demonstrations`.

The observation layout and its decoding (forces and depth from an
observation) live in :mod:`precise_insert.envs.observation`.
"""

from precise_insert.demos.demonstrators import (
    DiscreteDemonstrator,
    DiscreteDemoParams,
    StageStepDemonstrator,
    StageStepDemoParams,
)
from precise_insert.demos.environments import (
    CONTINUOUS_ENV_ID,
    DISCRETE_ENV_ID,
    make_demo_env,
    zero_gmr_policy,
)
from precise_insert.demos.npz_format import (
    FORMAT_VERSION,
    Demonstrations,
    load_demonstrations,
    save_demonstrations,
)
from precise_insert.demos.recorder import record_demonstrations

__all__ = [
    "CONTINUOUS_ENV_ID",
    "DISCRETE_ENV_ID",
    "FORMAT_VERSION",
    "Demonstrations",
    "DiscreteDemoParams",
    "DiscreteDemonstrator",
    "StageStepDemoParams",
    "StageStepDemonstrator",
    "load_demonstrations",
    "make_demo_env",
    "record_demonstrations",
    "save_demonstrations",
    "zero_gmr_policy",
]
