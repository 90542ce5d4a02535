"""The GMR initial policy of seed 001 as a Drake system (a = Π(s), stateless)."""

from __future__ import annotations

from pydrake.systems.framework import BasicVector, Context, LeafSystem

from precise_insert.policies.gmr import GmrPolicy

__all__ = ["GmrPolicySystem"]


class GmrPolicySystem(LeafSystem):
    """Drake system wrapping a :class:`GmrPolicy`: a = Π(s), direct feedthrough.

    .. pydrake_system::

        name: GmrPolicySystem
        input_ports:
        - s
        output_ports:
        - a

    Stateless: the output is a pure function of the input, so there is no
    Context state; the mixture parameters are fixed at construction.

    Args:
        policy: the fitted policy.
        clip: clip actions to the demonstrated range (see ``GmrPolicy.predict``).
    """

    def __init__(self, policy: GmrPolicy, *, clip: bool = True) -> None:
        super().__init__()
        if not isinstance(policy, GmrPolicy):
            raise TypeError(f"policy must be a GmrPolicy, got {policy!r}")
        self._policy = policy
        self._clip = bool(clip)
        self._s_port = self.DeclareVectorInputPort("s", policy.dim_s)
        self._a_port = self.DeclareVectorOutputPort(
            "a", policy.dim_a, self._calc_a, prerequisites_of_calc={self._s_port.ticket()}
        )

    def get_s_input_port(self):
        """Input port ``s``: state, (dim_s,), data units."""
        return self._s_port

    def get_a_output_port(self):
        """Output port ``a``: action, (dim_a,), data units."""
        return self._a_port

    def _calc_a(self, context: Context, output: BasicVector) -> None:
        s = self._s_port.Eval(context)
        output.SetFromVector(self._policy.predict(s, clip=self._clip))
