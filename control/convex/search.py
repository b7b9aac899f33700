"""The rule that picks the sample controllers of the C-S design (ch. 6.4).

The thesis gives its three samples without saying how they were found. The
rule used here (for the continuous design and, re-run, for the 1 kHz one):

1. candidates: synchronized PDs K_p = ω², K_d = 2ζω (1/s², 1/s) on a grid
   of ω (rad/s) and ζ, each evaluated on the design's loop
   (:meth:`.specs.SpecProblem.evaluate`); unstable loops are dropped;
2. a candidate is admissible if it meets at least one specification and
   not all (as in the thesis, no sample alone solves the problem);
3. among the admissible candidates, only those not dominated by another
   admissible one in every specification are kept (replacing a dominated
   sample by its dominator never lowers the LP's slack);
4. the triple whose LP (6.6) has the largest smallest relative slack with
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
                   zetas=ZETAS) -> SearchResult:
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
    keep = [k for k, v in adm.items()
            if not any(np.all(u <= v) and np.any(u < v) for j, u in adm.items() if j != k)]
    best = (-np.inf, None, None)
    for tri in itertools.combinations(sorted(keep), 3):
        Phi = np.array([adm[k] for k in tri]).T
        res = lp.solve(Phi, psi, specs.SPEC_NAMES)
        if res.feasible and np.all(res.lam > LAMBDA_MIN) and res.min_slack > best[0]:
            best = (res.min_slack, tri, res.lam)
    if best[1] is None:
        raise InputValueError("no triple of admissible samples has a feasible LP with every "
                              f"sample used ({len(keep)} non-dominated admissible candidates)")
    named = tuple((f"H{i + 1}", w, z) for i, (w, z) in enumerate(best[1]))
    return SearchResult(named, float(best[0]), best[2], {k: v.tolist() for k, v in cand.items()})
