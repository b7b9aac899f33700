"""The multi-model LP of the discrete C-S design: (6.6) with PPA and ST
imposed on the loop of every plant the specification assumes (the nominal
plant, every vertex of the parameter box and the payload), pointwise in
time, instead of through Jensen's bound on each sample.

Why (6.6) is not enough. (6.6) asks Σⱼ λⱼ φᵢ(H̄ⱼ) ≤ αᵢ, which by Jensen
(6.1) bounds φᵢ(Σλⱼ H̄ⱼ). R = ‖T*‖∞ ≤ 1/M* (6.85) makes every plant of the
box stable (small gain, (6.73)-(6.78)) but bounds the loop's gain from ς to
v, not its error: at a vertex the loop sees a larger ς (the mass error
times the feed-forward acceleration) and nothing in (6.6) bounds the
resulting PPA. Imposing PPA over the vertices through Jensen fails for a
different reason: no synchronized PD of the grid on the 1 kHz loop meets
PPA at every vertex (the error of a 2 ms acceleration pulse builds up
before any feedback acts; docs/departures.md §6), so Σλⱼ φ_PPA(H̄ⱼ)
exceeds the bound for every λ, while the error of the combination itself,
in which the samples' errors partly cancel, can meet it.

Why it stays an LP. Each test signal ς_c (a plant's perturbation (6.49),
first order: :mod:`.specs`, "Robust test signals") drives the same discrete
closed loop as an exogenous input, and the Youla combination closes to
Σλⱼ H̄ⱼ exactly (:mod:`.youla`), so the combination's task error is

    Δx^c(t_k; λ) = Σⱼ λⱼ Δx_j^c(t_k),

affine in λ for every plant c and sample k. (The plant enters as a signal,
not as a change of the loop; the loop change (H_p⁻¹Ĥ − I)v it leaves out is
second order, and the run checks it: :mod:`.robustness`.) PPA and ST are
then the convex constraints ‖Δx^c(t_k; λ)‖₂ ≤ b^c_k
(:meth:`.specs.SpecProblem.pointwise_bounds`), R stays the row
Σλⱼ ‖T*_j‖∞ ≤ 1/M* (Jensen; ‖Σλⱼ T*_j‖∞ is no simpler to impose exactly).

Solution (Kelley's cutting planes). A norm constraint is the intersection
of the half-spaces u·Δx ≤ b over unit vectors u. Start from the cuts at the
worst sample of each signal for λ uniform; solve the LP of the cuts with the
maximin relative slack of :func:`.lp.solve`; at its λ evaluate the exact
relative slack 1 − ‖Δx^c(t_k; λ)‖/b^c_k; add, for each signal, the cut
u = Δx/‖Δx‖ at its most violated sample; stop when the LP's slack exceeds
the exact one by at most :data:`CUT_TOL`. The LP of a subset of cuts is a
relaxation: its slack bounds the exact one from above, so a negative LP
slack proves infeasibility (its Farkas certificate, checked by
:func:`.lp.solve`, is one of the full problem); the exact slack at the
returned λ is what :attr:`.lp.LPResult.min_slack` reports.

With the encoder (``gram``, :mod:`.noise`) each bound constrains
φ = ‖Δx^c(t_k; λ)‖ + κs√λ_max(Γ_k(λ)) instead of ‖Δx‖, still convex, and
each cut is its supporting hyperplane at λ (:func:`.noise.cut`).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from prr_dyn.errors import InputValueError

from . import lp, noise
from .hinf import hinf_norm
from .statespace import parallel

#: Stop when the cut LP's smallest relative slack exceeds the exact one by
#: at most this (an absolute tolerance on a relative slack).
CUT_TOL = 1e-7
MAX_ITER = 200


def _r_cut(T, lam, r_bound):
    """(‖Σλⱼ T*_j‖∞ / r_bound, cut row): the cut Re(aᴴ T*_j(e^{jωΔt}) b)/r_bound
    at the peak ω with σ_max's unit singular vectors a, b (Re(aᴴ M b) ≤
    σ_max(M) for every M, equality at λ)."""
    keep = [j for j in range(len(T)) if lam[j] > 0]
    h = hinf_norm(parallel([T[j] for j in keep], lam[keep]))
    w = h.frequency if np.isfinite(h.frequency) else 0.0
    Mj = np.array([Tj.freqresp([w])[0] for Tj in T])             # (m, n, n)
    U, _, Vh = np.linalg.svd(np.einsum("mij,m->ij", Mj, lam))
    a, b = U[:, 0], Vh[0].conj()
    return h.value / r_bound, np.real(np.einsum("i,mij,j->m", a.conj(), Mj, b)) / r_bound


def exact_slack(errors, bounds, lam, r_load, gram=None) -> tuple[float, np.ndarray, np.ndarray]:
    """(smallest relative slack, ratio (C, N) = φ/b, (u, w) the directions
    of :func:`.noise.worst`) at λ: errors (m, C, N, 2) m, bounds (C, N) m, r_load the
    combination's R·M*, gram the encoder's (κs)²Γ^{jl} (:func:`.noise.cross_gram`;
    None: φ = ‖Δx‖)."""
    V = np.einsum("mcnd,m->cnd", errors, lam)
    phi, u, w = noise.worst(V, None if gram is None else noise.gram_at(gram, lam))
    with np.errstate(divide="ignore"):
        ratio = phi / bounds
    return float(min(1.0 - ratio.max(), 1.0 - r_load)), ratio, (u, w)


def solve(errors, T, bounds, spec, r_bound: float, names=("PPA", "ST", "R"),
          gram=None) -> lp.LPResult:
    """The multi-model LP (module docstring). errors (m, C, N, 2): sample
    j's Δx_xy for test signal c at sample k (m); T: the samples' T*
    (:func:`.samples.T_star`, discrete); bounds (C, N): b^c_k (m, inf where
    unconstrained); spec (C, N): the name of the specification each bound
    belongs to; r_bound: 1/M*. Returns an :class:`.lp.LPResult` whose
    ``values`` are the combination's loads per specification (largest
    ‖Δx‖/b, with the encoder φ/b, over its bounds, ‖Σλⱼ T*_j‖∞ M*; ≤ 1 is met) and ``cuts`` the
    number of cuts used. ``gram`` (m, m, N, 2, 2): the encoder's share
    (:func:`.noise.cross_gram`), added to every PPA and ST bound (the
    reading error is the same at every plant)."""
    errors = np.asarray(errors, float)
    bounds = np.asarray(bounds, float)
    T = list(T)
    if errors.ndim != 4 or errors.shape[3] < 1 or errors.shape[1:3] != bounds.shape \
            or len(T) != errors.shape[0] or np.shape(spec) != bounds.shape:
        raise InputValueError(f"multimodel.solve: errors {errors.shape} must be (m, C, N, d) with "
                              f"bounds and spec (C, N) {bounds.shape} and one T* per sample ({len(T)})")
    if not (np.all(np.isfinite(errors)) and np.all(bounds > 0) and r_bound > 0):
        raise InputValueError("multimodel.solve: errors must be finite, bounds > 0")
    m = errors.shape[0]
    spec = np.asarray(spec, dtype=object)
    rows, labels = [], []

    def add_cuts(lam, ratio, dirs, r_load, r_row, t_ref):
        u, w = dirs
        added = 0
        for c in range(ratio.shape[0]):
            k = int(np.argmax(ratio[c]))
            if ratio[c, k] > 0 and 1.0 - ratio[c, k] < t_ref - CUT_TOL:
                G_k, w_k = (None, None) if gram is None else (gram[:, :, k], w[k])
                rows.append(noise.cut(errors[:, c, k], G_k, lam, u[c, k], w_k) / bounds[c, k])
                labels.append(spec[c, k])
                added += 1
        if 1.0 - r_load < t_ref - CUT_TOL:
            rows.append(r_row)
            labels.append("R")
            added += 1
        return added

    lam = np.full(m, 1.0 / m)
    r_load, r_row = _r_cut(T, lam, r_bound)
    add_cuts(lam, *exact_slack(errors, bounds, lam, r_load, gram)[1:], r_load, r_row, np.inf)
    for _ in range(MAX_ITER):
        res = lp.solve(np.array(rows), np.ones(len(rows)), tuple(labels))
        if not res.feasible:
            return replace(res, values=np.full(3, np.nan), names=tuple(names), cuts=len(rows))
        lam = res.lam
        r_load, r_row = _r_cut(T, lam, r_bound)
        t, ratio, u = exact_slack(errors, bounds, lam, r_load, gram)
        if res.min_slack - t <= CUT_TOL or add_cuts(lam, ratio, u, r_load, r_row, res.min_slack) == 0:
            vals = np.array([ratio[spec == k].max() if np.any(spec == k) else 0.0
                             for k in names[:2]] + [r_load])
            return lp.LPResult(bool(t >= -lp.LP_TOL), lam, t, vals, names=tuple(names),
                               cuts=len(rows), best=lam)
    raise InputValueError(f"multimodel.solve: no convergence in {MAX_ITER} cutting-plane iterations")


def for_problem(problem, errors, T, loops=None) -> lp.LPResult:
    """:func:`solve` with the bounds of a :class:`.specs.SpecProblem`:
    errors (m, C, N, 2) the samples' :meth:`~.specs.SpecProblem.case_errors`;
    ``loops``: the samples' closed loops, for the encoder's share
    (:meth:`~.specs.SpecProblem.noise_gram`; None: left out)."""
    b, spec = problem.pointwise_bounds()
    gram = None if loops is None else problem.noise_gram(loops, loops[0].shape[0] // 3)
    return solve(errors, T, b, spec, problem.r_bound, gram=gram)
