#!/usr/bin/env python3
"""Microseconds per model query through Pinocchio from Python, median of
repeated runs, for each built-in mechanism.

    python scripts/bench_model.py [--json]

closure           Newton closure solve warm-started 1e-4 (m or rad) away
state_hcg         State at a solved configuration (T, Ṫ, H, C, G; the
                  closure check costs one residual evaluation, no iteration)
forward_dynamics  q̈ = H⁻¹(τ − Cq̇ − G) given the State
inverse_dynamics  τ = Tᵀ rnea(q, v, Tq̈ + Ṫq̇) given the State
"""
from __future__ import annotations

import argparse
import json
import numpy as np

import prr_dyn
from prr_dyn.model import closure
from prr_dyn.model import properties

from bench_export import median_us   # one timing protocol for every benchmark (scripts/)


def bench(name: str) -> dict:
    mech = prr_dyn.load(name)
    s = properties.sample_states(mech, 1, seed=0)[0][0]
    guess = mech.state(s.q_a + 1e-4, q_guess=s.q).q
    tau = s.H @ np.ones(mech.n)
    return {
        "closure": median_us(lambda: closure.solve(mech, mech.data, s.q_a, guess)),
        "state_hcg": median_us(lambda: mech.state(s.q_a, s.v_a, q_guess=s.q)),
        "forward_dynamics": median_us(lambda: prr_dyn.forward_dynamics(s, tau)),
        "inverse_dynamics": median_us(lambda: prr_dyn.inverse_dynamics(s, np.ones(mech.n))),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    results = {name: bench(name) for name in ("prr", "five_bar")}
    if args.json:
        print(json.dumps(results, indent=2))
        return
    print(f"{'query (µs, median)':20s}" + "".join(f"{n:>12s}" for n in results))
    for key in next(iter(results.values())):
        print(f"{key:20s}" + "".join(f"{results[n][key]:12.1f}" for n in results))


if __name__ == "__main__":
    main()
