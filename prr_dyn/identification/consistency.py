"""Physical consistency of inertial parameters, and the projection of an
estimate θ̂ onto the physically consistent set of any parameter set.

A body's 10 inertial parameters π_b = (m, m c, I) (inertia I about the
origin of its joint frame, Pinocchio's order, :mod:`prr_dyn.identification.parameters`)
are physically consistent — they are those of some non-negative mass
distribution — iff its 4 × 4 *pseudo-inertia*

    J(π_b) = [ ½ tr(I) 1 − I   m c ]
             [ (m c)ᵀ          m   ]   ⪰ 0

(Wensing, Kim & Slotine, "Linear matrix inequalities for physically
consistent inertial parameter identification", IEEE RA-L 2018). J is linear
in π_b, so for a parameter set π = E θ + π_fixed the consistent set
Θ = {θ : J(π_b(θ)) ⪰ 0 for every body b} is convex.

:class:`ConsistencyProjection` maps a candidate θ (an adaptive update) into
Θ, in four steps:

1. *mass parameters* (a column of E whose every body block is itself a
   consistent unit inertia, as in :func:`~prr_dyn.identification.parameters.mass_set`
   and :func:`~prr_dyn.identification.parameters.payload_set`): clipped at 0 —
   with the rest of those bodies consistent, masses ≥ 0 is exactly Θ;
2. *full bodies* (a body whose block of E is the identity on 10 columns of
   its own, :func:`~prr_dyn.identification.parameters.full_set`): J
   replaced by its nearest positive-semidefinite matrix in the Frobenius
   norm (eigenvalues clipped at 0), mapped back to π_b;
3. *friction coefficients* (columns of the set's friction map F that no
   body uses, :func:`~prr_dyn.identification.friction.friction_set`):
   clipped at 0 — b, F_c, F_s ≥ 0 (N s/m | N m s/rad, N | N m) is the
   physical set of the drive friction; the pseudo-inertias do not involve
   them;
4. a check of every body touched by θ; if one is still outside (a set of
   another structure), the result is the point of the segment from the
   previous estimate (in Θ) to the candidate that is farthest along it and
   still in Θ (bisection): never outside Θ, for any parameter set.
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["pseudo_inertia", "parameters_of_pseudo_inertia", "is_consistent",
           "ConsistencyProjection", "CONSISTENCY_TOLERANCE"]

#: A pseudo-inertia counts as PSD if its smallest eigenvalue is ≥ −this ×
#: its trace: the round-off of π assembled from kg and kg m² entries.
CONSISTENCY_TOLERANCE = 1e-12

#: Bisection steps of step 4: the segment parameter to 2⁻⁴⁰ ≈ 1e-12.
BISECTION_STEPS = 40


def pseudo_inertia(pi) -> np.ndarray:
    """J (…, 4, 4) of body parameters π (…, 10) (module docstring)."""
    pi = np.asarray(pi, float)
    m, h = pi[..., 0], pi[..., 1:4]
    xx, xy, yy, xz, yz, zz = (pi[..., k] for k in range(4, 10))
    I = np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1),
                  np.stack([xz, yz, zz], -1)], -2)
    tr = xx + yy + zz
    J = np.zeros(pi.shape[:-1] + (4, 4))
    J[..., :3, :3] = 0.5 * tr[..., None, None] * np.eye(3) - I
    J[..., :3, 3] = h
    J[..., 3, :3] = h
    J[..., 3, 3] = m
    return J


def parameters_of_pseudo_inertia(J) -> np.ndarray:
    """π (10,) of a pseudo-inertia J (4, 4): the inverse of :func:`pseudo_inertia`
    (Σ = ½ tr(I) 1 − I gives I = tr(Σ) 1 − Σ)."""
    J = 0.5 * (np.asarray(J, float) + np.asarray(J, float).T)
    S = J[:3, :3]
    I = np.trace(S) * np.eye(3) - S
    return np.array([J[3, 3], *J[:3, 3], I[0, 0], I[0, 1], I[1, 1], I[0, 2], I[1, 2], I[2, 2]])


def _psd(J, tol=CONSISTENCY_TOLERANCE) -> np.ndarray:
    """Per matrix of a stack (…, 4, 4): λ_min ≥ −tol·max(tr, tiny)."""
    ev = np.linalg.eigvalsh(J)
    scale = np.maximum(np.trace(J, axis1=-2, axis2=-1), 1e-300)
    return ev[..., 0] >= -tol * scale


def is_consistent(pi, tol: float = CONSISTENCY_TOLERANCE) -> np.ndarray:
    """Per body (bool array) of a stacked π (10 n_b,): J(π_b) ⪰ 0."""
    return _psd(pseudo_inertia(np.asarray(pi, float).reshape(-1, 10)), tol)


class ConsistencyProjection:
    """θ ↦ θ in the consistent set Θ of ``pset`` (module docstring).

    ``ConsistencyProjection(pset)(theta, theta_prev)``; ``theta_prev`` must
    be in Θ (the previous estimate); :meth:`check` says whether a θ is."""

    def __init__(self, pset):
        E, fixed = np.asarray(pset.E, float), np.asarray(pset.pi_fixed, float)
        n_b = E.shape[0] // 10
        self.E, self.fixed, self.names = E, fixed, tuple(pset.names)
        Eb = E.reshape(n_b, 10, -1)
        touched = np.any(Eb != 0, axis=1)                      # (n_b, p)
        self.bodies = np.flatnonzero(touched.any(axis=1))
        self.mass_columns = np.array([
            k for k in range(E.shape[1])
            if touched[:, k].any() and _psd(pseudo_inertia(Eb[touched[:, k], :, k])).all()
            and np.all(pseudo_inertia(Eb[touched[:, k], :, k])[..., 3, 3] > 0)], int)
        self.full_bodies = []
        for b in self.bodies:
            cols = np.flatnonzero(touched[b])
            if len(cols) == 10 and np.allclose(Eb[b][:, cols], np.eye(10)) \
                    and not touched[np.arange(n_b) != b][:, cols].any() and not np.any(fixed[10 * b:10 * b + 10]):
                self.full_bodies.append((b, cols))
        self.mass_columns = np.setdiff1d(self.mass_columns,
                                         np.concatenate([c for _, c in self.full_bodies])
                                         if self.full_bodies else [])
        fr = getattr(pset, "friction", None)
        #: columns that set friction coefficients only (clipped at 0)
        self.friction_columns = np.array([], int) if fr is None else \
            np.setdiff1d(fr.columns, np.flatnonzero(np.any(E != 0, axis=0)))

    def _body_pi(self, theta) -> np.ndarray:
        return (self.E @ theta + self.fixed).reshape(-1, 10)[self.bodies]

    def check(self, theta) -> bool:
        """Whether θ is in Θ (and its friction coefficients ≥ 0)."""
        theta = np.asarray(theta, float)
        return bool(_psd(pseudo_inertia(self._body_pi(theta))).all()) \
            and bool(np.all(theta[self.friction_columns] >= 0))

    def __call__(self, theta, theta_prev=None) -> np.ndarray:
        """The projected θ (a new array)."""
        th = np.array(theta, float)
        if self.mass_columns.size:
            th[self.mass_columns] = np.maximum(th[self.mass_columns], 0.0)
        th[self.friction_columns] = np.maximum(th[self.friction_columns], 0.0)
        for _, cols in self.full_bodies:
            J = pseudo_inertia(th[cols])
            ev, V = np.linalg.eigh(J)
            if ev[0] < 0:
                th[cols] = parameters_of_pseudo_inertia((V * np.maximum(ev, 0.0)) @ V.T)
        if self.check(th):
            return th
        if theta_prev is None or not self.check(theta_prev):
            raise InputValueError(f"parameters {list(self.names)}: the estimate left the physically "
                                  "consistent set and no consistent previous estimate is known")
        prev = np.asarray(theta_prev, float)
        lo, hi = 0.0, 1.0
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            if self.check(prev + mid * (th - prev)):
                lo = mid
            else:
                hi = mid
        return prev + lo * (th - prev)
