#!/usr/bin/env python3
"""Microseconds per model query through Pinocchio from Python, median of
repeated runs, for each built-in mechanism.

    python scripts/bench_model.py [--repeat N] [--json]

closure           Newton closure solve warm-started 1e-4 (m or rad) away
state_hcg         State at a solved configuration (T, Ṫ, H, C, G; the
                  closure check costs one residual evaluation, no iteration)
forward_dynamics  q̈ = H⁻¹(τ − Cq̇ − G) given the State
inverse_dynamics  τ = Tᵀ rnea(q, v, Tq̈ + Ṫq̇) given the State
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

import prr_dyn
from prr_dyn import closure, properties


def median_us(fn, repeat: int, inner: int = 20) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return float(np.median(times) * 1e6)


def bench(name: str, repeat: int) -> dict:
    mech = prr_dyn.load(name)
    s = properties.sample_states(mech, 1, seed=0)[0][0]
    guess = mech.state(s.q_a + 1e-4, q_guess=s.q).q
    tau = s.H @ np.ones(mech.n)
    return {
        "closure": median_us(lambda: closure.solve(mech, mech.data, s.q_a, guess), repeat),
        "state_hcg": median_us(lambda: mech.state(s.q_a, s.v_a, q_guess=s.q), repeat),
        "forward_dynamics": median_us(lambda: prr_dyn.forward_dynamics(s, tau), repeat),
        "inverse_dynamics": median_us(lambda: prr_dyn.inverse_dynamics(s, np.ones(mech.n)), repeat),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    results = {name: bench(name, args.repeat) for name in ("prr", "five_bar")}
    if args.json:
        print(json.dumps(results, indent=2))
        return
    print(f"{'query (µs, median)':20s}" + "".join(f"{n:>12s}" for n in results))
    for key in next(iter(results.values())):
        print(f"{key:20s}" + "".join(f"{results[n][key]:12.1f}" for n in results))


if __name__ == "__main__":
    main()
