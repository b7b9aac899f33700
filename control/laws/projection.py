"""The consistency projection of the A-S estimator in the compiled law: its
fixed-operation form (:meth:`~prr_dyn.identification.consistency.ConsistencyProjection.fixed_floor`).

The mass and friction columns are clipped at 0 inside the estimator update
(:func:`~.adaptive.bgf_function`'s ``floor``); :func:`full_body_projection`
then replaces each full inertial body's 10 columns by the nearest body with
a positive-semidefinite pseudo-inertia, through the same CasADi function as
the identification layer (:func:`~prr_dyn.identification.consistency.body_projection`:
a fixed number of Jacobi sweeps of the 4 × 4 pseudo-inertia, no data-dependent
branch). Units are those of the parameter set (kg, kg m, kg m²).
"""
from __future__ import annotations

import casadi as ca

from prr_dyn.identification.consistency import body_projection

__all__ = ["full_body_projection"]


def full_body_projection(projection, theta):
    """θ̂ (CasADi column, the set's p entries) with every full body's columns
    projected (:func:`~prr_dyn.identification.consistency.body_projection`);
    θ̂ itself when ``projection`` is None or has no full bodies."""
    if projection is None or not projection.full_bodies:
        return theta
    f = body_projection()
    entries = [theta[k] for k in range(theta.shape[0])]
    for _, cols in projection.full_bodies:
        out = f(ca.vertcat(*[entries[int(c)] for c in cols]))
        for i, c in enumerate(cols):
            entries[int(c)] = out[i]
    return ca.vertcat(*entries)
