"""Measure the gain rule (prr_dyn/control/gain_rule.py) against its three
promises, on the P-R-R presets, five-bar-square, stewart-6dof and the 3-RPR
of tests/data/three_rpr:

* the drives stay out of saturation: saturated samples ≤ 2 %
  (``tuning.MAX_SATURATED``);
* the force ripple at rest stays within the tuning protocol's bound, 1 % of
  the smallest force limit (``tuning.RIPPLE_FRACTION``; the standard
  deviation of τ over ``tuning.ripple_window``, as ``prr-dyn tune`` measures it);
* the largest joint error is within 3× of the one ``prr-dyn tune`` reaches on
  the same path (the best feasible point of its grid).

Each controller runs with no gains given (``rule``: the experiment's
``controllers:`` entry removed) and, where the experiment has one, with its
entry (``tuned`` for the presets, ``experiment`` for a file). Prints one
table row per (experiment, controller, source): ω (rad/s), saturated %,
ripple against its bound (N | N·m), max joint error (mm | deg) and its ratio
to the tuned one; exits 1 if a rule row breaks a promise.

Usage: python scripts/gain_rule_check.py [--quick] [--experiments NAME ...]
[--controllers NAME ...] [--json FILE]

``--quick`` tunes on the 8-point grid instead of the 24-point one.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

from prr_dyn.simulation import experiment as experiments
from prr_dyn.simulation import tuning
from prr_dyn.simulation.metrics import joint_metric_names
from prr_dyn.simulation.runner import simulate

ROOT = Path(__file__).resolve().parents[1]
THREE_RPR = str(ROOT / "tests" / "data" / "three_rpr" / "three-rpr-triangle.yaml")
EXPERIMENTS = ["ch4-line", "ch4-quad", "ch5-line", "ch5-quad", "ch6-step", "prr-tuning",
               "five-bar-square", "stewart-6dof", THREE_RPR]
CONTROLLERS = ["pid", "ct", "sync", "as", "adaptive"]
#: The rule's error may be this many times the tuned one (the brief of the rule).
ERROR_RATIO = 3.0


def measure(st, controller: str, options=None) -> dict:
    """One run's ω, saturated fraction, ripple (the tuning protocol's) and
    largest joint error (the unit of the first actuated joint)."""
    run = simulate(st.experiment, controller, setup=st, controller_options=options)
    window = tuning.ripple_window(st)
    std = np.std(run.result.tau[-window - 1:-1], axis=0)
    unit = joint_metric_names(st.mech)[0][1]
    return {"bandwidth": run.controller.bandwidth, "source": run.controller.gain_source,
            "saturated": run.metrics["saturated_fraction"], "ripple": float(std.max()),
            "bound": tuning.RIPPLE_FRACTION * float(np.min(st.plant.force_limit)),
            "error": run.metrics[f"max_joint_error_{unit}"], "unit": unit,
            "binding": getattr(run.controller.rule, "binding", None)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="tune on the 8-point grid")
    p.add_argument("--experiments", nargs="+", default=EXPERIMENTS)
    p.add_argument("--controllers", nargs="+", default=CONTROLLERS)
    p.add_argument("--json", default=None, help="write the rows as JSON into this file")
    args = p.parse_args(argv)
    grid = tuning.QUICK_GRID if args.quick else tuning.GRID
    rows, failures = [], 0
    head = (f"{'experiment':<20s} {'ctrl':<9s} {'source':<10s} {'ω rad/s':>8s} {'binding':>9s} "
            f"{'sat %':>6s} {'ripple':>9s} {'bound':>7s} {'max|e|':>9s} {'tuned':>9s} {'ratio':>6s}")
    print(head)
    print("-" * len(head))
    for name in args.experiments:
        st0 = experiments.setup(name)
        label = Path(name).stem if name.endswith(".yaml") else name
        bare = dataclasses.replace(st0.experiment, controllers={})
        st_rule = dataclasses.replace(st0, experiment=bare)
        for c in args.controllers:
            t0 = time.perf_counter()
            best = tuning.tune(c, st_rule, grid)["best"]
            tuned = best[best["criterion"]] if best else float("nan")
            cases = [("rule", st_rule)]
            if c in st0.experiment.controllers:
                cases.append((st0.experiment.gains_source, st0))
            for _, st in cases:
                m = measure(st, c)
                ratio = m["error"] / tuned if tuned > 0 else float("nan")
                ok = (m["saturated"] <= tuning.MAX_SATURATED and m["ripple"] <= m["bound"]
                      and ratio <= ERROR_RATIO)
                if m["source"] == "rule" and not ok and best is not None:
                    failures += 1
                row = dict(m, experiment=label, controller=c, tuned_error=tuned, ratio=ratio,
                           tuned_bandwidth=best["bandwidth"] if best else None, ok=ok)
                rows.append(row)
                print(f"{label:<20s} {c:<9s} {m['source']:<10s} {m['bandwidth']:8.1f} "
                      f"{m['binding'] or '–':>9s} {100 * m['saturated']:6.2f} {m['ripple']:9.3g} "
                      f"{m['bound']:7.3g} {m['error']:9.4g} {tuned:9.4g} {ratio:6.2f}"
                      f"{'' if ok else ('  FAILS' if best else '  no tuned point')}   "
                      f"({m['unit']}, {time.perf_counter() - t0:.0f} s)",
                      flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    print(f"\n{failures} rule row(s) break a promise (saturated ≤ {100 * tuning.MAX_SATURATED:g} %, "
          f"ripple ≤ bound, max|e| ≤ {ERROR_RATIO:g}× tuned); 'no tuned point': the tuning "
          "protocol finds no feasible ω on that path either (its final rest is shorter than the "
          "loop's settling, so the 'ripple at rest' is the settling transient)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
