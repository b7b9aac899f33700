"""The encoder in the discrete C-S design (control/convex/noise.py) on
ch6-step: the largest multiple κ of the encoder's deviation the multi-model
LP admits with the design's samples, and the combination's runs over the
parameter box and the payload for each κ asked, over encoder seeds and with
exact encoders, beside its noise-free linear loop.

    python scripts/cs_noise.py [--kappa 0 0.5] [--seeds 10]

Per plant: PPA linear (noise-free, the LP's), PPA of the run with exact
encoders, mean and max over the seeds and the seeds that miss PPA, the
largest ST and the seeds that miss ST.
"""
import argparse

import numpy as np

from prr_dyn.control.convex import design
from prr_dyn.simulation.config import SensorConfig
from prr_dyn.simulation.cs_report import box_runs
from prr_dyn.thesis import experiments


def kappa_max(st, lo=0.0, hi=2.0, steps=10) -> float:
    """The largest κ in [lo, hi] (bisection) for which the design's LP is feasible."""
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if design.design(st, kappa=mid, sensors=SensorConfig()).lp.feasible else (lo, mid)
    return lo


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kappa", type=float, nargs="+", default=[0.0, 0.5])
    ap.add_argument("--seeds", type=int, default=10)
    a = ap.parse_args(argv)
    st = experiments.setup("ch6-step")
    print(f"largest feasible kappa with the design's samples: {kappa_max(st):.3f}")
    seeds = list(range(a.seeds))
    for kappa in a.kappa:
        d = design.design(st, kappa=kappa, sensors=SensorConfig())
        if not d.lp.feasible:
            print(f"\nkappa {kappa:g}: {d.lp.message()}")
            continue
        P = d.problem
        E = np.linalg.norm(P.case_errors(d.combination.closed_loop, st.mech.n), axis=2)
        lin = dict(zip(P.signal_names, 100.0 * E.max(axis=1) / P.translation, strict=True))
        opts = {"kappa": kappa}
        exact = box_runs(st, problem=P, sensors=SensorConfig.exact(), design_options=opts)
        noisy = box_runs(st, problem=P, seeds=seeds, design_options=opts)
        print(f"\nkappa {kappa:g}: {d.lp.message()}\n")
        print("| plant | PPA lin. (%) | PPA run, exact encoders (%) | PPA run mean / max (%) | "
              f"PPA missed (of {len(seeds)}) | ST run max (µm) | ST missed |")
        print("|---|---|---|---|---|---|---|")
        for name, runs in noisy.items():
            ppa = np.array([r["PPA"]["value"] for r in runs])
            st_v = np.array([r["ST"]["value"] for r in runs])
            print(f"| {name} | {lin[name]:.4f} | {exact[name]['PPA']['value']:.4f} | {ppa.mean():.4f} / "
                  f"{ppa.max():.4f} | {int(np.sum(ppa > P.ppa_bound))} | {st_v.max() * 1e6:.2f} | "
                  f"{int(np.sum(st_v > P.band))} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
