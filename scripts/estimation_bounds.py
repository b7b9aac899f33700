"""Cramér-Rao bounds of the thesis masses and the estimators' spread, per trajectory (docs/excitation.md).

    python scripts/estimation_bounds.py [--runs N] [--json] [--presets]

For the multi-sine of ``prr-dyn reproduce``
(:data:`prr_dyn.thesis.reproduce.EXCITATION`, 6 s) and the designed
exciting trajectory (:func:`prr_dyn.identification.excitation.exciting_reference`,
6 periods of 1 s), and with ``--presets`` the ch. 5 presets (ch5-line,
ch5-quad, each with and without payload, Tables 5.2-5.6): ``--runs``
(default 30) closed loops per controller (A-S, adaptive), differing only
by the encoder-noise seed, on the ``ideal`` plant without its unmodelled
damping (the payload kept where the preset has it), default encoders;
per parameter the Cramér-Rao bound and the spread of batch least squares
and of the online estimate (:mod:`prr_dyn.thesis.estimation`), and per
trajectory the worst parameter's bound. Markdown on stdout (``--json``: the rows).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

import prr_dyn
from prr_dyn.errors import PrrDynError
from prr_dyn.identification.excitation import exciting_reference
from prr_dyn.simulation.simulator import PlantConfig
from prr_dyn.thesis import estimation, experiments, reproduce

PRESETS = (("ch5-line", False), ("ch5-quad", False), ("ch5-line", True), ("ch5-quad", True))


def setups(mech, presets: bool) -> dict:
    matched = PlantConfig.default(mech, damping=0.0)
    out = {"multi-sine": reproduce.excitation_setup(mech, plant=matched),
           "designed": reproduce.excitation_setup(
               mech, plant=matched, reference=exciting_reference(
                   mech, ik=experiments.prr_inverse_kinematics(mech)))}
    for name, payload in PRESETS if presets else ():
        st = experiments.setup(name, payload=payload, mech=mech)
        out[f"{name}{' + payload' if payload else ''}"] = replace(
            st, plant=PlantConfig.default(mech, pi=st.plant.pi, damping=0.0))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--presets", action="store_true")
    args = ap.parse_args(argv)
    mech = prr_dyn.load("prr")
    t0 = time.perf_counter()
    studies, worst = {}, {}
    for label, st in setups(mech, args.presets).items():
        for c in ("as", "adaptive"):
            try:
                studies[f"{label}, {c} runs"] = res = estimation.study(st, c, args.runs)
            except PrrDynError as exc:
                print(f"{label}, {c}: not estimated: {exc}", file=sys.stderr)
                continue
            worst[label] = (res["names"][int(res["crb"].argmax())], float(res["crb"].max()))
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        md, doc = estimation.write(tmp, studies, plant=reproduce.ESTIMATION_PLANT)
    if args.json:
        print(json.dumps(doc["rows"], indent=2, default=float))
        return 0
    print("\n".join(md))
    print("| trajectory | worst parameter | its bound (g) |\n|---|---|---|")
    for label, (name, b) in worst.items():
        print(f"| {label} | {name} | {1e3 * b:.3f} |")
    print(f"\n{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
