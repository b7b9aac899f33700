"""A-S against adaptive on the identified lab plant: both definitions, the coupling's force, the effects.

For every table of ch. 5 (Tables 5.2, 5.4, 5.5, 5.6) on the ``lab`` plant,
``--runs`` runs (run r: plant variation r, noise seed r, the same for
every controller and every plant variant):

1. "A-S beats adaptive" on the paired differences of the largest max-abs
   joint error (mm; :func:`prr_dyn.simulation.statistics.paired_claim`),
   judged two ways: **Γ = 0**, the adaptive law at A-S's gains
   (:data:`~prr_dyn.thesis.experiments.LAB_TUNED` ``as``) with Γ = 0, the
   thesis's definition (§5.4.1); **tuned**, each law at its own tuned gains;
2. the coupling force's share of A-S's commanded force per run
   (:func:`prr_dyn.thesis.coupling.coupling_share`), mean and 95 % interval
   over the runs;
3. the Γ = 0 comparison again with each part of the lab plant switched off
   in turn (:data:`prr_dyn.thesis.coupling.EFFECTS`), and on the ideal
   plant (all of them off): which parts make the two laws differ.

Run: ``nice -n 15 python scripts/as_vs_adaptive.py [--runs 30] [--json]``
(about a minute on one thread of the 2-core development machine).
"""
from __future__ import annotations

import argparse
import json
import sys
import time

METRIC = "max_joint_error_mm"


def batch(st, controller, plants_, gains, runs, signals=False):
    from prr_dyn.simulation.batch import simulate_batch
    return simulate_batch(st, controller, seeds=list(range(runs)), plants=plants_, controller_options=gains,
                          threads=1, signals=signals)


def claim(text, a, b):
    from prr_dyn.simulation.statistics import paired_claim
    c = paired_claim(text, a, b, metric=METRIC)
    return {"verdict": c.verdict, "mean_difference_mm": c.mean_difference, "ci95_mm": list(c.ci95),
            "runs": c.runs}


def table(name, payload, runs) -> dict:
    """Everything of one ch. 5 table (module docstring)."""
    from prr_dyn.simulation import experiment, plants
    from prr_dyn.simulation.statistics import mean_ci
    from prr_dyn.thesis import coupling
    from prr_dyn.thesis.experiments import LAB_TUNED
    st = experiment.setup(name, payload=payload)
    lab = [plants.lab_plant(st, v) for v in range(runs)]
    g_as, g_ad = LAB_TUNED["as"], LAB_TUNED["adaptive"]
    a = batch(st, "as", lab, g_as, runs, signals=True)
    ad0 = batch(st, "adaptive", lab, g_as, runs)
    ad = ad0 if g_ad == g_as else batch(st, "adaptive", lab, g_ad, runs)
    shares = [coupling.coupling_share(c, lg["eps"], r.tau_cmd)
              for c, lg, r in zip(a.controllers, a.logs, a.results, strict=True)]
    out = {"gains": {"as": g_as, "adaptive": g_ad},
           "as_mm": mean_ci(a.metrics[METRIC]).as_dict(), "adaptive_gamma0_mm": mean_ci(ad0.metrics[METRIC]).as_dict(),
           "gamma0": claim("A-S beats adaptive (Γ = 0, A-S's gains)", a.metrics[METRIC], ad0.metrics[METRIC]),
           "tuned": claim("A-S beats adaptive (each tuned)", a.metrics[METRIC], ad.metrics[METRIC]),
           "coupling_share": {k: mean_ci([s[k] for s in shares], name=f"coupling share {k}").as_dict()
                              for k in ("rms", "peak")},
           "coupling_share_per_run": shares, "effects_off": {}}
    variants = {f"no {e}": [coupling.effect_off(st, p, e) for p in lab] for e in coupling.EFFECTS}
    variants["ideal (all off)"] = [st.plant] * runs
    for label, pl in variants.items():
        va = batch(st, "as", pl, g_as, runs).metrics[METRIC]
        vd = batch(st, "adaptive", pl, g_as, runs).metrics[METRIC]
        out["effects_off"][label] = claim(f"A-S beats adaptive (Γ = 0), {label}", va, vd)
    return out


def main(argv=None) -> int:
    from prr_dyn.thesis import calibration
    from prr_dyn.thesis.experiments import THESIS_TABLES
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=30, help="runs per comparison (default 30)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.runs < 2:
        ap.error("--runs >= 2")
    t0 = time.perf_counter()
    out = {}
    for key in calibration.VALIDATION_TABLES:
        label = THESIS_TABLES[key][0]
        out[label] = table(*key, args.runs)
        if not args.json:
            r = out[label]
            print(f"\n{label} ({key[0]}{' + payload' if key[1] else ''}), {args.runs} runs, "
                  f"A-S {r['as_mm']['mean']:.4f} mm, adaptive (Γ = 0) {r['adaptive_gamma0_mm']['mean']:.4f} mm")
            for k in ("gamma0", "tuned"):
                c = r[k]
                print(f"  {k:7s} d = {c['mean_difference_mm']:+.4f} mm [{c['ci95_mm'][0]:+.4f}, "
                      f"{c['ci95_mm'][1]:+.4f}]: {c['verdict']}")
            s = r["coupling_share"]
            print(f"  coupling force / control force: rms {100 * s['rms']['mean']:.2f} % "
                  f"[{100 * s['rms']['ci95'][0]:.2f}, {100 * s['rms']['ci95'][1]:.2f}], peak "
                  f"{100 * s['peak']['mean']:.2f} % [{100 * s['peak']['ci95'][0]:.2f}, "
                  f"{100 * s['peak']['ci95'][1]:.2f}]")
            for e, c in r["effects_off"].items():
                print(f"  {e:18s} d = {c['mean_difference_mm']:+.4f} mm [{c['ci95_mm'][0]:+.4f}, "
                      f"{c['ci95_mm'][1]:+.4f}]: {c['verdict']}")
    if args.json:
        print(json.dumps(out, indent=2, default=float))
    else:
        print(f"\n{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
