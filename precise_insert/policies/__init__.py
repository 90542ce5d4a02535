"""Fixed (non-learning) policies the environments can run: seed 001's GMM/GMR.

numpy, scipy, scikit-learn and pydrake only; never torch. Below ``envs`` in
the layering, so environments take a policy object from here (or a path that
:meth:`GmrPolicy.load` reads).

- :class:`~precise_insert.policies.gmr.GmrPolicy`: GMM fitted by EM + BIC,
  conditional mean a = Π(s) (seed 001 eqs 5-15), saved as ``.npz``.
- :class:`~precise_insert.policies.gmr_system.GmrPolicySystem`: the same as a
  Drake LeafSystem with input ``s`` and output ``a`` (import it from its
  module; importing this package loads neither pydrake nor scikit-learn).
"""

from precise_insert.policies.gmr import GmrPolicy

__all__ = ["GmrPolicy"]
