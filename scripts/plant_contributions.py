"""What each part of a plant profile does to a controller's errors.

Runs an experiment under one controller on the ``ideal`` plant, on the
ideal plant with one field of the profile's plant (friction, π — the
payload draw —, delay or drive lag) put in at a time, and on the profile's plant, and
prints the maximum absolute joint errors (mm or deg per joint, as the
runner's metrics). docs/plant.md quotes its output for PID on the ch4
presets.

Run: ``python scripts/plant_contributions.py [--experiments ch4-line ch4-quad]
[--controller pid] [--profile lab] [--variation 0] [--json]``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json


def main(argv=None) -> int:
    from prr_dyn.simulation import experiment as experiments
    from prr_dyn.simulation import plants
    from prr_dyn.simulation.runner import simulate
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiments", nargs="+", default=["ch4-line", "ch4-quad"])
    ap.add_argument("--controller", default="pid")
    ap.add_argument("--profile", default="lab")
    ap.add_argument("--variation", type=int, default=0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    out = {}
    for name in args.experiments:
        st = experiments.setup(name)
        ideal = st.plant
        full = plants.plant_profile(st, args.profile, args.variation)
        variants = {"ideal": ideal,
                    "friction only": dataclasses.replace(ideal, friction=full.friction),
                    "payload draw only": dataclasses.replace(ideal, pi=full.pi),
                    "delay only": dataclasses.replace(ideal, delay=full.delay),
                    "drive lag only": dataclasses.replace(ideal, drive_lag=full.drive_lag),
                    args.profile: full}
        rows = {}
        for label, plant in variants.items():
            st.plant = plant
            run = simulate(name, args.controller, setup=st)
            keys = [k for k in run.metrics if k.startswith("max_abs_error_q")
                    and not isinstance(run.metrics[k], list)]
            rows[label] = {k: run.metrics[k] for k in keys}
        out[name] = rows
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for name, rows in out.items():
        for label, m in rows.items():
            print(f"{name:10s} {label:18s} " + " ".join(f"{k}={v:.3f}" for k, v in m.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
