"""Cold build of a mechanism: the first run of each controller from an empty cache.

    python scripts/bench_cold_build.py [MODEL] [CONTROLLER ...] [--json]

Default ``stewart ct as``. In a fresh ``$PRR_DYN_CACHE`` (a temporary
directory, removed at the end), wall time (s) of loading the mechanism and
of the first 50-sample run of each controller, which builds what it needs:
the model library, the plant step library and the controller's compiled
loop (their progress lines, on stderr, say which takes how long). The
controllers hold the neutral pose off the P-R-R (``scripts/bench_loop.py``'s
setups and options: A-S and adaptive estimate every link's mass).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", default="stewart")
    ap.add_argument("controllers", nargs="*", default=["ct", "as"])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    cache = tempfile.mkdtemp(prefix="prr_dyn_cold_")
    os.environ["PRR_DYN_CACHE"] = cache          # before prr_dyn reads it
    try:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        import bench_loop

        from prr_dyn.control import base, registry
        from prr_dyn.model.mechanism import load
        from prr_dyn.simulation.simulator import Simulator
        t0 = time.perf_counter()
        mech = load(args.model)
        out = {"model": args.model, "load_s": time.perf_counter() - t0, "first_run_s": {}}
        setups = bench_loop._setups(mech, 50)
        for name in args.controllers:
            st = setups[name]
            sim = Simulator(st.mech, st.plant, dt=st.dt)
            model = base.ControllerModel(st.mech, st.plant.armature, resources=sim.res)
            ctx = base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, st.experiment,
                                         st.reference)
            ctrl = registry.make(name, ctx, **bench_loop._options(name, st.mech))
            t1 = time.perf_counter()
            sim.run(ctrl, st.reference, progress=False)
            out["first_run_s"][name] = time.perf_counter() - t1
        out["total_s"] = time.perf_counter() - t0
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{args.model}: load {out['load_s']:.1f} s, " + ", ".join(
            f"first {k} run {v:.1f} s" for k, v in out["first_run_s"].items()) + f"; total {out['total_s']:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
