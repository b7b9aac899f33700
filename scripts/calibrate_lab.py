"""Calibrate the ``lab`` plant against the thesis's PID errors.

Target: PID's worst maximum joint error (the largest over the sliders of
max_t |e_i|, mm) within ±:data:`WINDOW` (15 %) of the thesis's on ch4-line
(Table 4.2: 0.6873 mm, window 0.584-0.790 mm) and ch4-quad (Table 4.3:
0.7043 mm, window 0.599-0.810 mm), as a mean over noise seeds × plant
variations.

Protocol, one evaluation per drive lag T_a (the drives' current-loop time
constant, :func:`prr_dyn.simulation.plants.lab_plant`; the friction at its
prior scale :data:`~prr_dyn.simulation.plants.LAB_FRICTION_SCALE`, which
moves PID's error by under 3 % over its whole range: docs/plant.md):

1. PID is tuned on the lab plant at T_a, as the thesis's PID was tuned on its
   hardware: the one protocol of :mod:`prr_dyn.simulation.tuning` on
   ``prr-tuning`` (variation 0, seed 0, the 24-point grid);
2. at the tuned bandwidth, ch4-line and ch4-quad run for every seed ×
   variation (default 4 × 3 = 12 runs, ``simulate_batch``): mean worst error
   and its 95 % confidence interval (Student t over the runs).

The search: T_a at both ends of :data:`~prr_dyn.simulation.plants.LAB_DRIVE_LAG_BOUNDS`
and at :data:`~prr_dyn.simulation.plants.LAB_DRIVE_LAG`, then
golden-section steps on J(T_a) = max over the two experiments of
|ln(mean / thesis)|. If some T_a puts both means in their windows, the
calibrated lag is the best such T_a; if none does, the script says so and
exits with status 1. Either way it says whether plants.py holds a
calibrated value (LAB_DRIVE_LAG's own evaluation in both windows, and the
lab's tuned PID bandwidth the one tuned there), and then shows what PID's
error does against its bandwidth at the result's lag on the ch4 presets
and on ch. 5's (Tables 5.2 and 5.4), PID at its tuned bandwidth on ch. 5's,
and what the other controllers give on the lab plant for the same runs,
with the gains tuned on it (:data:`~prr_dyn.thesis.experiments.LAB_TUNED`).

Run: ``python scripts/calibrate_lab.py [--seeds 4] [--variations 3]
[--steps 5] [--controllers ct sync as adaptive] [--json]`` (about a minute
and a half on the 2-core development machine with a warm compile cache).
"""
from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

EXPERIMENTS = ("ch4-line", "ch4-quad")
#: the diagnostic's presets: the calibration's and ch. 5's (Tables 5.2, 5.4)
DIAGNOSTIC_EXPERIMENTS = EXPERIMENTS + ("ch5-line", "ch5-quad")
TUNING_PATH = "prr-tuning"
#: the issue's tolerance on PID's worst error, relative to the thesis's
WINDOW = 0.15
#: PID bandwidths (rad/s) of the diagnostic: what the error depends on
#: (points of the tuning grid, :data:`prr_dyn.simulation.tuning.GRID`)
DIAGNOSTIC_BANDWIDTHS = (75.7, 87.8, 101.7, 118.0, 136.7)
GOLDEN = (math.sqrt(5) - 1) / 2


def thesis_worst(name: str) -> float:
    """The thesis's PID worst maximum joint error on preset ``name`` (mm)."""
    from prr_dyn.thesis.experiments import THESIS_TABLES
    row = THESIS_TABLES[(name, False)][1]["pid"]
    return max(v for k, v in row.items() if k.startswith("max_abs_error_q"))


def ci95(x) -> tuple:
    """(mean, half-width of the 95 % Student-t interval) of the runs ``x``
    (:func:`prr_dyn.simulation.statistics.mean_ci`; one run: inf)."""
    from prr_dyn.simulation.statistics import mean_ci
    x = np.asarray(x, float)
    if x.size < 2:
        return float(x.mean()), math.inf
    iv = mean_ci(x, name="worst errors")
    return iv.mean, float(iv.high - iv.mean)


class Calibration:
    """The setups, the runs (seeds × variations) and every evaluation made."""

    def __init__(self, seeds: int, variations: int, threads: int = 1):
        from prr_dyn.simulation import experiment
        self.setups = {n: experiment.setup(n) for n in (TUNING_PATH,) + DIAGNOSTIC_EXPERIMENTS}
        self.runs = [(seed, var) for var in range(variations) for seed in range(seeds)]
        self.threads = threads
        self.evaluations = []

    def worst_errors(self, name, lag, controller="pid", options=None) -> np.ndarray:
        """Worst maximum joint error (mm) of every run of preset ``name`` on
        the lab plant with the drive lag ``lag`` (s)."""
        from prr_dyn.simulation import plants
        from prr_dyn.simulation.batch import simulate_batch
        st = self.setups[name]
        res = simulate_batch(st, controller, seeds=[s for s, _ in self.runs],
                             plants=[plants.lab_plant(st, v, drive_lag=lag) for _, v in self.runs],
                             controller_options=options or {}, threads=self.threads)
        return res.metrics["max_joint_error_mm"]

    def tuned_pid(self, lag) -> dict:
        """The tuning protocol's PID row on the lab plant with the drive lag ``lag`` (s)."""
        from prr_dyn.simulation import plants, tuning
        st = self.setups[TUNING_PATH]
        nominal = st.plant
        st.plant = plants.lab_plant(st, 0, drive_lag=lag)
        try:
            best = tuning.tune("pid", st)["best"]
        finally:
            st.plant = nominal
        if best is None:
            raise RuntimeError(f"no feasible PID bandwidth on the lab plant at drive lag {lag} s")
        return best

    def evaluate(self, lag: float) -> dict:
        lag = float(lag)
        for e in self.evaluations:
            if e["drive_lag_s"] == lag:
                return e
        best = self.tuned_pid(lag)
        row = {"drive_lag_s": lag, "pid_bandwidth_rad_s": best["bandwidth"],
               "tuning_max_error_mm": best["max_error_q_mm"], "experiments": {}}
        for name in EXPERIMENTS:
            mean, half = ci95(self.worst_errors(name, lag, options={"bandwidth": best["bandwidth"]}))
            thesis = thesis_worst(name)
            row["experiments"][name] = {
                "mean_mm": mean, "ci95_mm": [mean - half, mean + half], "thesis_mm": thesis,
                "window_mm": [(1 - WINDOW) * thesis, (1 + WINDOW) * thesis],
                "relative": mean / thesis - 1, "in_window": abs(mean / thesis - 1) <= WINDOW}
        row["J"] = max(abs(math.log(1 + r["relative"])) for r in row["experiments"].values())
        row["in_windows"] = all(r["in_window"] for r in row["experiments"].values())
        self.evaluations.append(row)
        return row


def golden(cal: Calibration, lo: float, hi: float, steps: int, report) -> None:
    """``steps`` golden-section steps of J on [lo, hi], each evaluation reported."""
    a, b = lo, hi
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    fc, fd = report(cal.evaluate(c))["J"], report(cal.evaluate(d))["J"]
    for _ in range(steps):
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - GOLDEN * (b - a)
            fc = report(cal.evaluate(c))["J"]
        else:
            a, c, fc = c, d, fd
            d = a + GOLDEN * (b - a)
            fd = report(cal.evaluate(d))["J"]


def line(row) -> str:
    parts = [f"T_a = {1e3 * row['drive_lag_s']:.3f} ms  PID ω {row['pid_bandwidth_rad_s']:6.1f} rad/s"]
    for name, r in row["experiments"].items():
        parts.append(f"{name} {r['mean_mm']:.3f} mm [{r['ci95_mm'][0]:.3f}, {r['ci95_mm'][1]:.3f}] "
                     f"({100 * r['relative']:+.1f} %{' in' if r['in_window'] else ' out'})")
    return "  ".join(parts)


def main(argv=None) -> int:
    from prr_dyn.simulation import plants
    from prr_dyn.thesis.experiments import LAB_TUNED
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=4, help="noise seeds per variation (default 4)")
    ap.add_argument("--variations", type=int, default=3, help="lab plant variations (default 3)")
    ap.add_argument("--steps", type=int, default=5, help="golden-section steps (default 5)")
    ap.add_argument("--controllers", nargs="*", default=["ct", "sync", "as", "adaptive"],
                    help="other controllers reported on the lab plant at the result")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.seeds * args.variations < 10:
        ap.error("at least 10 runs per evaluation (seeds × variations)")
    cal = Calibration(args.seeds, args.variations)

    def report(row):
        if not args.json:
            print(line(row), flush=True)
        return row

    lo, hi = plants.LAB_DRIVE_LAG_BOUNDS
    prior = plants.LAB_DRIVE_LAG
    for lag in (lo, prior, hi) if lo <= prior <= hi else (lo, hi):
        report(cal.evaluate(lag))
    golden(cal, lo, hi, args.steps, report)

    met = [e for e in cal.evaluations if e["in_windows"]]
    chosen = min(met, key=lambda e: e["J"]) if met else min(cal.evaluations, key=lambda e: e["J"])
    lag = chosen["drive_lag_s"]
    held = cal.evaluate(plants.LAB_DRIVE_LAG)
    holds = held["in_windows"] and \
        LAB_TUNED["pid"]["bandwidth"] == round(held["pid_bandwidth_rad_s"], 1)
    if holds:                                   # the lab plant as plants.py holds it
        lag = plants.LAB_DRIVE_LAG
    diag = {}
    for w in DIAGNOSTIC_BANDWIDTHS:
        diag[w] = {n: ci95(cal.worst_errors(n, lag, options={"bandwidth": w}))[0]
                   for n in DIAGNOSTIC_EXPERIMENTS}
    tuned = {"bandwidth": chosen["pid_bandwidth_rad_s"]}
    ch5 = {n: dict(zip(("mean_mm", "ci95_half_mm"), ci95(cal.worst_errors(n, lag, options=tuned)), strict=True),
                   thesis_mm=thesis_worst(n)) for n in DIAGNOSTIC_EXPERIMENTS[len(EXPERIMENTS):]}
    others = {}
    for c in args.controllers:
        opts = dict(LAB_TUNED.get(c, {}))
        others[c] = {"options": opts, **{n: dict(zip(("mean_mm", "ci95_half_mm"),
                                                     ci95(cal.worst_errors(n, lag, c, opts)), strict=True))
                                         for n in EXPERIMENTS}}
    out = {"runs_per_evaluation": len(cal.runs), "seeds": args.seeds, "variations": args.variations,
           "bounds_s": [lo, hi], "evaluations": cal.evaluations, "windows_met": bool(met),
           "drive_lag_s": chosen["drive_lag_s"], "diagnostics_drive_lag_s": lag,
           "pid_bandwidth_rad_s": chosen["pid_bandwidth_rad_s"],
           "result": chosen, "plants_py_drive_lag_s": plants.LAB_DRIVE_LAG,
           "plants_py_evaluation": held, "plants_py_holds_result": holds,
           "pid_error_against_bandwidth_mm": {str(w): v for w, v in diag.items()},
           "pid_tuned_on_ch5": ch5, "other_controllers": others}
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print()
        if met:
            print(f"calibrated: LAB_DRIVE_LAG = {1e3 * chosen['drive_lag_s']:.3f} ms, PID ω = "
                  f"{chosen['pid_bandwidth_rad_s']:.1f} rad/s (both windows met)")
        else:
            print(f"no drive lag in [{1e3 * lo:.2f}, {1e3 * hi:.2f}] ms puts PID in both windows; "
                  f"the closest: T_a = {1e3 * chosen['drive_lag_s']:.3f} ms")
        print("result:", line(chosen))
        print(f"plants.py (LAB_DRIVE_LAG = {1e3 * plants.LAB_DRIVE_LAG:.3f} ms):", line(held))
        print(f"plants.py holds a calibrated value: {'yes' if holds else 'NO'}")
        print(f"\nPID worst error (mm) against its bandwidth at T_a = {1e3 * lag:.3f} ms "
              f"(mean of {len(cal.runs)} runs):")
        for w, v in diag.items():
            print(f"  ω {w:6.1f} rad/s  " + "  ".join(
                f"{n} {e:.3f} ({100 * (e / thesis_worst(n) - 1):+.1f} %)" for n, e in v.items()))
        print(f"\nPID at its tuned ω {tuned['bandwidth']:.1f} rad/s on ch. 5's presets: " + "  ".join(
            f"{n} {v['mean_mm']:.3f} ± {v['ci95_half_mm']:.3f} mm (thesis {v['thesis_mm']:.3f}, "
            f"{100 * (v['mean_mm'] / v['thesis_mm'] - 1):+.1f} %)" for n, v in ch5.items()))
        if others:
            print(f"\nother controllers on the lab plant at T_a = {1e3 * lag:.3f} ms, gains tuned on it "
                  f"(worst max joint error, mm, mean ± 95 % CI over {len(cal.runs)} runs):")
            for c, v in others.items():
                print(f"  {c:9s} {v['options'] or 'ideal-plant gains'}  " + "  ".join(
                    f"{n} {v[n]['mean_mm']:.4f} ± {v[n]['ci95_half_mm']:.4f}" for n in EXPERIMENTS))
    return 0 if met else 1


if __name__ == "__main__":
    sys.exit(main())
