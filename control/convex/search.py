"""The rule that picks the sample controllers of the C-S design (ch. 6.4).

The thesis gives its three samples without saying how they were found. The
rule used here (the continuous design's samples came from an earlier run of
it on a ζ grid that was not recorded; the 1 kHz design's are its result on
:data:`OMEGAS_DISCRETE` × :data:`ZETAS`):

1. candidates: synchronized PDs K_p = ω², K_d = 2ζω (1/s², 1/s) on a grid
   of ω (rad/s) and ζ, each evaluated on the design's loop
   (:meth:`.specs.SpecProblem.evaluate`); unstable loops are dropped;
2. a candidate is admissible if it meets at least one specification and
   not all (as in the thesis, no sample alone solves the problem);
3. the triple whose LP (6.6) has the largest smallest relative slack with
   every λᵢ ≥ :data:`LAMBDA_MIN` (each sample contributes) is chosen; samples are named
   H1, H2, H3 in order of (ω, ζ).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

from . import lp, specs
from .samples import SampleController

#: The grid of the continuous design's search (rad/s, 1).
OMEGAS_CONTINUOUS = (30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0)
#: The 1 kHz loop's PPA falls as 1/ω and no ω ≤ 100 rad/s meets it there
#: (measured: ≥ 0.0525 %), so the discrete search extends the grid to 200 rad/s.
OMEGAS_DISCRETE = OMEGAS_CONTINUOUS + (120.0, 150.0, 200.0)
ZETAS = (0.15, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0, 1.5, 2.0)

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
                   zetas=ZETAS, lambda_min: float = LAMBDA_MIN) -> SearchResult:
    """The rule of the module docstring on ``problem``'s loop."""
    coupling = np.asarray(coupling, float)
    n = coupling.shape[0]
    plant = problem.plant(n)
    bounds = problem.bounds
    cand = {}
    for w, z in itertools.product(omegas, zetas):
        cl = SampleController("c", w * w, 2 * z * w, coupling).closed_loop(plant)
        if cl.is_stable():
            v = problem.evaluate(cl, n)
            cand[(float(w), float(z))] = np.array([v[k] for k in specs.SPEC_NAMES])
    psi = np.array([bounds[k] for k in specs.SPEC_NAMES])
    adm = {k: v for k, v in cand.items() if np.any(v <= psi) and not np.all(v <= psi)}
    keep = sorted(adm)
    best = (-np.inf, None, None)
    # exact pruning: the LP's smallest relative slack is at most
    # min_i max_j (ψ_i − φ_ij)/|ψ_i| over the triple's samples j, so triples
    # are solved in decreasing order of that bound until it cannot win
    slack = np.array([(psi - adm[k]) / np.abs(psi) for k in keep]).reshape(len(keep), -1)
    tris = np.array(list(itertools.combinations(range(len(keep)), 3)), int).reshape(-1, 3)
    bound = slack[tris].max(axis=1).min(axis=1) if tris.size else np.zeros(0)
    for t in np.argsort(-bound, kind="stable"):
        if bound[t] <= max(best[0], 0.0):
            break
        tri = tuple(keep[i] for i in tris[t])
        res = lp.solve(np.array([adm[k] for k in tri]).T, psi, specs.SPEC_NAMES)
        if res.feasible and np.all(res.lam >= lambda_min) and res.min_slack > best[0]:
            best = (res.min_slack, tri, res.lam)
    if best[1] is None:
        raise InputValueError("no triple of admissible samples has a feasible LP with every "
                              f"sample used ({len(keep)} admissible candidates)")
    named = tuple((f"H{i + 1}", w, z) for i, (w, z) in enumerate(best[1]))
    return SearchResult(named, float(best[0]), best[2], {k: v.tolist() for k, v in cand.items()})
