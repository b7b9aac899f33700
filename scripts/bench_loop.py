"""Cost of the closed loop, compiled against the Python reference, in one run.

For MODEL (default ``prr``; any model the core loads, e.g. a Gough-Stewart
URDF path) and every built-in controller:

* µs per 1 kHz sample and real-time factor of a whole run, compiled loop
  (``Simulator.run``'s default for built-in controllers) and Python loop
  (``compiled=False``), best of ``--repeat`` after one warm-up (compilation
  and loading of the cached libraries excluded);
* the compiled law alone, at the run's final state (``law_us``: at rest,
  each closure solve returns its warm start) and in motion
  (``law_in_motion_us``: the run's own law inputs replayed), and the plant
  step alone (RK4 + closure solves + residuals, replaying the run's steps),
  CPU time in the same process, and the compiled closed-loop sample's CPU
  time over the plant step's;
* batch throughput: ``--batch`` runs (seeds 0..B−1) of ch5-line under A-S
  through :func:`prr_dyn.simulation.batch.simulate_batch`.

On the P-R-R the runs are the thesis presets (ch5-quad; ch6-step for cs);
other models hold their neutral pose for ``--samples`` samples (the cost of
a sample does not depend on the motion beyond the Newton iterations).
Goals (the 2-core development machine): on the P-R-R every controller ≥ 100×
real time, compiled closed-loop sample ≤ 1.5× the plant step, plant step
≤ 4.5 µs, compiled A-S sample (law alone, in motion) ≤ 5 µs, 1000 runs of
ch5-line with A-S ≤ 2 s; off the P-R-R (the 6-UPS's goals) plant step ≤ 35
µs per 1 ms, CT ≥ 20× and A-S ≥ 12× real time, their laws in motion ≤ 15
and ≤ 45 µs. The report gives measured against
goal and, for the real-time and ratio goals, the ``limit``: the value with
nothing but the law and the plant step (law in motion + step: no Python,
no copies), which no change around them can pass. The A-S sample's two
closure solves (at the reading and at the last interval's midpoint, the
prediction data) and its regressors all depend on the measured reading;
what depends on the reference alone (J_p^d, q̈^d over the hold) is already
part of the reference rows, computed once per reference. Timings on a
shared machine vary by ~2×. ``$PRR_DYN_O1=1`` compiles the loop and plant
step libraries at -O1 whatever their size
(:func:`prr_dyn.simulation.loop.opt_in_flags`; the report's ``flags``).

Run: ``python scripts/bench_loop.py [MODEL] [--repeat 3] [--batch 1000] [--json]``.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

CONTROLLERS = ("pid", "ct", "sync", "as", "adaptive", "cs")


def _timed(f, repeat: int, clock=time.perf_counter) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = clock()
        f()
        best = min(best, clock() - t0)
    return best


def _per_call_us(fast, calls: int = 2000, repeat: int = 3) -> float:
    """CPU µs per call (process time: a shared machine's load inflates it less)."""
    def many():
        for _ in range(calls):
            fast.eval()
    return 1e6 * _timed(many, repeat, time.process_time) / calls


def _setups(mech, samples):
    from prr_dyn.reference import trajectory
    from prr_dyn.simulation.simulator import PlantConfig
    from prr_dyn.thesis import experiments
    if mech.name == "prr":
        return {c: experiments.setup("ch6-step" if c == "cs" else "ch5-quad", mech=mech)
                for c in CONTROLLERS}
    ref = trajectory.constant_reference(mech, mech.neutral[mech.idx_a], samples)
    st = experiments.Setup(mech, None, False, ref, PlantConfig.default(mech), 1e-3)
    return {c: st for c in CONTROLLERS if c != "cs"}


def _replay_us(fast, fill, N: int, repeat: int) -> float:
    """CPU µs per call of ``fast`` over N samples, ``fill(inputs, k)`` setting
    sample k's inputs; the copies (~1 µs of Python per sample) are measured
    apart and removed."""
    fi = fast.inputs

    def replay():
        for k in range(N):
            fill(fi, k)
            fast.eval()

    def copies():
        for k in range(N):
            fill(fi, k)
    cpu = time.process_time
    return 1e6 * (_timed(replay, repeat, cpu) - _timed(copies, repeat, cpu)) / N


def plant_step_us(sim, st, run, repeat) -> float:
    """CPU µs per plant step alone, replaying the run's own steps (states and
    applied forces), so that the Newton iterations are those of the run."""
    from prr_dyn.symbolic.step import friction_vector
    step = sim.res.step.step
    si = step.inputs
    si[4][:], si[5][:], si[6][:] = st.plant.pi, st.plant.armature, friction_vector(st.plant.friction)
    si[7][:], si[9][:] = st.dt, sim.sensors.resolution
    q, dq, qf, tau = run.q, run.dq, run.q_full, run.tau

    def fill(i, k):
        i[0][:], i[1][:], i[2][:], i[3][:] = q[k], dq[k], qf[k], tau[k]
    return _replay_us(step, fill, len(q) - 1, repeat)


def law_in_motion_us(sim, st, law, cl, ctrl, repeat) -> float:
    """CPU µs per compiled law sample alone along the run: the loop is
    iterated one sample at a time from the run's start (same seeded noise)
    to record the law's inputs, which are then replayed. At the run's final
    state (``law_us``) the reading is at rest and each closure solve returns
    its warm start after one residual test; in motion each takes 2-3 Newton
    iterations."""
    from prr_dyn.control.laws import reference_rows
    from prr_dyn.simulation import loop
    start = sim.start(st.reference)
    N, noise = start["N"], start["noise"]
    y0 = sim.first_reading(start["q_a"], noise[0])
    ctrl.reset(0.0, y0, st.reference.sample(0))
    rows = reference_rows(st.reference)
    acc = loop.initial_state(law.state_of(ctrl), start["q_a"], start["v_a"], start["full"], y0)
    data = np.column_stack([rows[:N - 1], noise[1:N]])
    p_law = law.params_of(ctrl)
    p_plant = loop.plant_vector(sim.plant, st.dt, sim.sensors.resolution, start["geometry"])
    one = cl.batch(1, 1, 1)
    accs = np.empty((N - 1, acc.size))
    for k in range(N - 1):
        accs[k] = acc
        i = one.inputs
        i[0][:], i[1][:], i[2][:], i[3][:] = acc, data[k], p_law, p_plant
        one.eval()
        acc = one.outputs[0].copy()
    parts = cl.split_state(accs.T)
    x, y = parts["x"].T.copy(), parts["y"].T.copy()
    fl = cl.final
    fl.inputs[3][:] = p_law

    def fill(i, k):
        i[0][:], i[1][:], i[2][:] = x[k], y[k], rows[k]
    return _replay_us(fl, fill, N - 1, repeat)


def _options(name, mech) -> dict:
    """Off the P-R-R the adaptive laws estimate every link's mass (the
    thesis set names P-R-R links)."""
    if name not in ("as", "adaptive") or mech.name == "prr":
        return {}
    import pinocchio as pin

    from prr_dyn.identification.parameters import link_inertia, mass_set
    links = [f.name for f in mech.model.frames if f.type == pin.FrameType.BODY and f.parentJoint > 0
             and link_inertia(mech, f.name)[1].mass > 0]
    return {"parameter_set": mass_set(mech, {f"m_{k}": (k,) for k in links})}


def bench_controller(name, st, repeat):
    from prr_dyn.control import base, registry
    from prr_dyn.simulation import loop
    from prr_dyn.simulation.simulator import Simulator
    sim = Simulator(st.mech, st.plant, dt=st.dt)

    def make():
        model = base.ControllerModel(st.mech, st.plant.armature, resources=sim.res)
        ctx = base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, st.experiment,
                                     st.reference)
        return registry.make(name, ctx, **_options(name, st.mech))
    N = len(st.reference)
    out = {"controller": name, "experiment": st.experiment.name if st.experiment else "hold",
           "samples": N, "simulated_s": (N - 1) * st.dt}
    for mode, compiled in (("compiled", True), ("python", False)):
        sim.run(make(), st.reference, progress=False, compiled=compiled)      # warm-up
        walls, cpus = [], []
        for _ in range(repeat if compiled else 1):
            ctrl = make()
            c0 = time.process_time()
            walls.append(sim.run(ctrl, st.reference, progress=False, compiled=compiled).wall_s)
            cpus.append(time.process_time() - c0)
        w = min(walls)
        out[f"{mode}_us_per_sample"] = 1e6 * w / N
        out[f"{mode}_real_time_factor"] = (N - 1) * st.dt / w
        # process CPU time of the whole run() call (reset, poses included):
        # less sensitive than wall time to other processes on a shared machine
        out[f"{mode}_cpu_us_per_sample"] = 1e6 * min(cpus) / N
        out[f"{mode}_cpu_real_time_factor"] = (N - 1) * st.dt / min(cpus)
    ctrl = make()
    run = sim.run(ctrl, st.reference, progress=False)
    law = loop.law_of(ctrl)
    cl = loop.compiled_loop(law, sim.res, st.mech)
    fl = cl.final
    fl.inputs[0][:] = law.state_of(ctrl)
    fl.inputs[1][:] = run.y[-1]
    fl.inputs[2][:] = law.ref.pack({k: v for k, v in zip(
        ("t", "q", "dq", "ddq", "ddq_hold", "Jp"),
        (run.t[-1], st.reference.q[-1], st.reference.dq[-1], st.reference.ddq[-1],
         st.reference.ddq_hold[-1], st.reference.Jp[-1]), strict=True)})
    fl.inputs[3][:] = law.params_of(ctrl)
    out["law_us"] = _per_call_us(fl)
    out["law_in_motion_us"] = law_in_motion_us(sim, st, law, cl, make(), repeat)
    out["plant_step_us"] = plant_step_us(sim, st, run, repeat)
    # what the loop could reach with nothing but the law and the step: no
    # Python around the calls, no copies between them
    out["law_and_step_real_time_factor"] = 1e6 * st.dt / (out["law_in_motion_us"] + out["plant_step_us"])
    out["law_and_step_over_plant_step"] = 1.0 + out["law_in_motion_us"] / out["plant_step_us"]
    out["speedup"] = out["python_us_per_sample"] / out["compiled_us_per_sample"]
    # CPU time against CPU time (both in this process, same run)
    out["sample_over_plant_step"] = out["compiled_cpu_us_per_sample"] / out["plant_step_us"]
    return out


def bench_batch(mech, runs, repeat):
    from prr_dyn.simulation.batch import simulate_batch
    from prr_dyn.thesis import experiments
    st = experiments.setup("ch5-line", mech=mech)
    simulate_batch(st, "as", seeds=list(range(min(runs, 4))))              # warm-up
    best = None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        b = simulate_batch(st, "as", seeds=list(range(runs)))
        total, cpu = time.perf_counter() - t0, time.process_time() - c0
        if best is None or total < best[0]:
            best = (total, cpu, b)
    total, cpu, b = best
    threads = os.cpu_count() or 1
    return {"experiment": "ch5-line", "controller": "as", "runs": runs, "samples_per_run": b.samples,
            "wall_total_s": total, "wall_loops_s": b.wall_s, "cpu_total_s": cpu,
            "cpu_loops_s": b.cpu_s, "cpu_python_s": cpu - b.cpu_s, "threads": threads,
            # what the call takes on an idle machine: the loops spread over the threads
            "idle_estimate_s": b.cpu_s / threads + (cpu - b.cpu_s),
            "runs_per_s": runs / total,
            "us_per_sample": b.us_per_sample, "real_time_factor": b.real_time_factor}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model", nargs="?", default="prr")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--batch", type=int, default=1000, help="runs of the batch benchmark (0: skip)")
    ap.add_argument("--samples", type=int, default=1001, help="samples per run off the P-R-R")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    from prr_dyn.model.mechanism import load
    mech = load(args.model)
    from prr_dyn.errors import InputValueError
    rows = []
    for c, st in _setups(mech, args.samples).items():
        try:
            rows.append(bench_controller(c, st, args.repeat))
        except InputValueError as exc:      # no compiled law here (it runs in Python)
            print(f"{c}: skipped: {exc}", file=sys.stderr)
    batch = bench_batch(mech, args.batch, args.repeat) if args.batch and mech.name == "prr" else None
    step_us = float(np.median([r["plant_step_us"] for r in rows]))
    as_row = next((r for r in rows if r["controller"] == "as"), None)
    # "limit": what the loop would reach with nothing but the law (in
    # motion) and the plant step, i.e. without any cost around them; a goal
    # beyond its limit needs a cheaper law or step, not a cheaper loop
    if mech.name == "prr":
        goals = {
            "every_controller_cpu_rtf_ge_100": {"goal": 100.0, "measured": min(
                r["compiled_cpu_real_time_factor"] for r in rows),
                "limit": min(r["law_and_step_real_time_factor"] for r in rows)},
            "sample_over_plant_step_le_1.5": {"goal": 1.5,
                                              "measured": max(r["sample_over_plant_step"] for r in rows),
                                              "limit": max(r["law_and_step_over_plant_step"] for r in rows)},
            "plant_step_us_le_4.5": {"goal": 4.5, "measured": step_us},
            "as_law_us_le_5": {"goal": 5.0, "measured": as_row["law_in_motion_us"] if as_row else None},
        }
    else:
        # a platform's goals (the 6-UPS's: half MuJoCo's cost at matched
        # accuracy for the step; CT and A-S fast enough for 30-run statistics)
        ct_row = next((r for r in rows if r["controller"] == "ct"), None)

        def field(row, key):
            return row[key] if row else None
        goals = {
            "plant_step_us_le_35": {"goal": 35.0, "measured": step_us},
            "ct_cpu_rtf_ge_20": {"goal": 20.0, "measured": field(ct_row, "compiled_cpu_real_time_factor"),
                                 "limit": field(ct_row, "law_and_step_real_time_factor")},
            "as_cpu_rtf_ge_12": {"goal": 12.0, "measured": field(as_row, "compiled_cpu_real_time_factor"),
                                 "limit": field(as_row, "law_and_step_real_time_factor"),
                                 "plant_step_alone_real_time_factor": 1e6 * 1e-3 / step_us},
            "ct_law_us_le_15": {"goal": 15.0, "measured": field(ct_row, "law_in_motion_us")},
            "as_law_us_le_45": {"goal": 45.0, "measured": field(as_row, "law_in_motion_us")},
        }
    for k, g in goals.items():
        if g["measured"] is not None:
            g["met"] = bool(g["measured"] >= g["goal"]) if "_ge_" in k else \
                bool(g["measured"] <= g["goal"])
    from prr_dyn.simulation.loop import opt_in_flags
    report = {"model": mech.name, "flags": opt_in_flags() or "size policy", "controllers": rows,
              "plant_step_us": step_us, "batch": batch,
              "goals": goals, "load_average_1min": os.getloadavg()[0], "cpus": os.cpu_count()}
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"{mech.name}: plant step alone {step_us:.2f} µs CPU (load average "
          f"{report['load_average_1min']:.1f} on {report['cpus']} CPUs)")
    print(f"{'ctrl':9s} {'exp':9s} {'comp cpu µs':>11s} {'cpu RTF':>8s} {'wall RTF':>8s} "
          f"{'py cpu µs':>9s} {'py RTF':>7s} {'law µs':>7s} {'moving':>7s} {'step µs':>7s} {'/step':>6s}")
    for r in rows:
        print(f"{r['controller']:9s} {r['experiment']:9s} {r['compiled_cpu_us_per_sample']:11.2f} "
              f"{r['compiled_cpu_real_time_factor']:8.1f} {r['compiled_real_time_factor']:8.1f} "
              f"{r['python_cpu_us_per_sample']:9.1f} {r['python_cpu_real_time_factor']:7.1f} "
              f"{r['law_us']:7.2f} {r['law_in_motion_us']:7.2f} {r['plant_step_us']:7.2f} "
              f"{r['sample_over_plant_step']:6.2f}")
    if batch:
        print(f"batch: {batch['runs']} runs of ch5-line (as): {batch['wall_total_s']:.2f} s wall, CPU "
              f"{batch['cpu_loops_s']:.2f} s in the loops + {batch['cpu_python_s']:.2f} s Python; "
              f"idle-machine estimate {batch['idle_estimate_s']:.2f} s on {batch['threads']} threads")
    for k, g in goals.items():
        print(f"goal {k}: measured {g['measured']}, goal {g['goal']}, met {g.get('met')}"
              + (f", limit {g['limit']:.3g}" if g.get("limit") is not None else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
