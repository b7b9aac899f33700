"""Accuracy of the compiled plant step against a fine reference.

The same runs with the default step (``DEFAULT_SUBSTEPS`` RK4 steps per
1 ms sample) and with ``--fine`` substeps (default 10, the reference):
the P-R-R closed loop (ch5-quad under A-S, ch4-line under PID, the
simulator's default sensors) and, on every other built-in mechanism
(five-bar, Delta, Gough-Stewart), 2 s of a computed-torque motion about
the neutral pose (1.5 Hz sines of 0.2 rad | 0.1 L per actuator, the step's
own ``model`` query for τ). Prints per run max |Δq_a| (m | rad) and max |Δq|
over the full configuration, and the largest loop residual max |Φ(q⁺)| (m)
of the default step. ``--save FILE`` stores the trajectories (npz) to
compare two versions of the step.

A closed loop with a quantized encoder can amplify a 1e-12 m difference
into one encoder count (1.5 µm) where a reading sits on a count boundary:
then the two runs part by counts, not by the step's error (ch4-line).

Run: ``python scripts/step_accuracy.py [--fine 10] [--save FILE]``.
"""
from __future__ import annotations

import argparse

import numpy as np


def closed_loop(preset, controller, substeps):
    from prr_dyn.control import base, registry
    from prr_dyn.model.mechanism import load
    from prr_dyn.simulation.simulator import Simulator
    from prr_dyn.thesis import experiments
    st = experiments.setup(preset, mech=load("prr"))
    sim = Simulator(st.mech, st.plant, dt=st.dt, substeps=substeps)
    model = base.ControllerModel(st.mech, st.plant.armature, resources=sim.res)
    ctx = base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, st.experiment,
                                 st.reference)
    run = sim.run(registry.make(controller, ctx), st.reference, progress=False)
    return np.asarray(run.q), np.asarray(run.q_full), float(np.max(run.closure_residual))


def open_loop(name, substeps, samples=2000, dt=1e-3):
    from prr_dyn.model.mechanism import load
    from prr_dyn.simulation.simulator import PlantConfig, resources
    from prr_dyn.symbolic.step import friction_vector
    mech = load(name)
    plant = PlantConfig.default(mech)
    lib = resources(mech, substeps).step
    n = mech.n
    q0 = mech.neutral[mech.idx_qa].copy()
    amp = np.where(mech.revolute_v[mech.idx_a], 0.2, 0.1 * mech.characteristic_length)
    qa, va, q = q0.copy(), np.zeros(n), mech.neutral.copy()
    fixed = (plant.pi, plant.armature, friction_vector(plant.friction), dt, np.zeros(n), 0.0,
             np.zeros(lib.step.inputs[10].size))
    w, phase = 2 * np.pi * 1.5, np.arange(n)
    QA, Q, res = [], [], 0.0
    for k in range(samples):
        s = np.sin(w * k * dt + phase)
        c = np.cos(w * k * dt + phase)
        acc = -amp * w * w * s + 400 * (q0 + amp * s - qa) + 40 * (amp * w * c - va)
        tau = np.asarray(lib.model(qa, va, acc, q, plant.armature)[5]).ravel()
        o = lib.step(qa, va, q, tau, *fixed)
        if float(np.asarray(o[5]).ravel()[0]) != 1.0:
            raise RuntimeError(f"{name}: step {k} did not converge")
        qa, va, q = (np.asarray(x).ravel().copy() for x in o[:3])
        res = max(res, float(np.asarray(o[3]).ravel()[0]))
        QA.append(qa)
        Q.append(q)
    return np.array(QA), np.array(Q), res


RUNS = {"ch5-quad as": lambda s: closed_loop("ch5-quad", "as", s),
        "ch4-line pid": lambda s: closed_loop("ch4-line", "pid", s),
        "five_bar": lambda s: open_loop("five_bar", s),
        "delta": lambda s: open_loop("delta", s),
        "stewart": lambda s: open_loop("stewart", s)}


def main(argv=None):
    from prr_dyn.symbolic.step import DEFAULT_SUBSTEPS
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fine", type=int, default=10)
    ap.add_argument("--save", default=None)
    args = ap.parse_args(argv)
    saved = {}
    print(f"{'run':14s} {'max|dq_a|':>10s} {'max|dq|':>10s} {'loop gap':>10s}   "
          f"(default {DEFAULT_SUBSTEPS} vs {args.fine} substeps)")
    for name, run in RUNS.items():
        qa, q, gap = run(DEFAULT_SUBSTEPS)
        ra, rq, _ = run(args.fine)
        saved.update({f"{name}|q_a": qa, f"{name}|q": q})
        print(f"{name:14s} {np.abs(qa - ra).max():10.2e} {np.abs(q - rq).max():10.2e} {gap:10.2e}",
              flush=True)
    if args.save:
        np.savez(args.save, **saved)


if __name__ == "__main__":
    main()
