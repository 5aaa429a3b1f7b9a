"""Views of effect operators for tests that exercise a code path an operator's optional methods bypass."""
from __future__ import annotations


class NoLocalTangent:
    """An operator seen without its ``local_stiffness`` (the paths that do not use it: the Newton on every DOF of
    ``effect_ops.rest_equilibrium``, the finite-difference Jacobian of the condensed harmonic balance)."""

    def __init__(self, op):
        self._op = op

    def __getattr__(self, name):
        if name == "local_stiffness":
            raise AttributeError(name)
        return getattr(self._op, name)
