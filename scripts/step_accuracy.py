"""Accuracy of the compiled plant step against a fine reference.

The same runs with the default step (``DEFAULT_SUBSTEPS`` RK4 steps per
1 ms sample) and with ``--fine`` substeps (default 10, the reference):
the P-R-R closed loop (ch5-quad under A-S, ch4-line under PID, the
simulator's default sensors) and, on every other built-in mechanism
(five-bar, Delta, Gough-Stewart), 2 s of a computed-torque motion about
the neutral pose (1.5 Hz sines of 0.2 rad | 0.1 L per actuator, the step's
own ``model`` query for τ). Prints per run max |Δq_a| (m | rad) and max |Δq|
over the full configuration, and the largest loop residual max |Φ(q⁺)| (m)
of the default step, each beside its bound: max |Δq_a| ≤ 2× the value of
:data:`BASELINE` (the step's error, so that a regression of the step shows
and round-off on other machines does not), loop gap ≤ :data:`GAP_BOUND`.
Exits 1 when a value exceeds its bound, naming the run and the value.
``--json`` prints one JSON object instead of the table. ``--save FILE``
stores the trajectories (npz) to compare two versions of the step.

A closed loop with a quantized encoder can amplify a 1e-12 m difference
into one encoder count (1.5 µm) where a reading sits on a count boundary:
then the two runs part by counts, not by the step's error (ch4-line).

Run: ``python scripts/step_accuracy.py [--fine 10] [--json] [--save FILE]``.
"""
from __future__ import annotations

import argparse
import json
import sys

import numpy as np

#: max |Δq_a| (m | rad) of each run against the 10-substep reference, as
#: measured with the step of DEFAULT_SUBSTEPS = 1 (python scripts/step_accuracy.py;
#: the accuracy table of docs/architecture.md, "Where a compiled sample's
#: time goes"). The bound is BOUND_FACTOR times it.
BASELINE = {"ch5-quad as": 7.75e-10, "ch4-line pid": 2.84e-6, "five_bar": 1.17e-11,
            "delta": 4.57e-13, "stewart": 4.16e-14}
#: Bound / baseline: the values are the step's truncation error, repeated to
#: their 3 printed digits run after run, so round-off (another machine, BLAS
#: or compiler) leaves them far inside 2×, while a step that loses an order
#: of accuracy (h⁵ → h⁴ local error) or a wrong stage moves them by orders of
#: magnitude. ch4-line's value is ~2 encoder counts (1.5 µm each, module
#: docstring): one more count stays inside, two more do not.
BOUND_FACTOR = 2.0
#: Largest loop residual max |Φ(q⁺)| (m) of the default step: every step ends
#: with its closure solved to round-off (measured ≤ 3.3e-16 m), so 1e-12 m is
#: far above round-off and far below any closure that did not converge.
GAP_BOUND = 1e-12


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


def check(name, dq_a, dq, gap) -> dict:
    """One run's values, bounds and the names of those exceeded."""
    bound = BOUND_FACTOR * BASELINE[name]
    exceeded = [f"{name}: max|dq_a| {dq_a:.3g} > bound {bound:.3g}"] if not dq_a <= bound else []
    if not gap <= GAP_BOUND:
        exceeded.append(f"{name}: loop gap {gap:.3g} m > bound {GAP_BOUND:.3g} m")
    return {"max_dq_a": dq_a, "bound_dq_a": bound, "baseline_dq_a": BASELINE[name], "max_dq": dq,
            "loop_gap_m": gap, "bound_loop_gap_m": GAP_BOUND, "exceeded": exceeded}


def main(argv=None) -> int:
    from prr_dyn.symbolic.step import DEFAULT_SUBSTEPS
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fine", type=int, default=10)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--save", default=None)
    args = ap.parse_args(argv)
    saved, rows = {}, {}
    if not args.json:
        print(f"{'run':14s} {'max|dq_a|':>10s}   {'bound':>8s} {'max|dq|':>10s} {'loop gap':>10s}   "
              f"{'bound':>8s}   (default {DEFAULT_SUBSTEPS} vs {args.fine} substeps)")
    for name, run in RUNS.items():
        qa, q, gap = run(DEFAULT_SUBSTEPS)
        ra, rq, _ = run(args.fine)
        saved.update({f"{name}|q_a": qa, f"{name}|q": q})
        r = rows[name] = check(name, float(np.abs(qa - ra).max()), float(np.abs(q - rq).max()), gap)
        if not args.json:
            le_a = "≤" if r["max_dq_a"] <= r["bound_dq_a"] else ">"
            le_g = "≤" if gap <= GAP_BOUND else ">"
            print(f"{name:14s} {r['max_dq_a']:10.2e} {le_a} {r['bound_dq_a']:8.2e} {r['max_dq']:10.2e} "
                  f"{gap:10.2e} {le_g} {GAP_BOUND:8.0e}   {'EXCEEDED' if r['exceeded'] else 'ok'}",
                  flush=True)
    if args.save:
        np.savez(args.save, **saved)
    exceeded = [e for r in rows.values() for e in r["exceeded"]]
    if args.json:
        print(json.dumps({"substeps": DEFAULT_SUBSTEPS, "fine": args.fine, "bound_factor": BOUND_FACTOR,
                          "runs": rows, "exceeded": exceeded, "ok": not exceeded}, indent=2))
    for e in exceeded:
        print(f"step_accuracy: bound exceeded: {e}", file=sys.stderr)
    return 1 if exceeded else 0


if __name__ == "__main__":
    raise SystemExit(main())
