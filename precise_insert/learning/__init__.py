"""Learners (torch): the layer that trains policies on the environments.

The only layer of the package that may import torch. It sits above
:mod:`precise_insert.demos` and :mod:`precise_insert.envs`; nothing below it
imports it. The seeds' rewards live in :mod:`precise_insert.rewards`, the
GMM/GMR policy in :mod:`precise_insert.policies` and the scripted
demonstrations in :mod:`precise_insert.demos`.
"""

__all__ = ["LearnedPolicySystem", "policy_system"]
# (the module is drake_policy: a submodule named policy_system would shadow the function)


def __getattr__(name: str):
    """Lazy exports: :func:`policy_system` (a run's policy as a Drake system) and its class."""
    if name in __all__:
        from precise_insert.learning import drake_policy as module

        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
