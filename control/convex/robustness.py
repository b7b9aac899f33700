"""Robustness of a C-S loop on the nonlinear 1 kHz run: the verdict on one
run (:func:`judge`). The runs themselves, the same experiment on the plants
of :func:`.mismatch.box_plants` (every vertex of the parameter box the
specification R assumes, and the payload), are simulations, above this
layer: :func:`prr_dyn.simulation.cs_report.box_runs`.

Per plant: whether the run is stable (it completes, its error stays finite
and is back inside the ST band over the last :data:`TAIL` s), and PPA and ST
measured as in the run report (true task pose, positional rows). R is not
judged per plant: it is the loop's ‖T*‖∞ against 1/M* over the whole box, a
property of the design (:mod:`.specs`). What the ``ch6-step`` design meets
over the box: docs/departures.md §6.
"""
from __future__ import annotations

import numpy as np

__all__ = ["TAIL", "judge"]

#: The final interval (s) over which a stable run must be back in the ST band.
TAIL = 0.05


def judge(pose, ref, prob) -> dict:
    """Stability, PPA (%) and ST (m) of one run's task ``pose`` (N, m)
    against the reference, on the positional rows ``prob.rows`` of the
    design's :class:`~.specs.SpecProblem` (module docstring)."""
    rows = list(getattr(prob, "rows", (0, 1)))
    err = np.linalg.norm(np.asarray(pose)[:, rows] - ref.x[:, rows], axis=1)
    after = ref.t >= prob.t_f + prob.settle_after - 1e-12
    tail = ref.t >= ref.t[-1] - TAIL - 1e-12
    stable = bool(np.all(np.isfinite(err)) and err[tail].max() <= prob.band)
    ppa = 100.0 * float(err.max()) / prob.translation
    st_v = float(err[after].max()) if after.any() else 0.0
    return {"stable": stable,
            "PPA": {"value": ppa, "bound": prob.ppa_bound, "met": bool(ppa <= prob.ppa_bound)},
            "ST": {"value": st_v, "bound": prob.band, "met": bool(st_v <= prob.band)}}
