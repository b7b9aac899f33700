"""Which implementation answers a mechanism's model queries.

``mech.state(q_a, v_a, q_guess, backend=None)`` and the dynamics functions
of :mod:`prr_dyn.model.state` have two back ends that give the same
:class:`~prr_dyn.model.state.State` (equal to round-off, tested) and raise
the same typed errors:

``"compiled"`` (default)
    One call of a compiled CasADi library per query: closure (Newton), T, Ṫ,
    H (2.8), C (2.9), G (2.7) fused
    (:mod:`prr_dyn.symbolic.queries`). The first use builds the library
    (seconds; cached on disk, keyed by a hash, so later processes load it in
    milliseconds). Without a C compiler it runs on CasADi's virtual machine,
    with a :class:`RuntimeWarning`; if the CasADi functions cannot be built at
    all, it warns and uses Pinocchio.
``"pinocchio"``
    The reference: :class:`~prr_dyn.model.state.State`'s own construction
    from Pinocchio's algorithms.

The default is per mechanism: ``mech.backend = "pinocchio"`` (the class
attribute ``Mechanism.backend`` is the default of all).

Dependency direction: the symbolic layer imports the model layer; the model
layer reaches :mod:`prr_dyn.symbolic.queries` only here, lazily, on the first
compiled query, and keeps the result on the mechanism (``mech._queries``), so
importing the model layer never imports CasADi.
"""
from __future__ import annotations

import warnings

from prr_dyn.errors import InputValueError, PrrDynError
from prr_dyn.model.state import State

__all__ = ["BACKENDS", "state", "queries"]

#: The back ends, default first.
BACKENDS = ("compiled", "pinocchio")


def state(mech, q_a, v_a=None, q_guess=None, backend: str | None = None) -> State:
    """The :class:`~prr_dyn.model.state.State` of ``mech`` at (q_a, v_a) from
    ``backend`` (default ``mech.backend``)."""
    name = mech.backend if backend is None else backend
    if name == "compiled":
        q = mech._queries
        if q is None:
            q = queries(mech)
        if q:
            return q.state(q_a, v_a, q_guess)
    elif name != "pinocchio":
        raise InputValueError(f"backend must be one of {list(BACKENDS)}, got {name!r}")
    return State(mech, q_a, v_a, q_guess)


def queries(mech):
    """The mechanism's :class:`~prr_dyn.symbolic.queries.CompiledQueries`,
    built on first use; False (Pinocchio answers) if they cannot be built."""
    if mech._queries is None:
        try:
            from prr_dyn.symbolic.queries import load_queries
            mech._queries = load_queries(mech)
        except (PrrDynError, RuntimeError, ImportError, OSError) as exc:
            warnings.warn(f"prr_dyn: {mech.name}: compiled model queries unavailable ({exc}); "
                          "using Pinocchio", RuntimeWarning, stacklevel=3)
            mech._queries = False
    return mech._queries
