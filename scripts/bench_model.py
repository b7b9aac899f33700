#!/usr/bin/env python3
"""Microseconds per model query from Python, on both back ends of
``mech.state`` (compiled, pinocchio), median of repeated runs, for each
built-in mechanism.

    python scripts/bench_model.py [--json]

state             mech.state(q_a, v_a): closure from the neutral
                  configuration, T, Ṫ, H, C, G (the first example of docs/python.md)
state_warm        the same warm-started at the solved q (``q_guess``)
forward_dynamics  q̈ = H⁻¹(τ − Cq̇ − G) given the State
inverse_dynamics  τ = H q̈ + C q̇ + G given the State
closure           Pinocchio Newton closure solve warm-started 1e-4 (m or rad) away

The compiled library is built (or loaded from the cache) before timing.
"""
from __future__ import annotations

import argparse
import json

import numpy as np
from bench_export import median_us  # one timing protocol for every benchmark (scripts/)

import prr_dyn
from prr_dyn.model import closure, properties

BACKENDS = ("compiled", "pinocchio")


def bench(name: str) -> dict:
    mech = prr_dyn.load(name)
    ref = properties.sample_states(mech, 1, seed=0)[0][0]
    q_a, v_a, q = ref.q_a, ref.v_a, ref.q
    out = {}
    for backend in BACKENDS:
        s = mech.state(q_a, v_a, backend=backend)
        tau = s.H @ np.ones(mech.n)
        qdd = np.ones(mech.n)
        out[backend] = {
            "state": median_us(lambda b=backend: mech.state(q_a, v_a, backend=b)),
            "state_warm": median_us(lambda b=backend: mech.state(q_a, v_a, q, backend=b)),
            "forward_dynamics": median_us(lambda s=s, tau=tau: prr_dyn.forward_dynamics(s, tau)),
            "inverse_dynamics": median_us(lambda s=s, qdd=qdd: prr_dyn.inverse_dynamics(s, qdd)),
        }
    guess = mech.state(q_a + 1e-4, q_guess=q).q
    out["pinocchio"]["closure"] = median_us(lambda: closure.solve(mech, mech.data, q_a, guess))
    out["library"] = mech._queries.backend if mech._queries else "none"
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    results = {name: bench(name) for name in ("prr", "five_bar")}
    if args.json:
        print(json.dumps(results, indent=2))
        return
    cols = [(n, b) for n in results for b in BACKENDS]
    print(f"{'query (µs, median)':20s}" + "".join(f"{n + ' ' + b:>20s}" for n, b in cols))
    for key in results["prr"]["pinocchio"]:
        cells = [results[n][b].get(key) for n, b in cols]
        print(f"{key:20s}" + "".join(f"{c:20.1f}" if c is not None else f"{'-':>20s}" for c in cells))
    print("compiled library: " + ", ".join(f"{n} {r['library']}" for n, r in results.items()))


if __name__ == "__main__":
    main()
