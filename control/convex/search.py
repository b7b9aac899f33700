"""The rule that picks the sample controllers of the C-S design (ch. 6.4).

The thesis gives its three samples without saying how they were found. The
rule used here:

1. candidates: synchronized PDs K_p = ω², K_d = 2ζω (1/s², 1/s) on a grid
   of ω (rad/s) and ζ, each evaluated on the design's loop
   (:meth:`.specs.SpecProblem.evaluate`); unstable loops are dropped;
2. a candidate is admissible if it meets at least one specification and
   not all (as in the thesis, no sample alone solves the problem);
3. the triple whose LP has the largest smallest relative slack with every
   λᵢ ≥ :data:`LAMBDA_MIN` (each sample contributes) is chosen; samples are
   named H1, H2, H3 in order of (ω, ζ). The LP is the design's: (6.6) on
   the continuous loop, the multi-model LP of :mod:`.multimodel` on the
   1 kHz loop. Triples are solved in decreasing order of an upper bound of
   their slack and the search stops when the bound cannot beat the best
   (or a time limit is reached: then the best of the triples solved).

The samples of the designs and how they were found: docs/controllers.md,
"cs".
"""
from __future__ import annotations

import itertools
import time
from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

from . import lp, multimodel, specs
from .noise import cross_gram, impulse_responses
from .samples import SampleController, T_star

#: The grid of the continuous design's search (rad/s, 1).
OMEGAS_CONTINUOUS = (30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0)
#: The 1 kHz loop's PPA falls as 1/ω and no ω ≤ 100 rad/s meets it there
#: (measured: ≥ 0.0525 %), so the discrete search extends the grid to 200 rad/s.
OMEGAS_DISCRETE = OMEGAS_CONTINUOUS + (120.0, 150.0, 200.0, 250.0, 300.0)
ZETAS = (0.15, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0, 1.5, 2.0)
#: The discrete grid's ζ: the multi-model LP's best triples use ζ = 3 (well
#: damped low-ω samples that shape the combination's R).
ZETAS_DISCRETE = ZETAS + (3.0,)

#: Every sample must carry at least this share of the combination (λᵢ ≥ 5 %):
#: with a bare λᵢ > 0 the search picks triples in which one sample has
#: λ ≈ 2e-4, a pair in all but name.
LAMBDA_MIN = 0.05


@dataclass(frozen=True)
class SearchResult:
    """samples: ((name, ω, ζ), …) chosen; slack: the LP's smallest relative
    slack; lam: its λ; candidates: {(ω, ζ): spec values} of every stable one."""
    samples: tuple
    slack: float
    lam: np.ndarray
    candidates: dict


def search_samples(problem: specs.SpecProblem, coupling, omegas=OMEGAS_DISCRETE,
                   zetas=ZETAS_DISCRETE, lambda_min: float = LAMBDA_MIN,
                   max_seconds: float | None = None) -> SearchResult:
    """The rule of the module docstring on ``problem``'s loop (the 1 kHz
    loop's LP is the multi-model LP of :mod:`.multimodel`, the continuous
    loop's (6.6)); ``max_seconds``: stop solving triples after this wall
    time (s) and return the best so far (None: until the bound stops it)."""
    coupling = np.asarray(coupling, float)
    n = coupling.shape[0]
    plant = problem.plant(n)
    bounds = problem.bounds
    cand, errs, loops = {}, {}, {}
    for w, z in itertools.product(omegas, zetas):
        cl = SampleController("c", w * w, 2 * z * w, coupling).closed_loop(plant)
        if cl.is_stable():
            e = problem.case_errors(cl, n)
            v = problem.evaluate(cl, n, errors=e)
            cand[(float(w), float(z))] = np.array([v[k] for k in specs.SPEC_NAMES])
            errs[(float(w), float(z))] = e
            loops[(float(w), float(z))] = cl
    psi = np.array([bounds[k] for k in specs.SPEC_NAMES])
    keep = sorted(k for k, v in cand.items() if np.any(v <= psi) and not np.all(v <= psi))
    if problem.discrete:
        bound, solve = _multimodel_bounds(problem, keep, cand, errs, loops)
    else:
        bound, solve = _jensen_bounds(psi, keep, cand)
    tris = np.array(list(itertools.combinations(range(len(keep)), 3)), int).reshape(-1, 3)
    ub = bound(tris) if tris.size else np.zeros(0)
    best = (-np.inf, None, None)
    # exact pruning: ub is an upper bound of each triple's smallest relative
    # slack, so triples are solved in decreasing order of it until it cannot win
    start = time.perf_counter()
    for t in np.argsort(-ub, kind="stable"):
        if ub[t] <= max(best[0], 0.0):
            break
        if max_seconds is not None and time.perf_counter() - start > max_seconds:
            break
        tri = tuple(keep[i] for i in tris[t])
        res = solve(tri)
        if res.feasible and np.all(res.lam >= lambda_min) and res.min_slack > best[0]:
            best = (res.min_slack, tri, res.lam)
    if best[1] is None:
        raise InputValueError("no triple of admissible samples has a feasible LP with every "
                              f"sample used ({len(keep)} admissible candidates)")
    named = tuple((f"H{i + 1}", w, z) for i, (w, z) in enumerate(best[1]))
    return SearchResult(named, float(best[0]), best[2], {k: v.tolist() for k, v in cand.items()})


def _jensen_bounds(psi, keep, cand):
    """(6.6): the smallest relative slack is at most min_i max_j (ψ_i − φ_ij)/|ψ_i|."""
    slack = np.array([(psi - cand[k]) / np.abs(psi) for k in keep]).reshape(len(keep), -1)

    def bound(tris):
        return slack[tris].max(axis=1).min(axis=1)

    def solve(tri):
        return lp.solve(np.array([cand[k] for k in tri]).T, psi, specs.SPEC_NAMES)
    return bound, solve


def _multimodel_bounds(problem, keep, cand, errs, loops):
    """The multi-model LP: every cut u·Δx ≤ b is implied by the constraints,
    so for a fixed set of cuts (each candidate's own worst sample of each
    test signal, in its error's direction) the slack is at most
    min over cuts of max over the triple of (1 − u·Δx_j/b). (R gives no
    such bound: ‖Σλⱼ T*_j‖∞ can be below every ‖T*_j‖∞; the encoder's share
    only lowers the slack, so the bound holds with it.)"""
    n = loops[keep[0]].shape[0] // 3
    b, spec = problem.pointwise_bounds()
    E = np.array([errs[k] for k in keep])                       # (m, C, N, 2)
    with np.errstate(divide="ignore"):
        ratio = np.linalg.norm(E, axis=3) / b[None]
    rows = []
    for j in range(len(keep)):
        for c in range(E.shape[1]):
            k = int(np.argmax(ratio[j, c]))
            if ratio[j, c, k] > 0:
                u = E[j, c, k] / np.linalg.norm(E[j, c, k])
                rows.append(1.0 - E[:, c, k] @ u / b[c, k])
    S = np.array(rows)                                          # (cuts, m) slacks
    T = [T_star(loops[k], n).minreal() for k in keep]
    H = impulse_responses([loops[k] for k in keep], problem.t, n) if problem.encoder else None

    def bound(tris):
        out = np.empty(len(tris))
        for a in range(0, len(tris), 4096):
            tr = tris[a:a + 4096]
            out[a:a + 4096] = S[:, tr].max(axis=2).min(axis=0)
        return out

    def solve(tri):
        idx = [keep.index(k) for k in tri]
        gram = None if H is None else cross_gram(H[idx], problem.J_task, problem.encoder.scale)
        return multimodel.solve(E[idx], [T[i] for i in idx], b, spec, problem.r_bound, gram=gram)
    return bound, solve
