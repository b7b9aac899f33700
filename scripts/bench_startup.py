#!/usr/bin/env python3
"""Start-up time of the command line: seconds from spawning
``prr-dyn run EXPERIMENT --controller NAME`` to its first simulated sample
(the controller's first step), median of fresh processes, and the import
time of ``prr_dyn.cli`` (``python -X importtime``).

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


def first_sample_s(experiment: str, controller: str, out: str) -> float:
    t0 = time.time()
    r = subprocess.run([sys.executable, "-c", CHILD, repr(t0), experiment, controller, out],
                       capture_output=True, text=True, check=True)
    line = next(l for l in r.stdout.splitlines() if l.startswith("FIRST "))
    return float(line.split()[1])


def import_time_s(module: str = "prr_dyn.cli") -> float:
    """Cumulative import time of ``module`` (s), from ``-X importtime``."""
    r = subprocess.run([sys.executable, "-X", "importtime", "-c", f"import {module}"],
                       capture_output=True, text=True, check=True)
    for line in r.stderr.splitlines():
        parts = [p.strip() for p in line.split("|")]
        if len(parts) == 3 and parts[2] == module:
            return int(parts[1]) * 1e-6
    raise RuntimeError(f"no import line for {module}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default="ch4-line")
    ap.add_argument("--controller", default="pid")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as out:
        first_sample_s(args.experiment, args.controller, out)       # warm the cache
        times = [first_sample_s(args.experiment, args.controller, out) for _ in range(args.runs)]
    imports = [import_time_s() for _ in range(args.runs)]
    result = {"command": f"prr-dyn run {args.experiment} --controller {args.controller}",
              "first_sample_s_median": statistics.median(times), "first_sample_s": times,
              "import_prr_dyn_cli_s_median": statistics.median(imports),
              "cache": os.environ.get("PRR_DYN_CACHE", "default")}
    if args.json:
        print(json.dumps(result, indent=2))
        return
    print(f"{result['command']}: first simulated sample after "
          f"{result['first_sample_s_median']:.3f} s (median of {args.runs}; "
          f"{', '.join(f'{t:.3f}' for t in times)})")
    print(f"import prr_dyn.cli: {result['import_prr_dyn_cli_s_median']:.3f} s (median, -X importtime)")


if __name__ == "__main__":
    main()
