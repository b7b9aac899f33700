#!/usr/bin/env python3
"""Start-up time of the command line: seconds from spawning
``prr-dyn run EXPERIMENT --controller NAME`` to its first simulated sample
(the controller's first step), median of fresh processes, and how much of
it is imports (``python -X importtime``, a separate set of runs).

    python scripts/bench_startup.py [--experiment ch4-line] [--controller pid]
                                    [--runs 5] [--json]

The first run warms the cache (compiled libraries, serialized functions,
URDF validation) and is not counted. Each counted run is a new interpreter,
so the time includes Python's own start-up and every import.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import os, sys, time
t_spawn = float(sys.argv[1])
from prr_dyn.simulation import simulator
run = simulator.Simulator.run
def first_sample(self, controller, *a, **k):
    def step(*x):
        print(f"FIRST {time.time() - t_spawn:.6f}", flush=True)
        os._exit(0)
    controller.step = step
    return run(self, controller, *a, **k)
simulator.Simulator.run = first_sample
from prr_dyn import cli
sys.exit(cli.main(["run", sys.argv[2], "--controller", sys.argv[3], "--out", sys.argv[4]]))
"""


def first_sample(experiment: str, controller: str, out: str, importtime: bool = False):
    """(seconds to the first sample, seconds of imports before it or None)."""
    t0 = time.time()
    flags = ["-X", "importtime"] if importtime else []
    r = subprocess.run([sys.executable, *flags, "-c", CHILD, repr(t0), experiment, controller, out],
                       capture_output=True, text=True, check=True)
    line = next(ln for ln in r.stdout.splitlines() if ln.startswith("FIRST "))
    return float(line.split()[1]), (import_seconds(r.stderr) if importtime else None)


def import_seconds(importtime_log: str) -> float:
    """Total import time (s) of a ``-X importtime`` log: the cumulative
    times of the top-level imports (those not nested in another)."""
    total = 0
    for ln in importtime_log.splitlines():
        parts = ln.split("|")
        if len(parts) == 3 and ln.startswith("import time:") and not parts[2].startswith("  ") \
                and parts[1].strip().isdigit():
            total += int(parts[1])
    return total * 1e-6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default="ch4-line")
    ap.add_argument("--controller", default="pid")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as out:
        first_sample(args.experiment, args.controller, out)       # warm the cache
        times = [first_sample(args.experiment, args.controller, out)[0] for _ in range(args.runs)]
        imports = [first_sample(args.experiment, args.controller, out, True)[1]
                   for _ in range(args.runs)]
    result = {"command": f"prr-dyn run {args.experiment} --controller {args.controller}",
              "first_sample_s_median": statistics.median(times), "first_sample_s": times,
              "imports_before_first_sample_s_median": statistics.median(imports),
              "cache": os.environ.get("PRR_DYN_CACHE", "default")}
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{result['command']}: first simulated sample after "
          f"{result['first_sample_s_median']:.3f} s (median of {args.runs}; "
          f"{', '.join(f'{t:.3f}' for t in times)})")
    print(f"imports before it: {result['imports_before_first_sample_s_median']:.3f} s "
          "(median, python -X importtime)")


if __name__ == "__main__":
    main()
