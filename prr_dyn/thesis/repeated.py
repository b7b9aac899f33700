"""The repeated runs of ``prr-dyn reproduce``: intervals and claims.

Every comparison of the report (a preset, with or without payload, under
its controllers) runs N times on every plant profile
(:mod:`prr_dyn.simulation.plants`: ``ideal`` and the others): replicate
r = 0 … N−1 has its encoder noise seed and plant variation derived from
its key (:mod:`prr_dyn.sweep.keys`), the same for every controller, so the
controllers are compared on the same noise and the same plants. The runs
go through the sweep machinery (:func:`prr_dyn.sweep.runner.execute`, in
this process: one ``simulate_batch`` call per preset and controller).

Each metric is reported as mean ± half-width of its 95 % Student-t
interval over the N runs; each claim "A beats B" (on the largest max-abs
joint error, ``max_joint_error_mm`` of :func:`prr_dyn.simulation.metrics.compute`)
is judged on the paired differences (:func:`prr_dyn.simulation.statistics.paired_claim`):
holds, fails, or not distinguishable.
"""
from __future__ import annotations

__all__ = ["DEFAULT_RUNS", "QUICK_RUNS", "METRIC", "CLAIMS", "check_runs", "run_specs", "Repeated",
           "run", "GAMMA0_CLAIM", "gamma0_claims"]

#: Repetitions of every comparison (noise seeds × plant variations).
DEFAULT_RUNS = 30
#: Repetitions in ``--quick`` mode (enough for an interval, a smoke test only).
QUICK_RUNS = 3
#: The metric the claims compare (mm: the P-R-R's joints are prismatic).
METRIC = "max_joint_error_mm"
#: (A, B, claim "A beats B") wherever both controllers ran.
CLAIMS = (("sync", "pid", "synchronized beats PID"), ("as", "adaptive", "A-S beats adaptive"),
          ("adaptive", "pid", "adaptive beats PID"))


def check_runs(runs) -> int:
    """``runs`` if it is an integer >= 2, else :class:`~prr_dyn.errors.InputValueError`."""
    from prr_dyn.errors import InputValueError
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 2:
        raise InputValueError(f"--runs must be an integer >= 2 (an interval needs 2 runs), got {runs!r}")
    return runs


def run_specs(comparisons, plants, runs: int, duration=None) -> list:
    """The :class:`~prr_dyn.sweep.keys.RunSpec` of every (preset, payload,
    controllers) of ``comparisons`` on every plant of ``plants``, replicates
    0 … ``runs`` − 1, references cut to ``duration`` s (None: whole)."""
    from prr_dyn.sweep.keys import RunSpec
    return [RunSpec(name, payload, c, (), plant, r, None, duration)
            for name, payload, ctrls in comparisons for c in ctrls for plant in plants
            for r in range(runs)]


class Repeated:
    """The rows of the repeated runs, looked up by (preset, payload, plant,
    controller); ``runs``: repetitions per comparison; ``plants``: profiles."""

    def __init__(self, rows, runs: int, plants):
        self.rows, self.runs, self.plants = rows, runs, list(plants)
        self._by = {}
        for r in rows:
            self._by.setdefault((r["experiment"], r["payload"], r["plant"], r["controller"]),
                                {})[r["replicate"]] = r

    def values(self, name, payload, plant, controller, metric) -> list:
        """The metric over the replicates, in replicate order."""
        by = self._by[(name, payload, plant, controller)]
        return [by[k][metric] for k in sorted(by)]

    def interval(self, name, payload, plant, controller, metric):
        from prr_dyn.simulation.statistics import mean_ci
        return mean_ci(self.values(name, payload, plant, controller, metric),
                       name=f"{name} {controller} {metric} on plant {plant}")

    def cell(self, name, payload, plant, controller, metric) -> str:
        """"mean ± half-width" of the metric (4 decimals)."""
        ci = self.interval(name, payload, plant, controller, metric)
        return f"{ci.mean:.4f} ± {ci.half_width:.4f}"

    def claims(self, label, name, payload, controllers) -> list:
        """The :class:`~prr_dyn.simulation.statistics.Claim` of every pair
        of :data:`CLAIMS` that ran, on every plant."""
        from prr_dyn.simulation.statistics import paired_claim
        out = []
        for plant in self.plants:
            for a, b, text in CLAIMS:
                if a in controllers and b in controllers:
                    out.append(paired_claim(f"{text} ({METRIC})",
                                            self.values(name, payload, plant, a, METRIC),
                                            self.values(name, payload, plant, b, METRIC),
                                            metric=METRIC, context=f"{label}, plant {plant}"))
        return out


def run(comparisons, runs: int, *, duration=None, bar=None) -> Repeated:
    """Run :func:`run_specs` of ``comparisons`` on every plant profile
    (in this process, every CPU), updating ``bar``."""
    from prr_dyn.simulation.plants import profile_names
    from prr_dyn.sweep.runner import execute
    plants = profile_names()
    specs = run_specs(comparisons, plants, check_runs(runs), duration)
    return Repeated(execute(specs, scheduler="synchronous", progress=False, bar=bar), runs, plants)


#: The claim of the thesis's own definition of its adaptive controller (§5.4.1):
#: the A-S law with Γ = 0 at A-S's gains otherwise.
GAMMA0_CLAIM = "A-S beats adaptive at A-S's gains with Γ = 0"


def gamma0_claims(comparisons, stats: Repeated, *, duration=None, bar=None) -> list:
    """"A-S beats adaptive" judged the thesis's way: adaptive at A-S's gains.

    Parameters
    ----------
    comparisons : sequence
        (preset, payload, controllers) of the report; those with both
        ``as`` and ``adaptive`` are judged.
    stats : Repeated
        The repeated runs (:func:`run`): A-S's values, and adaptive's
        where its tuned gains are A-S's (then no run is added).
    duration : float, optional
        References cut to this many s (as the repeated runs).
    bar : optional
        A progress bar to update with the added runs.

    Returns
    -------
    list of Claim
        One per comparison and plant, on the paired differences of
        :data:`METRIC` (mm) over the same replicates; ``context`` says
        whether adaptive's runs are the tuned ones (same gains) or added.
    """
    from prr_dyn.control.registry import layered_options
    from prr_dyn.simulation.statistics import paired_claim
    from prr_dyn.sweep.keys import RunSpec
    from prr_dyn.sweep.runner import execute
    from prr_dyn.thesis import experiments
    jobs, added = [], []
    for name, payload, ctrls in comparisons:
        if not {"as", "adaptive"} <= set(ctrls):
            continue
        exp = experiments.get(name)
        for plant in stats.plants:
            g_as = layered_options("as", exp, plant)[0]
            same = layered_options("adaptive", exp, plant)[0] == g_as
            jobs.append((name, payload, plant, g_as, same))
            if not same:
                added += [RunSpec(name, payload, "adaptive", tuple(sorted(g_as.items())), plant, r, None, duration)
                          for r in range(stats.runs)]
    rows = execute(added, scheduler="synchronous", progress=False, bar=bar) if added else []
    extra = {}
    for r in rows:
        extra.setdefault((r["experiment"], r["payload"], r["plant"]), {})[r["replicate"]] = r[METRIC]
    out = []
    for name, payload, plant, g_as, same in jobs:
        b = stats.values(name, payload, plant, "adaptive", METRIC) if same else \
            [v for _, v in sorted(extra[(name, payload, plant)].items())]
        label = f"{name}{'-payload' if payload else ''}"
        how = "the tuned runs: same gains" if same else f"added runs at {g_as}"
        out.append(paired_claim(f"{GAMMA0_CLAIM} ({METRIC}; {how})",
                                stats.values(name, payload, plant, "as", METRIC), b, metric=METRIC,
                                context=f"{label}, plant {plant}"))
    return out
