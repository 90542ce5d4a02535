"""Learners (torch): the layer that trains policies on the environments.

The only layer of the package that may import torch. It sits above
:mod:`precise_insert.demos` and :mod:`precise_insert.envs`; nothing below it
imports it. The seeds' rewards live in :mod:`precise_insert.rewards`, the
GMM/GMR policy in :mod:`precise_insert.policies` and the scripted
demonstrations in :mod:`precise_insert.demos`.
"""
