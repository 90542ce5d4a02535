"""Learning layer: rewards, GMM/GMR initial policies, demonstrations (and, later, learners).

Importing this package is cheap: submodules load on first attribute access,
so ``import precise_insert.learning`` pulls in neither torch, scikit-learn nor
pydrake. ``from precise_insert.learning import GmrPolicy`` loads
:mod:`precise_insert.learning.gmm_gmr` (scikit-learn, pydrake) on demand.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "rewards": (
        "DistanceReward",
        "DistanceRewardParams",
        "FuzzyRewardParams",
        "HierarchicalReward",
        "HierarchicalRewardParams",
        "LogRatioForceReward",
        "LogRatioRewardParams",
        "PoseReward",
        "PoseRewardParams",
        "SEED002_SPARSE",
        "SEED004_SPARSE",
        "SparseReward",
        "SparseRewardParams",
        "WeightedSum",
        "make_reward",
    ),
    "gmm_gmr": ("GmrPolicy", "GmrPolicySystem"),
    "demos": (
        "Demonstrations",
        "DiscreteDemonstrator",
        "StageStepDemonstrator",
        "load_demonstrations",
        "save_demonstrations",
    ),
}
_OWNER = {name: module for module, names in _LAZY.items() for name in names}

__all__ = sorted(_OWNER)


def __getattr__(name: str) -> Any:
    if name in _OWNER:
        module = importlib.import_module(f"{__name__}.{_OWNER[name]}")
        value = getattr(module, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
