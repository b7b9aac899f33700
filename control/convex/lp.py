"""The combination LP (6.6): find λ ≥ 0, Σλᵢ = 1, with Φ λ ≤ Ψ.

Φ_ij = φ_i(H̄_j) is specification i of sample closed loop j, Ψ_i = α_i its
bound (6.5). Because each φ_i is convex (Jensen, (6.1)),
φ_i(Σλ_j H̄_j) ≤ Σ_j λ_j φ_ij, so a feasible λ guarantees every specification
of the combined loop (6.10).

Objective (the thesis states none): maximize the smallest *relative* slack

    max t   s.t.  Σ_j Φ_ij λ_j + t |Ψ_i| ≤ Ψ_i  (all i),  Σλ_j = 1,  λ ≥ 0,

which is always feasible; (6.6) is feasible iff t* ≥ 0. It is solved with
scipy's HiGHS (``linprog(method="highs")``). When t* < 0 the multipliers
y ≥ 0 of the specification rows are a Farkas certificate of infeasibility of
(6.6): with μ = −min_j (Φᵀy)_j, Φᵀy + μ1 ≥ 0 and Ψᵀy + μ < 0, so every λ of
the simplex violates some specification i with y_i > 0. Those are the
specifications reported as conflicting (:attr:`LPResult.conflict`), the one of
largest weight y_i|Ψ_i| first; the certificate is checked before it is
reported.

The existence test (6.7) (Fu et al. 2003) is computed only as a diagnostic:
it is neither necessary nor sufficient for feasibility of (6.6)
(docs/departures.md §6); the LP decides.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linprog

from prr_dyn.errors import InputValueError

#: Certificates and feasibility are judged with this absolute tolerance on
#: the relative slack (HiGHS's default primal/dual feasibility tolerance is 1e-7).
LP_TOL = 1e-9


@dataclass(frozen=True)
class LPResult:
    feasible: bool
    lam: np.ndarray | None        # the maximin-slack λ (None if infeasible)
    min_slack: float              # t*: smallest relative slack (Ψ_i − (Φλ)_i)/|Ψ_i|
    values: np.ndarray            # Φ λ at the returned λ (or at the maximin λ if infeasible)
    conflict: tuple = ()          # names of the specifications the certificate points to
    certificate: np.ndarray | None = None   # y ≥ 0 (Farkas), if infeasible
    diagnostic_67: dict = field(default_factory=dict)
    names: tuple = ()
    cuts: int = 0                 # cutting planes used (:mod:`.multimodel`; 0 for (6.6) itself)
    best: np.ndarray | None = None  # the maximin-slack λ even if infeasible (the best compromise)

    def message(self) -> str:
        if self.feasible:
            return (f"feasible: lambda = {np.round(self.lam, 6).tolist()}, smallest relative "
                    f"slack {self.min_slack:.4g}")
        y = np.asarray(self.certificate, float)
        w = str(np.round(y, 6).tolist()) if y.size <= 12 else f"{int(np.sum(y > 0))} of {y.size} nonzero"
        return ("infeasible: no convex combination meets all specifications; the LP certificate "
                f"points to {', '.join(self.conflict)} (weights {w}; smallest relative slack "
                f"{self.min_slack:.4g})")


def condition_67(Phi, Psi) -> dict:
    """(6.7) as printed: F(Ψ) = (−1)^{m+1} det[[Ψᵀ, 1]; [Φᵀ, 1]] / det Φ ≥ 0 and
    α_i ≥ min_j φ_ij. Diagnostic only (not a feasibility test)."""
    Phi, Psi = np.asarray(Phi, float), np.asarray(Psi, float)
    m = Psi.size
    top = np.concatenate([Psi, [1.0]])
    rest = np.hstack([Phi.T, np.ones((m, 1))])
    dPhi = np.linalg.det(Phi)
    F = (-1) ** (m + 1) * np.linalg.det(np.vstack([top, rest])) / dPhi if dPhi != 0 else np.nan
    second = bool(np.all(Psi >= Phi.min(axis=1)))
    return {"F": float(F), "F_nonnegative": bool(F >= 0), "alpha_ge_min": second,
            "claims_feasible": bool(F >= 0 and second)}


def solve(Phi, Psi, names=None) -> LPResult:
    """Solve (6.6) with the maximin-slack objective (module docstring)."""
    Phi = np.asarray(Phi, float)
    Psi = np.asarray(Psi, float).ravel()
    if Phi.ndim != 2 or Phi.shape[0] != Psi.size or not (np.all(np.isfinite(Phi)) and np.all(np.isfinite(Psi))):
        raise InputValueError(f"Phi ({Phi.shape}) must be specs × samples and Psi ({Psi.shape}) "
                              "one finite bound per specification")
    if np.any(Psi == 0):
        raise InputValueError("a bound Psi_i = 0: the relative slack is undefined; scale that "
                              "specification so that its bound is nonzero")
    m_spec, m_samp = Phi.shape
    names = tuple(names) if names is not None else tuple(f"spec{i + 1}" for i in range(m_spec))
    scale = np.abs(Psi)
    lam, t, y = _maximin(Phi, Psi)
    diag = condition_67(Phi, Psi) if m_spec == m_samp else {}
    best = np.clip(lam, 0, None)
    best = best / best.sum()
    if t >= -LP_TOL:
        return LPResult(True, best, t, Phi @ best, diagnostic_67=diag, names=names, best=best)
    # deletion filter: an irreducible infeasible subset of the specification rows
    rows = [i for i in np.argsort(y * scale) if y[i] > 0]
    keep = list(rows)
    for i in rows:
        trial = [j for j in keep if j != i]
        if trial and _maximin(Phi[trial], Psi[trial])[1] < -LP_TOL:
            keep = trial
    _, _, y_sub = _maximin(Phi[keep], Psi[keep])
    y = np.zeros(m_spec)
    y[keep] = y_sub
    PhiTy = Phi.T @ y
    mu = -PhiTy.min()
    if not (np.all(PhiTy + mu >= -1e-12) and Psi @ y + mu < 0):
        raise InputValueError("the LP reports infeasibility but its certificate does not verify")
    w = y * scale
    order = [i for i in np.argsort(-w) if w[i] > 0]
    return LPResult(False, None, t, Phi @ lam, tuple(dict.fromkeys(names[i] for i in order)), y,
                    diagnostic_67=diag, names=names, best=best)


def _maximin(Phi, Psi):
    """(λ, t*, y): the maximin-slack LP and the multipliers y ≥ 0 of its
    specification rows, rescaled to a certificate for Φλ ≤ Ψ."""
    m_spec, m_samp = Phi.shape
    scale = np.abs(Psi)
    c = np.zeros(m_samp + 1)
    c[-1] = -1.0                                   # variables (λ, t): minimize −t
    A_ub = np.hstack([Phi / scale[:, None], np.ones((m_spec, 1))])
    A_eq = np.concatenate([np.ones(m_samp), [0.0]])[None, :]
    bounds = [(0, None)] * m_samp + [(None, None)]
    res = linprog(c, A_ub=A_ub, b_ub=Psi / scale, A_eq=A_eq, b_eq=[1.0], bounds=bounds,
                  method="highs")
    if res.status != 0:
        raise InputValueError(f"linprog failed: {res.message}")
    y = np.clip(-res.ineqlin.marginals, 0, None) / scale
    return res.x[:m_samp], float(res.x[-1]), y
