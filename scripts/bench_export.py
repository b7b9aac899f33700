#!/usr/bin/env python3
"""Benchmark the model queries: Pinocchio from Python, CasADi VM, compiled C.

    python scripts/bench_export.py [MODEL] [--json] [--states N] [--batch N]

MODEL: a built-in (prr, five_bar, stewart, delta, ...) or a URDF path.

For each query, the median over repeated runs of the time per call (µs),
side by side in one run:

* ``closure``: full q from the actuated q_a, warm-started at the state a
  1 kHz step earlier (Pinocchio path: :func:`prr_dyn.model.closure.solve`);
* from a consistent full state (q, q̇_a), closure excluded:
  ``hcg`` (reduced H, C, G), ``Y`` (Y π = H q̈ + C q̇ + G), ``Y_slotine_li``
  (Y π = H u̇ + C(q, q̇) u + G; Pinocchio path built numerically from H, C, G
  with one body's inertia set to each of 10 basis inertias in turn),
  ``forward_dynamics`` (q̈_a = H⁻¹(τ − C q̇ − G));
* ``batch_Y_1e5_s``: Y over 10⁵ consistent states in one call of
  ``Function.map`` (serial) of the compiled function (s).

Paths: *pinocchio*: the numeric State formulas (K, T, Ṫ from Pinocchio's
frame Jacobians and their time variation, crba, computeCoriolisMatrix,
computeGeneralizedGravity, computeJointTorqueRegressor) called from Python;
*casadi_vm*: the SX functions through ``Function.buffer()``; *compiled*: the
compiled library through ``Function.buffer()`` with the inputs written in
place (``compiled_us``), and including copying the inputs in and returning
output views (``compiled_call_us``). Every path is checked against the
others before it is timed (``max_rel_diff``).

Build times (``build``): the libraries are built into a fresh temporary
cache (cold): load, symbolic functions, then the model library
(:func:`prr_dyn.symbolic.export.load_compiled`) and the simulator's step
library (:func:`prr_dyn.symbolic.step.load_step`), each as wall time and
the CPU time of its compiler processes (on a shared machine the wall time
includes waiting for a core).

``--json`` prints one object: per query name {pinocchio_us, casadi_vm_us,
compiled_us, compiled_call_us, speedup_vs_pinocchio, max_rel_diff}, and
``batch_Y_1e5_s``, ``build``, plus the machine/software context.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
import warnings

import casadi as ca
import numpy as np
import pinocchio as pin

import prr_dyn
from prr_dyn.model import closure
from prr_dyn.model.properties import sample_states
from prr_dyn.model.state import twist_shaping_derivative, twist_shaping_matrix
from prr_dyn.symbolic import build, export, reduced, step
from prr_dyn.symbolic.fast import FastFunction

NAMES = ("closure", "hcg", "Y", "Y_slotine_li", "forward_dynamics")


# --------------------------------------------------------------------------
# the Pinocchio path (numeric, from a consistent full state)
# --------------------------------------------------------------------------

def _kinematics(mech, data, q, v_a):
    """K, T, v, Ṫ at a consistent q (the State formulas without the closure solve)."""
    model = mech.model
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    K = closure.jacobian(mech, data)
    T = twist_shaping_matrix(mech, K)
    v = T @ v_a
    pin.computeJointJacobiansTimeVariation(model, data, q, v)
    Kdot = closure.jacobian_time_variation(mech, data)
    return T, v, twist_shaping_derivative(mech, K, Kdot, T, v_a)


def pin_hcg(mech, data, q, v_a):
    model = mech.model
    T, v, Td = _kinematics(mech, data, q, v_a)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    Ct = pin.computeCoriolisMatrix(model, data, q, v)
    g = pin.computeGeneralizedGravity(model, data, q)
    return T.T @ M @ T, T.T @ (M @ Td + Ct @ T), T.T @ g


def pin_Y(mech, data, q, v_a, qdd_a):
    T, v, Td = _kinematics(mech, data, q, v_a)
    return T.T @ pin.computeJointTorqueRegressor(mech.model, data, q, v, T @ qdd_a + Td @ v_a)


def pin_forward_dynamics(mech, data, q, v_a, tau_a):
    model = mech.model
    T, v, Td = _kinematics(mech, data, q, v_a)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    H = T.T @ M @ T
    b = T.T @ pin.rnea(model, data, q, v, Td @ v_a)
    L = np.linalg.cholesky(H)
    return np.linalg.solve(L.T, np.linalg.solve(L, tau_a - b))


class PinSlotineLi:
    """Y(q, q̇, u, u̇) from H, C, G computed per inertial parameter: the model
    copy holds one body's inertia at a time, set to p_1 = e_1 (unit mass)
    and p_j = e_1 + e_j (j = 2..10), all representable as pin.Inertia; by
    linearity column j of that body is f(p_j) − f(p_1)."""

    def __init__(self, mech):
        self.mech = mech
        self.model = pin.Model(mech.model)
        self.data = self.model.createData()
        basis = np.eye(10)
        basis[0, 1:] = 1.0
        self.inertias = [pin.Inertia.FromDynamicParameters(basis[:, j]) for j in range(10)]

    def __call__(self, q, v_a, u, du):
        model, data, mech = self.model, self.data, self.mech
        T, v, Td = _kinematics(mech, data, q, v_a)
        Tu, a = T @ u, T @ du + Td @ u
        nb = model.njoints - 1
        Y = np.zeros((mech.n, 10 * nb))
        zero = pin.Inertia.Zero()
        for b in range(1, model.njoints):
            model.inertias[b] = zero
        for b in range(1, model.njoints):
            cols = []
            for inertia in self.inertias:
                model.inertias[b] = inertia
                M = pin.crba(model, data, q)
                M = np.triu(M) + np.triu(M, 1).T
                Ct = pin.computeCoriolisMatrix(model, data, q, v)
                g = pin.computeGeneralizedGravity(model, data, q)
                cols.append(T.T @ (M @ a + Ct @ Tu + g))
            model.inertias[b] = zero
            Y[:, 10 * (b - 1)] = cols[0]
            for j in range(1, 10):
                Y[:, 10 * (b - 1) + j] = cols[j] - cols[0]
        return Y


# --------------------------------------------------------------------------
# timing
# --------------------------------------------------------------------------

def median_us(fn, budget_s=0.2, repeat=7) -> float:
    """Median over ``repeat`` rounds of the time per call (µs); each round
    runs about ``budget_s / repeat`` seconds."""
    t0 = time.perf_counter()
    fn()
    once = max(time.perf_counter() - t0, 1e-8)
    number = max(1, int(budget_s / repeat / once))
    rounds = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        rounds.append((time.perf_counter() - t0) / number)
    return statistics.median(rounds) * 1e6


def _rel(a, b):
    a, b = np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
    s = np.linalg.norm(b)
    return float(np.linalg.norm(a - b) / s) if s > 0 else float(np.linalg.norm(a))


def timed_build(build_fn) -> tuple[object, dict]:
    """Run ``build_fn()`` (a cold-cache build); its wall time and the CPU
    time of the compiler processes it ran (s)."""
    c0, t0 = os.times(), time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = build_fn()
    c1, t1 = os.times(), time.perf_counter()
    return out, {"wall_s": t1 - t0,
                 "compiler_cpu_s": (c1.children_user + c1.children_system) - (c0.children_user + c0.children_system)}


def run(model_name: str, n_states: int = 20, n_batch: int = 100_000, budget_s: float = 0.2) -> dict:
    with tempfile.TemporaryDirectory(prefix="prr_dyn_bench_cache.") as cache:
        return _run(model_name, n_states, n_batch, budget_s, cache)


def _run(model_name, n_states, n_batch, budget_s, cache) -> dict:
    t0 = time.perf_counter()
    mech = prr_dyn.load(model_name)
    load_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    funcs = reduced.reduced_functions(mech)
    symbolic_s = time.perf_counter() - t0
    # cold cache (a fresh temporary directory): code generation + compile + load
    lib, build_model = timed_build(lambda: export.load_compiled(mech, funcs=funcs, cache=cache))
    _, build_step = timed_build(lambda: step.load_step(mech, funcs, cache=cache))
    vm = {k: FastFunction(f) for k, f in funcs.functions().items()}
    data = mech.model.createData()
    states, _ = sample_states(mech, n_states, seed=0)
    rng = np.random.default_rng(1)
    n = mech.n
    dt = 1e-3
    # a warm start one 1 kHz step back along the velocity
    prev = [mech.state(s.q_a - dt * s.v_a, s.v_a, q_guess=s.q).q for s in states]
    extra = [(rng.normal(size=n), rng.normal(size=n) * 0.2, rng.normal(size=n)) for _ in states]
    sl = PinSlotineLi(mech)

    def args(name, k):
        s, (x, u, du) = states[k], extra[k]
        return {"closure": (s.q_a, prev[k]), "hcg": (s.q, s.v_a), "Y": (s.q, s.v_a, x),
                "Y_slotine_li": (s.q, s.v_a, u, du), "forward_dynamics": (s.q, s.v_a, x)}[name]

    pin_fn = {"closure": lambda q_a, g: closure.solve(mech, data, q_a, g),
              "hcg": lambda q, v: pin_hcg(mech, data, q, v),
              "Y": lambda q, v, a: pin_Y(mech, data, q, v, a),
              "Y_slotine_li": sl,
              "forward_dynamics": lambda q, v, t: pin_forward_dynamics(mech, data, q, v, t)}

    out = {}
    for name in NAMES:
        # agreement of the three paths at every sampled state
        diff = 0.0
        for k in range(len(states)):
            a = args(name, k)
            ref = pin_fn[name](*a)
            ref = list(ref) if isinstance(ref, tuple) else [ref]
            for path in (vm[name], lib.fast[name]):
                got = path(*a)
                got = got if isinstance(got, list) else [got]
                # strict=False: the compiled closure also returns residual and
                # converged, the Pinocchio reference q alone; compare the outputs both have
                diff = max(diff, *(_rel(g, r) for g, r in zip(got, ref, strict=False)))
        a = args(name, 0)
        p_us = median_us(lambda f=pin_fn[name], a=a: f(*a), budget_s)
        timings = {}
        for label, ff in (("casadi_vm_us", vm[name]), ("compiled_us", lib.fast[name])):
            for dst, src in zip(ff.inputs, a, strict=True):
                dst[:] = src
            timings[label] = median_us(ff.eval, budget_s)
        fast = lib.fast[name]
        call = fast.call
        timings["compiled_call_us"] = median_us(lambda call=call, a=a: call(*a), budget_s)
        out[name] = {"pinocchio_us": p_us, **timings,
                     "speedup_vs_pinocchio": p_us / timings["compiled_us"],
                     "speedup_call_vs_pinocchio": p_us / timings["compiled_call_us"],
                     "max_rel_diff": diff}

    # batch: Y over n_batch consistent states, Function.map of the compiled Y
    q_a = mech.neutral[mech.idx_a][:, None] + rng.uniform(-1, 1, (n, n_batch)) * 0.005
    cl = lib.functions["closure"].map(n_batch)
    q, _, ok = cl(ca.DM(q_a), ca.DM(np.repeat(mech.neutral[:, None], n_batch, 1)))
    converged = float(np.mean(np.array(ok)))
    Ymap = lib.functions["Y"].map(n_batch)
    dq = ca.DM(rng.normal(size=(n, n_batch)) * 0.1)
    ddq = ca.DM(rng.normal(size=(n, n_batch)))
    Ymap(q, dq, ddq)                                   # warm-up (allocation)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        Yb = Ymap(q, dq, ddq)
        times.append(time.perf_counter() - t0)
    # spot check one column block of the batch against the single call
    j = n_batch // 2
    Yj = np.array(Yb)[:, j * funcs.pi.size:(j + 1) * funcs.pi.size]
    check = _rel(Yj, funcs.Y(q[:, j], dq[:, j], ddq[:, j]))
    out["batch_Y_1e5_s"] = statistics.median(times) * (1e5 / n_batch)
    out["batch"] = {"states": n_batch, "median_s": statistics.median(times),
                    "closure_converged_fraction": converged, "max_rel_diff": check}
    out["context"] = {"model": mech.name, "n": n, "nv": mech.model.nv, "n_pi": int(funcs.pi.size),
                      "backend": lib.backend, "casadi": ca.__version__, "pinocchio": pin.__version__,
                      "compiler": (build.find_compiler() or ["none", ""])[1],
                      "flags": {k: list(v) for k, v in (lib.flags or {}).items()}, "python": platform.python_version(),
                      "machine": platform.machine(), "states": n_states,
                      "jobs": build.JOBS}
    out["build"] = {"load_s": load_s, "symbolic_s": symbolic_s, "model_library": build_model,
                    "step_library": build_step}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("model", nargs="?", default="prr", help="built-in name or URDF path (default prr)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--states", type=int, default=20, help="states for the agreement check (default 20)")
    p.add_argument("--batch", type=int, default=100_000, help="states of the batch (default 1e5)")
    args = p.parse_args(argv)
    try:
        res = run(args.model, args.states, args.batch)
    except prr_dyn.PrrDynError as exc:
        print(f"bench_export: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    c = res["context"]
    print(f"{c['model']}: n={c['n']}, nv={c['nv']}, n_pi={c['n_pi']}, backend {c['backend']}, "
          f"CasADi {c['casadi']}, Pinocchio {c['pinocchio']}, {c['compiler']}, {c['jobs']} compile jobs")
    levels = {}
    for k, fl in c["flags"].items():
        levels.setdefault(" ".join(fl), []).append(k)
    print("flags: " + "; ".join(f"{fl}: {', '.join(ks)}" for fl, ks in levels.items()))
    bd = res["build"]
    print(f"cold cache: load {bd['load_s']:.1f} s, symbolic functions {bd['symbolic_s']:.1f} s, model library "
          f"{bd['model_library']['wall_s']:.1f} s wall ({bd['model_library']['compiler_cpu_s']:.1f} s compiler CPU), "
          f"step library {bd['step_library']['wall_s']:.1f} s wall ({bd['step_library']['compiler_cpu_s']:.1f} s CPU)")
    print(f"{'query':18s} {'pinocchio':>11s} {'casadi VM':>11s} {'compiled':>10s} {'+call':>8s} "
          f"{'speedup':>9s} {'max rel diff':>13s}   (µs per call, medians)")
    for name in NAMES:
        r = res[name]
        print(f"{name:18s} {r['pinocchio_us']:11.2f} {r['casadi_vm_us']:11.2f} {r['compiled_us']:10.3f} "
              f"{r['compiled_call_us']:8.3f} {r['speedup_vs_pinocchio']:8.0f}x {r['max_rel_diff']:13.2e}")
    b = res["batch"]
    print(f"batch Y over {b['states']} states (Function.map, compiled): {b['median_s']:.3f} s "
          f"(batch_Y_1e5_s = {res['batch_Y_1e5_s']:.3f}); closure converged "
          f"{100 * b['closure_converged_fraction']:.1f}%, spot check {b['max_rel_diff']:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
