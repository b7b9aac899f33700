"""Static equilibria of a mechanism under gravity: G(q_a) = 0 (2.10).

Everything comes from :meth:`~prr_dyn.model.mechanism.Mechanism.state`, so it
works on any mechanism; no actuator force is assumed.
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import ClosureError, InputValueError
from prr_dyn.model.state import as_vector

__all__ = ["continue_to", "equilibrium"]


def continue_to(mech, waypoints, *, q_guess=None, steps: int = 80) -> np.ndarray:
    """The closed configuration (full q) reached by following straight lines
    in actuated coordinates through ``waypoints`` ((k, n), m | rad) from the
    reference configuration (or ``q_guess``), ``steps`` closure solves per
    segment, each warm-started from the previous: this selects the assembly
    branch that the path reaches continuously."""
    W = np.atleast_2d(np.asarray(waypoints, float))
    if W.shape[1] != mech.n or not np.all(np.isfinite(W)):
        raise InputValueError(f"{mech.name}: waypoints must be finite rows of {mech.n} values")
    guess = mech.neutral.copy() if q_guess is None else as_vector(q_guess, mech.model.nq, "q_guess")
    prev = guess[mech.idx_qa].copy()
    for w in W:
        for a in np.linspace(0.0, 1.0, steps)[1:]:
            guess = mech.state(prev + a * (w - prev), q_guess=guess).q
        prev = w
    return guess


def equilibrium(mech, q_a_guess, *, q_guess=None, tol: float = 1e-13):
    """(q_a, full q) with G(q_a) = 0 (N | N·m), by Newton (scipy ``root``,
    hybrid Powell) from ``q_a_guess`` on the assembly branch of ``q_guess``
    (full q, e.g. from :func:`continue_to`). Raises
    :class:`~prr_dyn.errors.ClosureError` if it does not converge."""
    from scipy.optimize import root
    q_a_guess = as_vector(q_a_guess, mech.n, "q_a_guess")
    guess = mech.neutral if q_guess is None else as_vector(q_guess, mech.model.nq, "q_guess")
    sol = root(lambda qa: mech.state(qa, q_guess=guess).G, q_a_guess, tol=tol)
    if not sol.success:
        raise ClosureError(f"{mech.name}: no static equilibrium found from q_a = {q_a_guess}: "
                           f"{sol.message}")
    return sol.x, mech.state(sol.x, q_guess=guess).q
