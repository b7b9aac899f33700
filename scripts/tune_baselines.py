"""The one tuning protocol on the P-R-R's tuning path: a thin wrapper of
``prr-dyn tune prr-tuning`` (:mod:`prr_dyn.simulation.tuning` holds the
protocol and its criterion).

``--report-forces`` prints the feed-forward force H q̈_d + C q̇_d + G of the
controllers' model along every P-R-R preset (the basis of the force limit).

Run: ``python scripts/tune_baselines.py [--controllers pid ct] [--quick] [--json]``
(progress on stderr: a bar on a terminal, plain lines elsewhere).
"""
from __future__ import annotations

import argparse

import numpy as np

from prr_dyn.cli import main as cli_main
from prr_dyn.thesis import experiments


def report_forces():
    from prr_dyn.control.base import ControllerModel
    from prr_dyn.model import mechanism
    from prr_dyn.simulation.simulator import drive_armature
    mech = mechanism.load("prr")
    model = ControllerModel(mech, drive_armature(mech))
    for name in experiments.names():
        for payload in ([False, True] if experiments.get(name).payload_variant else [False]):
            ref = experiments.setup(name, payload=payload, mech=mech).reference
            ff = np.array([model.inverse_dynamics(ref.q[k], ref.dq[k], ref.ddq[k]).copy()
                           for k in range(len(ref))])
            print(f"{name:10s} payload={payload!s:5s} max |q̈_d| {np.abs(ref.ddq).max():7.1f} m/s²  "
                  f"max feed-forward |τ| {np.abs(ff).max():7.1f} N (controller model, no payload)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controllers", nargs="+", default=["pid", "ct"])
    ap.add_argument("--quick", action="store_true", help="8-point grid")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--report-forces", action="store_true")
    args = ap.parse_args(argv)
    if args.report_forces:
        report_forces()
        return 0
    return cli_main(["tune", "prr-tuning", "--controllers", *args.controllers]
                    + (["--quick"] if args.quick else []) + (["--json"] if args.json else []))


if __name__ == "__main__":
    raise SystemExit(main())
