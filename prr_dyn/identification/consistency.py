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
   norm (eigenvalues clipped at 0), mapped back to π_b: always, by the
   fixed-operation :func:`body_projection` (:data:`JACOBI_SWEEPS` cyclic
   Jacobi sweeps of the 4 × 4 J, a CasADi function that the compiled A-S
   law evaluates too; a J without negative eigenvalue is left as it is);
3. *friction coefficients* (columns of the set's friction map F that no
   body uses, :func:`~prr_dyn.identification.friction.friction_set`):
   clipped at 0 — b, F_c, F_s ≥ 0 (N s/m | N m s/rad, N | N m) is the
   physical set of the drive friction; the pseudo-inertias do not involve
   them;
4. a check of every body touched by θ (λ_min(J_b) ≥ −tol · max(tr J_b, s_b),
   s_b the trace of the body's pseudo-inertia at the set's nominal θ: the
   round-off of a fixed part π_fixed = π − E θ_nominal that is zero in exact
   arithmetic, e.g. a body whose whole mass is estimated, is not counted as
   an inconsistency, so that on a set of mass parameters alone the projection
   is the clip of step 1 at every θ, the fixed-operation form a compiled law
   evaluates); if one is still outside (a set of
   another structure), the result is the point of the segment from the
   previous estimate (in Θ) to the candidate that is farthest along it and
   still in Θ (bisection): never outside Θ, for any parameter set.
"""
from __future__ import annotations

import hashlib

import casadi as ca
import numpy as np

from prr_dyn.errors import InputValueError
from prr_dyn.symbolic.fast import FastFunction

__all__ = ["pseudo_inertia", "parameters_of_pseudo_inertia", "is_consistent", "jacobi_eigh",
           "body_projection", "ConsistencyProjection", "CONSISTENCY_TOLERANCE", "JACOBI_SWEEPS"]

#: A pseudo-inertia counts as PSD if its smallest eigenvalue is ≥ −this ×
#: its trace: the round-off of π assembled from kg and kg m² entries.
CONSISTENCY_TOLERANCE = 1e-12

#: Cyclic Jacobi sweeps (6 rotations each) of :func:`jacobi_eigh`: the
#: off-diagonal mass of a symmetric 4 × 4 falls quadratically once the
#: rotations are small; 6 sweeps leave it at round-off (≤ 1e-15 ‖J‖, tests
#: against LAPACK's eigh, clustered and repeated eigenvalues included).
JACOBI_SWEEPS = 6

#: Bisection steps of step 4: the segment parameter to 2⁻⁴⁰ ≈ 1e-12.
BISECTION_STEPS = 40


def pseudo_inertia(pi) -> np.ndarray:
    """J (…, 4, 4) of body parameters π (…, 10) (module docstring)."""
    pi = np.asarray(pi, float)
    m, h = pi[..., 0], pi[..., 1:4]
    xx, xy, yy, xz, yz, zz = (pi[..., k] for k in range(4, 10))
    inertia = np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1),
                  np.stack([xz, yz, zz], -1)], -2)
    tr = xx + yy + zz
    J = np.zeros(pi.shape[:-1] + (4, 4))
    J[..., :3, :3] = 0.5 * tr[..., None, None] * np.eye(3) - inertia
    J[..., :3, 3] = h
    J[..., 3, :3] = h
    J[..., 3, 3] = m
    return J


def parameters_of_pseudo_inertia(J) -> np.ndarray:
    """π (10,) of a pseudo-inertia J (4, 4): the inverse of :func:`pseudo_inertia`
    (Σ = ½ tr(I) 1 − I gives I = tr(Σ) 1 − Σ)."""
    J = 0.5 * (np.asarray(J, float) + np.asarray(J, float).T)
    S = J[:3, :3]
    inertia = np.trace(S) * np.eye(3) - S
    return np.array([J[3, 3], *J[:3, 3], inertia[0, 0], inertia[0, 1], inertia[1, 1],
                     inertia[0, 2], inertia[1, 2], inertia[2, 2]])


def jacobi_eigh(A, sweeps: int = JACOBI_SWEEPS):
    """(λ (n,), V (n, n)) with A ≈ V diag(λ) Vᵀ of a symmetric n × n CasADi
    SX matrix: ``sweeps`` cyclic Jacobi sweeps, every rotation executed
    (no convergence test: fixed operations, branch-free; a zero pivot
    a_pq = 0 gives the identity rotation). Rotation (p, q):
    θ = (a_qq − a_pp)/(2 a_pq), t = sgn θ/(|θ| + √(θ² + 1)), c = 1/√(t² + 1), s = t c."""
    n = A.shape[0]
    a = [[A[i, j] for j in range(n)] for i in range(n)]
    v = [[ca.SX(1.0 if i == j else 0.0) for j in range(n)] for i in range(n)]
    for _ in range(sweeps):
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq, app, aqq = a[p][q], a[p][p], a[q][q]
                zero = apq == 0
                th = (aqq - app) / ca.if_else(zero, 1.0, 2.0 * apq)
                t = ca.if_else(th >= 0, 1.0, -1.0) / (ca.fabs(th) + ca.sqrt(th * th + 1.0))
                t = ca.if_else(zero, 0.0, t)
                c = 1.0 / ca.sqrt(t * t + 1.0)
                sn = t * c
                for k in range(n):
                    if k in (p, q):
                        continue
                    akp, akq = a[k][p], a[k][q]
                    a[k][p] = a[p][k] = c * akp - sn * akq
                    a[k][q] = a[q][k] = sn * akp + c * akq
                a[p][p], a[q][q] = app - t * apq, aqq + t * apq
                a[p][q] = a[q][p] = ca.SX(0.0)
                for k in range(n):
                    vkp, vkq = v[k][p], v[k][q]
                    v[k][p], v[k][q] = c * vkp - sn * vkq, sn * vkp + c * vkq
    return ca.vertcat(*[a[i][i] for i in range(n)]), ca.SX(ca.blockcat(v))


_BODY = []

#: fixed_floor per parameter-set content (controllers of one set share it)
_FLOORS = {}


def body_projection() -> ca.Function:
    """π_b (10,) ↦ π_b⁺ (10,): π_b itself if every eigenvalue of J(π_b) is ≥ 0,
    else the body whose pseudo-inertia is V max(Λ, 0) Vᵀ, J(π_b) = V Λ Vᵀ by
    :func:`jacobi_eigh` (the nearest PSD J in the Frobenius norm, step 2 of
    the module docstring; both branches computed, one selected). J(π) and its inverse are
    linear maps (:func:`pseudo_inertia`, :func:`parameters_of_pseudo_inertia`),
    applied as constant matrices. One SX function: the Python projection
    evaluates it, the compiled A-S law inlines it."""
    if not _BODY:                  # [the SX function, its fast numeric call]
        M = np.stack([pseudo_inertia(e).reshape(16, order="F") for e in np.eye(10)], axis=1)
        P = np.stack([parameters_of_pseudo_inertia(e.reshape(4, 4, order="F")) for e in np.eye(16)],
                     axis=1)
        pi = ca.SX.sym("pi", 10)
        J = ca.reshape(ca.mtimes(ca.DM(M), pi), 4, 4)
        lam, V = jacobi_eigh(J)
        Jp = ca.mtimes(ca.mtimes(V, ca.diag(ca.fmax(lam, 0.0))), V.T)
        out = ca.if_else(ca.mmin(lam) >= 0, pi, ca.mtimes(ca.DM(P), ca.vec(Jp)))
        _BODY.append(ca.Function("body_projection", [pi], [ca.cse(out)], ["pi"], ["pi_psd"]))
    return _BODY[0]


def _body_call(pi) -> np.ndarray:
    """:func:`body_projection` of one body's π (10,), numerically (a copy)."""
    f = body_projection()
    if len(_BODY) == 1:
        _BODY.append(FastFunction(f))
    return _BODY[1](pi).copy()


def _psd(J, tol=CONSISTENCY_TOLERANCE, floor=0.0) -> np.ndarray:
    """Per matrix of a stack (…, 4, 4): λ_min ≥ −tol·max(tr, floor, tiny)
    (``floor``: a per-matrix scale, kg, broadcast against the stack)."""
    ev = np.linalg.eigvalsh(J)
    scale = np.maximum(np.maximum(np.trace(J, axis1=-2, axis2=-1), floor), 1e-300)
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
        #: s_b (kg) per body of ``bodies``: tr J at the nominal θ (module docstring, step 4)
        nominal = np.asarray(getattr(pset, "nominal", np.zeros(E.shape[1])), float)
        self.scale = np.abs(np.trace(pseudo_inertia(self._body_pi(nominal)), axis1=-2, axis2=-1))
        fr = getattr(pset, "friction", None)
        #: columns that set friction coefficients only (clipped at 0)
        self.friction_columns = np.array([], int) if fr is None else \
            np.setdiff1d(fr.columns, np.flatnonzero(np.any(E != 0, axis=0)))

    def fixed_floor(self):
        """The floor f (p,) of the projection's fixed-operation form — θ ↦
        max(θ, f) (0 on the mass and friction columns, −∞ on the full
        bodies'), then :func:`body_projection` of each full body — or None if
        the projection may bisect. It never does when every column is a mass,
        friction or full-body column and θ = 0 is consistent: masses ≥ 0 on
        consistent unit bodies plus a consistent fixed part are consistent,
        and a full body's J⁺ is PSD to round-off. Computed once."""
        if "_floor" not in self.__dict__:
            key = hashlib.sha256(self.E.tobytes() + self.fixed.tobytes() + self.scale.tobytes()
                                 + self.friction_columns.tobytes()).hexdigest()
            if key not in _FLOORS:
                _FLOORS[key] = self._fixed_floor()
            self._floor = _FLOORS[key]
        return self._floor

    def _fixed_floor(self):
        p = self.E.shape[1]
        full = np.concatenate([c for _, c in self.full_bodies]) if self.full_bodies \
            else np.array([], int)
        cols = np.union1d(np.union1d(self.mass_columns, self.friction_columns), full)
        floor = np.zeros(p)
        floor[full.astype(int)] = -np.inf
        return floor if cols.size == p and self._zero_ok() else None

    def _zero_ok(self) -> bool:
        """θ = 0 on mass and friction columns, the full bodies projected, is in Θ."""
        th = np.zeros(self.E.shape[1])
        for _, cols in self.full_bodies:
            th[cols] = _body_call(th[cols])
        return self.check(th)

    def _body_pi(self, theta) -> np.ndarray:
        return (self.E @ theta + self.fixed).reshape(-1, 10)[self.bodies]

    def check(self, theta) -> bool:
        """Whether θ is in Θ (and its friction coefficients ≥ 0)."""
        theta = np.asarray(theta, float)
        return bool(_psd(pseudo_inertia(self._body_pi(theta)), floor=self.scale).all()) \
            and bool(np.all(theta[self.friction_columns] >= 0))

    def __call__(self, theta, theta_prev=None) -> np.ndarray:
        """The projected θ (a new array)."""
        th = np.array(theta, float)
        if self.mass_columns.size:
            th[self.mass_columns] = np.maximum(th[self.mass_columns], 0.0)
        th[self.friction_columns] = np.maximum(th[self.friction_columns], 0.0)
        for _, cols in self.full_bodies:
            th[cols] = _body_call(th[cols])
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
