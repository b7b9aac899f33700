"""Wall time and real-time factor of the simulator.

Runs ``ch4-line`` (1.5 s simulated, 1501 samples at 1 kHz) with each
controller, default plant and sensors, ``--repeat`` times after one warm-up
run (compilation and loading of the cached libraries excluded), and reports
the best and median wall time and real-time factor. Goal: ≥ 50× real time
on the 2-core development machine. Also the cost of one plant step alone.

Run: ``python scripts/bench_sim.py [--experiment ch4-line] [--repeat 7] [--json]``.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from prr_dyn.control import registry
from prr_dyn.simulation.runner import simulate
from prr_dyn.thesis import experiments


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default="ch4-line")
    ap.add_argument("--controllers", nargs="+", default=["pid", "ct"])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    st = experiments.setup(args.experiment)
    rows = []
    for c in args.controllers:
        registry.factory(c)
        simulate(args.experiment, c, setup=st)            # warm-up
        walls = []
        for _ in range(args.repeat):
            run = simulate(args.experiment, c, setup=st)
            walls.append(run.result.wall_s)
        walls = np.array(walls)
        dur = run.result.duration
        rows.append({"controller": c, "simulated_s": dur, "samples": len(st.reference),
                     "wall_best_s": float(walls.min()), "wall_median_s": float(np.median(walls)),
                     "rtf_best": dur / walls.min(), "rtf_median": dur / np.median(walls),
                     "us_per_sample_median": 1e6 * float(np.median(walls)) / len(st.reference)})
    from prr_dyn.simulation.simulator import resources
    step = resources(st.mech).step.step
    n = 20000
    t0 = time.perf_counter()
    for _ in range(n):
        step.eval()
    step_us = 1e6 * (time.perf_counter() - t0) / n
    if args.json:
        print(json.dumps({"runs": rows, "plant_step_us": step_us}, indent=2))
        return 0
    print(f"{args.experiment}: {rows[0]['simulated_s']:.3f} s simulated, {rows[0]['samples']} samples, "
          f"{args.repeat} repeats")
    print(f"{'controller':10s} {'wall best s':>11s} {'wall med s':>10s} {'RTF best':>9s} {'RTF med':>8s} "
          f"{'µs/sample':>10s}")
    for r in rows:
        print(f"{r['controller']:10s} {r['wall_best_s']:11.4f} {r['wall_median_s']:10.4f} "
              f"{r['rtf_best']:9.1f} {r['rtf_median']:8.1f} {r['us_per_sample_median']:10.1f}")
    print(f"one compiled plant step (RK4 + closure solves + residuals): {step_us:.2f} µs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
