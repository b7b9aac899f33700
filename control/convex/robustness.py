"""Robustness of a C-S loop on the nonlinear 1 kHz run: the same experiment
on the plants of :func:`.mismatch.box_plants` (every vertex of the
parameter box the specification R assumes, and the payload).

At each plant the controller model keeps the URDF masses (no payload) and
takes the plant's drive inertia (the runner's default: the armature is a
datasheet value the model knows; the masses are what it does not know).
Per plant: whether the run is stable (it completes, its error stays finite
and is back inside the ST band over the last :data:`TAIL` s), and PPA and ST
measured as in :mod:`.controller` (true platform pose). R is not judged
per plant: it is the loop's ‖T*‖∞ against 1/M* over the whole box, a
property of the design (:mod:`.specs`). ``seeds`` repeats the runs over
encoder noise seeds. What the ``ch6-step`` design meets over the box:
docs/departures.md §6.
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import PrrDynError

from . import specs

#: The final interval (s) over which a stable run must be back in the ST band.
TAIL = 0.05


def box_runs(setup, design: str = "discrete", sample: str | None = None, box=None,
             problem=None, seeds=None, sensors=None, design_options=None) -> dict:
    """{plant name: {"stable", "PPA", "ST"}} of the cs loop (combination, or
    ``sample``) of ``design`` on every plant of :func:`.mismatch.box_plants`
    (with the payload); PPA, ST as {value, bound, met}. The runs go through
    the compiled batch (:func:`prr_dyn.simulation.batch.simulate_batch`),
    one call per drive inertia (the controller model takes the plant's).
    ``problem``: the design's :class:`.specs.SpecProblem` (t_f, bounds;
    default built from ``setup``). ``seeds`` (a list of encoder seeds):
    {plant name: [one entry per seed]} instead; ``sensors``: the runs'
    SensorConfig (default the simulator's); ``design_options``: further
    options of the design (e.g. ``{"kappa": 0.5}``)."""
    from prr_dyn.simulation.batch import simulate_batch
    from prr_dyn.thesis import experiments
    mech, ref = setup.mech, setup.reference
    opts = {"with_summary": False, "design": design, **(design_options or {})}
    if sample is not None:
        opts["sample"] = sample
    plants = specs.box_plants(mech, box, payload_pi=experiments.payload_pi(mech))
    groups = {}
    for name, plant in plants.items():
        groups.setdefault(tuple(plant.armature), []).append(name)
    if problem is None:
        from .design import problem as make_problem
        problem = make_problem(setup, discrete=design == "discrete")
    seed_list = [None] if seeds is None else list(seeds)
    out = {}
    for names in groups.values():
        runs = [(k, s) for k in names for s in seed_list]
        try:
            batch = simulate_batch(setup, "cs", controller_options=opts, sensors=sensors,
                                   plants=[plants[k] for k, _ in runs], signals=True,
                                   seeds=None if seeds is None else [s for _, s in runs])
        except PrrDynError as exc:
            bad = {"stable": False, "error": str(exc)}
            out.update({k: bad if seeds is None else [bad] * len(seed_list) for k in names})
            continue
        for (name, _), res in zip(runs, batch.results, strict=True):
            entry = judge(res.pose, ref, problem)
            if seeds is None:
                out[name] = entry
            else:
                out.setdefault(name, []).append(entry)
    return {k: out[k] for k in plants}


def judge(pose, ref, prob) -> dict:
    """Stability, PPA and ST of one run's platform ``pose`` (N, 3) against
    the reference (module docstring)."""
    err = np.linalg.norm(pose[:, :2] - ref.x[:, :2], axis=1)
    after = ref.t >= prob.t_f + prob.settle_after - 1e-12
    tail = ref.t >= ref.t[-1] - TAIL - 1e-12
    stable = bool(np.all(np.isfinite(err)) and err[tail].max() <= prob.band)
    ppa = 100.0 * float(err.max()) / prob.translation
    st_v = float(err[after].max()) if after.any() else 0.0
    return {"stable": stable,
            "PPA": {"value": ppa, "bound": prob.ppa_bound, "met": bool(ppa <= prob.ppa_bound)},
            "ST": {"value": st_v, "bound": prob.band, "met": bool(st_v <= prob.band)}}
