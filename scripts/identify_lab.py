"""Identify the ``lab`` plant on the thesis's ch. 4 tables, validate it on ch. 5's.

The parameters (:data:`prr_dyn.simulation.plants.LAB_PARAMETERS`, each
within its physical range): the drives' current-loop lag T_a, the factors
on the Coulomb and on the viscous friction of the sliders, and the factor
on the geometric tolerances of the calibration errors; and the computation
delay, 0 or 1 sample (:data:`~prr_dyn.simulation.plants.LAB_DELAY_CHOICES`),
fitted as a choice: the whole fit runs for each and the smaller cost wins.
The encoders (the thesis's 1.5 µm counts, 0.5-count noise) and the ±2 %
carried mass stay at their stated values: the encoders are the thesis's
hardware, and the payload draw moves no joint error by 1 % (docs/plant.md).

Protocol:

1. **Rows**: every printed entry of Tables 4.2 and 4.3 (PID and
   synchronized; x, y (mm), φ (deg), q1-q3 (mm)): 24 rows
   (:mod:`prr_dyn.thesis.calibration`). Each row's simulated value is the
   mean over ``--runs`` runs (variation r with noise seed r, the same for
   every evaluation: common random numbers make the cost a deterministic
   function of the parameters), through ``simulate_batch`` on one thread.
2. **Cost**: ½ Σ ln²(sim/thesis) over the rows (a relative misfit), minimized
   by ``scipy.optimize.least_squares`` (trust-region reflective, bounded)
   in coordinates z ∈ [0, 1] per parameter (z = 0 and 1 its range's ends),
   with forward differences of step :data:`FD_STEP` in z, from the prior
   and ``--starts`` − 1 seeded uniform starts. The best start wins.
3. **Intervals**: the linearized 95 % interval of each parameter,
   ± t_{0.975, m−p} √diag(s² (JᵀJ)⁻¹), s² = Σ r²/(m − p), J the residuals'
   Jacobian in the parameters' units at the optimum (m rows, p parameters),
   stored as ``ci95_linearized``; ``ci95`` is its intersection with the
   physical range, and ``identified`` says whether the linearized interval
   is narrower than the range (else the tables do not determine it).
4. **Gains**: the fit runs at fixed gains (first the stored ones); then every
   controller is retuned on the fitted plant (variation 0) by the one
   tuning protocol (:func:`prr_dyn.simulation.tuning.tune` on
   ``prr-tuning``). If PID's or sync's bandwidth moved, the fit is run again
   at the new gains from the previous optimum (at most ``--rounds`` rounds).
5. **Validation**: the rows of Tables 5.2, 5.4, 5.5 and 5.6 (A-S, adaptive,
   PID) at the tuned gains, which the fit did not see: median and worst
   |relative error| per table, per controller and per row class.

``--write`` stores the result in ``prr_dyn/simulation/lab_fit.json``
(the ``lab`` profile's values and the lab gains, :data:`prr_dyn.thesis.experiments.LAB_TUNED`).

Run: ``nice -n 15 python scripts/identify_lab.py [--runs 8] [--starts 3]
[--rounds 2] [--max-nfev 40] [--write] [--json]``.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

#: Forward-difference step in the normalized coordinates z (fraction of each range).
FD_STEP = 0.04
TUNING_PATH = "prr-tuning"
CONTROLLERS = ("pid", "ct", "sync", "as", "adaptive")


class Identification:
    """The setups, the runs and the evaluations of one identification."""

    def __init__(self, runs: int, threads: int = 1):
        from prr_dyn.simulation import experiment, plants
        from prr_dyn.thesis import calibration
        self.names = list(plants.LAB_PARAMETERS)
        self.lo = np.array([plants.LAB_PARAMETERS[k][0][0] for k in self.names])
        self.hi = np.array([plants.LAB_PARAMETERS[k][0][1] for k in self.names])
        keys = calibration.FIT_TABLES + calibration.VALIDATION_TABLES
        self.setups = {k: experiment.setup(k[0], payload=k[1]) for k in keys}
        self.tuning = experiment.setup(TUNING_PATH)
        self.runs, self.threads = list(range(runs)), threads
        self.delay = plants.LAB_DELAY
        self.evaluations = 0

    def params(self, z) -> dict:
        return dict(zip(self.names, (self.lo + np.asarray(z) * (self.hi - self.lo)).tolist(), strict=True))

    def z_of(self, params: dict) -> np.ndarray:
        return (np.array([params[k] for k in self.names]) - self.lo) / (self.hi - self.lo)

    def rows(self, params: dict, gains: dict, tables) -> list:
        """The rows of ``tables`` (:func:`prr_dyn.thesis.calibration.rows`)
        on the lab plant with ``params``, each controller at ``gains``."""
        from prr_dyn.simulation import plants
        from prr_dyn.simulation.batch import simulate_batch
        from prr_dyn.simulation.statistics import mean_ci
        from prr_dyn.thesis import calibration
        metrics = {}
        for name, payload, _, c, _, _ in calibration.row_specs(tables):
            if (name, payload, c) in metrics:
                continue
            st = self.setups[(name, payload)]
            res = simulate_batch(st, c, seeds=self.runs, controller_options=gains[c], threads=self.threads,
                                 plants=[plants.lab_plant(st, v, **params, delay=self.delay)
                                         for v in self.runs])
            metrics[(name, payload, c)] = res.metrics
        self.evaluations += 1
        return calibration.rows(tables, lambda n, p, c, m: mean_ci(metrics[(n, p, c)][m],
                                                                   name=f"{n} {c} {m}"))

    def residuals(self, z, gains) -> np.ndarray:
        from prr_dyn.thesis import calibration
        return calibration.log_residuals(self.rows(self.params(z), gains, calibration.FIT_TABLES))

    def jacobian(self, z, gains, r0=None) -> np.ndarray:
        """Forward differences of the residuals in z (backward at the upper end)."""
        z = np.asarray(z, float)
        r0 = self.residuals(z, gains) if r0 is None else r0
        J = np.empty((r0.size, z.size))
        for j in range(z.size):
            h = FD_STEP if z[j] + FD_STEP <= 1.0 else -FD_STEP
            zj = z.copy()
            zj[j] += h
            J[:, j] = (self.residuals(zj, gains) - r0) / h
        return J

    def tune(self, params: dict) -> dict:
        """Every controller's bandwidth by the one protocol on the lab plant
        with ``params`` (variation 0); {controller: {"bandwidth": ω}}."""
        from prr_dyn.simulation import plants, tuning
        st = self.tuning
        nominal = st.plant
        st.plant = plants.lab_plant(st, 0, **params, delay=self.delay)
        try:
            out = {}
            for c in CONTROLLERS:
                best = tuning.tune(c, st)["best"]
                if best is None:
                    raise RuntimeError(f"no feasible {c} bandwidth on the lab plant at {params}")
                out[c] = {"bandwidth": round(float(best["bandwidth"]), 1)}
            return out
        finally:
            st.plant = nominal


def fit(ident: Identification, gains: dict, starts, max_nfev: int, log) -> dict:
    """Least squares from every start of ``starts`` (z vectors) at ``gains``; the best result."""
    from scipy.optimize import least_squares
    cache = {}

    def fun(z):
        key = tuple(np.round(z, 12))
        if key not in cache:
            cache[key] = ident.residuals(z, gains)
        return cache[key]

    results = []
    for k, z0 in enumerate(starts):
        res = least_squares(fun, z0, jac=lambda z: ident.jacobian(z, gains, fun(z)), bounds=(0.0, 1.0),
                            method="trf", max_nfev=max_nfev, x_scale=1.0)
        p = ident.params(res.x)
        results.append({"start": ident.params(z0), "z": res.x.tolist(), "parameters": p,
                        "cost": float(res.cost), "nfev": int(res.nfev), "status": int(res.status)})
        log(f"  start {k}: cost {res.cost:.4f} ({res.nfev} evaluations) at "
            + ", ".join(f"{n} {v:.4g}" for n, v in p.items()))
    return min(results, key=lambda r: r["cost"]) | {"starts": results}


def intervals(ident: Identification, best: dict, gains: dict) -> dict:
    """Linearized 95 % intervals of the parameters at ``best`` (module docstring, 3.)."""
    from scipy import stats
    z = np.asarray(best["z"])
    r = ident.residuals(z, gains)
    J = ident.jacobian(z, gains, r) / (ident.hi - ident.lo)       # per unit of each parameter
    m, p = J.shape
    s2 = float(r @ r) / (m - p)
    cov = s2 * np.linalg.pinv(J.T @ J)
    half = stats.t.ppf(0.975, m - p) * np.sqrt(np.maximum(np.diag(cov), 0.0))
    out = {}
    for k, name in enumerate(ident.names):
        v, lo, hi = best["parameters"][name], ident.lo[k], ident.hi[k]
        out[name] = {"value": v, "ci95": [max(v - half[k], lo), min(v + half[k], hi)],
                     "ci95_linearized": [v - half[k], v + half[k]], "identified": bool(2 * half[k] < hi - lo),
                     "unit": _unit(name)}
    return out


def _unit(name: str) -> str:
    from prr_dyn.simulation.plants import LAB_PARAMETERS
    return LAB_PARAMETERS[name][1]


def main(argv=None) -> int:
    from prr_dyn.simulation import plants
    from prr_dyn.thesis import calibration
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=8, help="runs per row (variation r, seed r; default 8)")
    ap.add_argument("--starts", type=int, default=3, help="starts of the least squares (default 3)")
    ap.add_argument("--rounds", type=int, default=2, help="fit-retune rounds at most (default 2)")
    ap.add_argument("--max-nfev", type=int, default=40, help="cost evaluations per start (default 40)")
    ap.add_argument("--write", action="store_true", help="store the result in prr_dyn/simulation/lab_fit.json")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args(argv)
    if args.runs < 2 or args.starts < 1 or args.rounds < 1:
        ap.error("--runs >= 2, --starts >= 1, --rounds >= 1")
    t0 = time.perf_counter()

    def log(msg):
        if not args.json:
            print(msg, flush=True)

    ident = Identification(args.runs)
    prior = {k: plants.LAB_FIT["parameters"][k]["value"] for k in ident.names}
    by_delay = {}
    for delay in plants.LAB_DELAY_CHOICES:
        ident.delay = delay
        rng = np.random.default_rng(0)
        starts = [ident.z_of(prior)] + [rng.uniform(0.1, 0.9, len(ident.names)) for _ in range(args.starts - 1)]
        gains = plants.LAB_FIT["gains"]
        rounds = []
        for k in range(args.rounds):
            log(f"delay {delay}, round {k}: fit at gains "
                + ", ".join(f"{c} {g['bandwidth']}" for c, g in gains.items()))
            best = fit(ident, gains, starts, args.max_nfev, log)
            tuned = ident.tune(best["parameters"])
            rounds.append({"gains": gains, "best": best, "tuned": tuned})
            log("  retuned: " + ", ".join(f"{c} {g['bandwidth']}" for c, g in tuned.items()))
            moved = any(tuned[c] != gains[c] for c in ("pid", "sync"))
            gains = tuned
            if not moved:
                break
            starts = [np.asarray(best["z"])]
        by_delay[delay] = {"best": best, "rounds": rounds, "gains": gains}
    delay = min(by_delay, key=lambda d: by_delay[d]["best"]["cost"])
    ident.delay = delay
    best, rounds, gains = (by_delay[delay][k] for k in ("best", "rounds", "gains"))
    log(f"delay {delay} sample(s): cost {best['cost']:.4f} (" + ", ".join(
        f"delay {d}: {v['best']['cost']:.4f}" for d, v in by_delay.items()) + ")")
    params = intervals(ident, best, rounds[-1]["gains"])
    fit_rows = ident.rows(best["parameters"], gains, calibration.FIT_TABLES)
    val_rows = ident.rows(best["parameters"], gains, calibration.VALIDATION_TABLES)
    fs, vs = calibration.summary(fit_rows), calibration.summary(val_rows)
    command = (f"python scripts/identify_lab.py --runs {args.runs} --starts {args.starts} --rounds "
               f"{args.rounds} --max-nfev {args.max_nfev} --write")
    delay_entry = {"value": delay, "unit": "samples", "choices": list(plants.LAB_DELAY_CHOICES),
                   "cost_per_choice": {str(d): v["best"]["cost"] for d, v in by_delay.items()}}
    out = {"command": command, "parameters": params, "delay": delay_entry, "gains": gains,
           "runs_per_row": args.runs,
           "fixed_point": len(rounds) < args.rounds or all(rounds[-1]["tuned"][c] == rounds[-1]["gains"][c]
                                                           for c in ("pid", "sync")),
           "rounds": {str(d): v["rounds"] for d, v in by_delay.items()}, "fit_summary": fs, "validation_summary": vs,
           "evaluations": ident.evaluations, "wall_s": round(time.perf_counter() - t0, 1)}
    if args.json:
        print(json.dumps(out, indent=2, default=float))
    else:
        log("\nparameters (95 % linearized intervals):")
        for n, p in params.items():
            log(f"  {n:15s} {p['value']:.5g} [{p['ci95'][0]:.4g}, {p['ci95'][1]:.4g}] {p['unit']}  "
                f"range {plants.LAB_PARAMETERS[n][0]}{'' if p['identified'] else '  (not identified)'}")
        log(f"fit: median |rel. error| {100 * fs['all']['median']:.1f} %, worst {100 * fs['all']['worst']:.1f} %")
        log(f"validation: median {100 * vs['all']['median']:.1f} %, worst {100 * vs['all']['worst']:.1f} %, "
            f"targets {'met' if vs['targets_met'] else 'NOT met'}")
        for t, s in vs["per_table"].items():
            log(f"  {t}: median {100 * s['median']:.1f} %, worst {100 * s['worst']:.1f} %")
        for c, s in vs["per_controller"].items():
            log(f"  {c}: median {100 * s['median']:.1f} %, worst {100 * s['worst']:.1f} %")
        log("  row classes by median:")
        for c in sorted(vs["classes"], key=lambda x: -x["median"]):
            log(f"    {c['table']} {c['controller']:8s} {c['kind']:11s} median {100 * c['median']:6.1f} %")
        for r in fit_rows + val_rows:
            log(f"  {r['table']} {r['controller']:8s} {r['row']:22s} sim {r['sim_mean']:.4f} "
                f"thesis {r['thesis']:.4f} ({100 * r['relative_error']:+.1f} %)")
        log(f"{ident.evaluations} evaluations, {time.perf_counter() - t0:.0f} s")
    if args.write:
        stored = {k: out[k] for k in ("command", "parameters", "delay", "gains", "runs_per_row", "fixed_point")}
        stored["fit_cost"] = best["cost"]
        stored["validation_median"] = vs["all"]["median"]
        path = Path(plants.__file__).with_name("lab_fit.json")
        path.write_text(json.dumps(stored, indent=2, default=float) + "\n")
        log(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
