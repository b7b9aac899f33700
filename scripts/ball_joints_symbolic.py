"""The collection's models with ball joints (nq ≠ nv) through the symbolic layer.

For each model of tests/data/example_parallel_robots whose tree holds a
Pinocchio spherical joint: the reduced functions' derivation time (s), and
the largest relative difference of the closure, H, C, G between them (on
CasADi's VM) and the Pinocchio back end at ``--samples`` assembled
configurations near the reference one (draws where Pinocchio's own
closure fails are rejected and counted; where the compiled closure's
undamped Newton from the reference configuration misses, it is counted and
warm-started from Pinocchio's solution); ``--compile`` also times the
cold-cache compile of the model queries (the library ``mech.state`` uses).

    python scripts/ball_joints_symbolic.py [--models a,b] [--samples 3] [--compile]
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import yaml

import prr_dyn
from prr_dyn import errors
from prr_dyn.symbolic import lie, reduced

ROOT = Path(__file__).resolve().parents[1] / "tests" / "data" / "example_parallel_robots"


def _rel(a, b) -> float:
    b = np.asarray(b, float)
    a = np.asarray(a, float).reshape(b.shape)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1.0))


def survey(name: str, entry: dict, samples: int, compile_queries: bool) -> str | None:
    try:
        mech = prr_dyn.load(ROOT / entry["urdf"], ROOT / entry["yaml"])
    except errors.PrrDynError as exc:
        return f"{name:22s} does not load: {type(exc).__name__}"
    balls = len(lie.balls(mech.model))
    if not balls:
        return None
    t0 = time.perf_counter()
    f = reduced._build(mech, reduced.NEWTON_ITERATIONS, "rootfinder")
    derive = time.perf_counter() - t0
    rng = np.random.default_rng(0)
    worst, done, rejected, misses = 0.0, 0, 0, 0
    while done < samples and rejected < 10 * samples:
        q_a = mech.neutral[mech.idx_qa] + rng.uniform(-0.02, 0.02, mech.n)
        v_a = rng.normal(size=mech.n)
        try:
            ref = mech.state(q_a, v_a, backend="pinocchio")
        except errors.PrrDynError:          # the draw left the workspace: Pinocchio's solve fails too
            rejected += 1
            continue
        done += 1
        q, _, ok = f.closure(q_a, mech.neutral)
        if not ok:                          # the undamped Newton from the reference configuration
            misses += 1                     # missed; the compiled queries then use Pinocchio's solve
            q, _, ok = f.closure(q_a, ref.q)
        q = np.array(q).ravel()
        H, C, G = f.hcg(q, v_a)
        worst = max(worst, float(np.abs(pin.difference(mech.model, q, ref.q)).max()) if ok else np.inf,
                    _rel(H, ref.H), _rel(C, ref.C), _rel(G, ref.G))
    line = (f"{name:22s} nq {mech.model.nq:3d} nv {mech.model.nv:3d} balls {balls} n {mech.n:2d}  "
            f"derive {derive:6.1f} s  max rel diff vs Pinocchio {worst:.1e} ({done} samples, "
            f"{rejected} rejected, {misses} cold-start Newton misses)")
    if compile_queries:
        from prr_dyn.symbolic.queries import load_queries
        with tempfile.TemporaryDirectory() as cache, warnings.catch_warnings():
            warnings.simplefilter("ignore")
            os.environ["PRR_DYN_CACHE"] = cache
            t0 = time.perf_counter()
            lib = load_queries(mech)
            line += f"  queries {lib.backend} {time.perf_counter() - t0:6.1f} s (cold cache)"
    return line


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", default="", help="comma-separated names (default: all)")
    ap.add_argument("--samples", type=int, default=3)
    ap.add_argument("--compile", action="store_true", help="also time the query library's compile")
    args = ap.parse_args()
    index = yaml.safe_load((ROOT / "index.yaml").read_text())
    names = [m for m in args.models.split(",") if m] or list(index)
    for name in names:
        line = survey(name, index[name], args.samples, args.compile)
        if line:
            print(line, flush=True)


if __name__ == "__main__":
    main()
