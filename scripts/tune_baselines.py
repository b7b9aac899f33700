"""The one tuning protocol for every controller of prr-dyn.

Every controller is tuned by this script, the same way, so that the
comparisons of the presets are fair:

1. **Tuning path, not a preset**: a triangle (15, 10) → (55, 25) → (25, 60)
   → (15, 10) mm with φ 45° → 45.5° → 44.5° → 45°, v_max 0.2 m/s, a_max
   100 m/s² (trapezoid), 0.3 s dwell after each vertex. It spans the
   presets' workspace and speeds without being one of them.
2. **Same plant, drives and sensors** as ``prr-dyn run``: the default
   :class:`~prr_dyn.simulation.simulator.PlantConfig` (armature, damping, 4000 N force
   limits) and :class:`~prr_dyn.simulation.simulator.SensorConfig` (1.5 µm encoder
   counts, 0.5-count noise, seed 0), the controller's model with armature,
   without damping.
3. **One parameter per controller**, the closed-loop bandwidth ω (rad/s):
   the PID's triple pole at −ω on the nominal joint masses, the computed
   torque's double pole at −ω (see their module docstrings). Grid: 24
   values geometric from 20 to 600 rad/s.
4. **Criterion**: minimize the largest joint error max_i max_t |e_i| over
   the run, subject to
   (a) the run completes (no closure failure: the motion stayed in the
   workspace),
   (b) saturated samples ≤ 2 % (the drives may clip at the trapezoid's
   acceleration steps, not persistently),
   (c) force ripple at rest ≤ 1 % of the force limit: the standard
   deviation of τ over the last 0.25 s of the final dwell (the sensors'
   noise fed back through the gains, which heats motors and excites the
   structure on a real machine) ≤ 40 N.
   The chosen ω is then written into the controller module by hand
   (``TUNED_BANDWIDTH``); the script prints the line.

``--report-forces`` prints the feed-forward force H q̈_d + C q̇_d + G of the
controllers' model along every preset (the basis of the force limit).

Run: ``python scripts/tune_baselines.py [--controllers pid ct] [--quick] [--json]``
(a progress bar on stderr, terminal only, not with ``--json``).
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from prr_dyn.thesis import experiments
from prr_dyn.model import mechanism
from prr_dyn.simulation import trajectory
from prr_dyn.errors import PrrDynError
from prr_dyn.progress import bar as progress_bar
from prr_dyn.thesis.experiments import DEG, MM
from prr_dyn.simulation.runner import simulate
from prr_dyn.simulation.simulator import PlantConfig

TUNING_VERTICES = np.array([(15 * MM, 10 * MM, 45 * DEG), (55 * MM, 25 * MM, 45.5 * DEG),
                            (25 * MM, 60 * MM, 44.5 * DEG), (15 * MM, 10 * MM, 45 * DEG)])
TUNING_LIMITS = dict(v_max=0.2, a_max=100.0, dwell=0.3)
GRID = np.geomspace(20.0, 600.0, 24)
MAX_SATURATED = 0.02
RIPPLE_FRACTION = 0.01
RIPPLE_WINDOW_S = 0.25


def tuning_setup(mech=None):
    mech = mech or mechanism.load("prr")
    task = trajectory.task_trajectory(TUNING_VERTICES, dt=1e-3, **TUNING_LIMITS)
    ref = trajectory.to_joint_space(task, mech, experiments.prr_inverse_kinematics(mech))
    exp = experiments.Experiment("tuning-triangle", "tuning triangle (not a preset)", "–",
                                 TUNING_VERTICES, TUNING_LIMITS["v_max"], TUNING_LIMITS["a_max"],
                                 TUNING_LIMITS["dwell"])
    return experiments.Setup(mech, exp, False, ref, PlantConfig.default(mech), 1e-3)


def evaluate(st, controller, bandwidth) -> dict:
    try:
        run = simulate(st.experiment.name, controller, setup=st,
                       controller_options={"bandwidth": float(bandwidth)})
    except PrrDynError as exc:
        return {"bandwidth": float(bandwidth), "ok": False, "why": str(exc)[:80]}
    m = run.metrics
    window = int(RIPPLE_WINDOW_S / st.dt)
    ripple = float(np.std(run.result.tau[-window - 1:-1], axis=0).max())
    lim = float(np.min(st.plant.force_limit))
    err = max(m["max_abs_error_q_mm"])
    ok = m["saturated_fraction"] <= MAX_SATURATED and ripple <= RIPPLE_FRACTION * lim \
        and np.isfinite(err)
    why = [] if ok else [w for w, bad in (("saturation", m["saturated_fraction"] > MAX_SATURATED),
                                          ("ripple", ripple > RIPPLE_FRACTION * lim)) if bad]
    return {"bandwidth": float(bandwidth), "ok": bool(ok), "why": ",".join(why),
            "max_error_q_mm": err, "rms_error_q_mm": max(m["rms_error_q_mm"]),
            "saturated_fraction": m["saturated_fraction"], "ripple_N": ripple,
            "peak_force_N": m["peak_force_N"]}


def tune(controller, st, grid=GRID, bar=None) -> dict:
    """Evaluate ``controller`` at every bandwidth of ``grid``; ``bar``: a
    progress bar advanced once per bandwidth."""
    rows = []
    for w in grid:
        if bar is not None:
            bar.set_postfix_str(f"{controller} ω = {w:.0f} rad/s")
        rows.append(evaluate(st, controller, w))
        if bar is not None:
            bar.update(1)
    feasible = [r for r in rows if r["ok"]]
    best = min(feasible, key=lambda r: r["max_error_q_mm"]) if feasible else None
    return {"controller": controller, "rows": rows, "best": best}


def report_forces():
    mech = mechanism.load("prr")
    from prr_dyn.control.base import ControllerModel
    from prr_dyn.simulation.simulator import drive_armature
    model = ControllerModel(mech, drive_armature(mech))
    for name in experiments.names():
        for payload in ([False, True] if experiments.get(name).payload_variant else [False]):
            st = experiments.setup(name, payload=payload, mech=mech)
            ref = st.reference
            ff = np.array([model.inverse_dynamics(ref.q[k], ref.dq[k], ref.ddq[k]).copy()
                           for k in range(len(ref))])
            print(f"{name:9s} payload={payload!s:5s} max |q̈_d| {np.abs(ref.ddq).max():7.1f} m/s²  "
                  f"max feed-forward |τ| {np.abs(ff).max():7.1f} N (controller model, no payload)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controllers", nargs="+", default=["pid", "ct"])
    ap.add_argument("--quick", action="store_true", help="8-point grid")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--report-forces", action="store_true")
    args = ap.parse_args(argv)
    if args.report_forces:
        report_forces()
        return 0
    st = tuning_setup()
    grid = np.geomspace(20.0, 600.0, 8) if args.quick else GRID
    with progress_bar(len(grid) * len(args.controllers), "tuning", enabled=not args.json,
                      unit="run") as bar:
        results = [tune(c, st, grid, bar) for c in args.controllers]
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    for res in results:
        print(f"\n== {res['controller']} on the tuning triangle ({st.reference.t[-1]:.2f} s) ==")
        print(f"{'ω rad/s':>9s} {'max|e| mm':>10s} {'rms mm':>8s} {'sat %':>6s} {'ripple N':>9s} "
              f"{'peak N':>8s}  verdict")
        for r in res["rows"]:
            if "max_error_q_mm" not in r:
                print(f"{r['bandwidth']:9.1f} {'–':>10s} {'':8s} {'':6s} {'':9s} {'':8s}  fails: {r['why']}")
                continue
            print(f"{r['bandwidth']:9.1f} {r['max_error_q_mm']:10.4f} {r['rms_error_q_mm']:8.4f} "
                  f"{100 * r['saturated_fraction']:6.2f} {r['ripple_N']:9.2f} {r['peak_force_N']:8.1f}  "
                  f"{'ok' if r['ok'] else 'rejected: ' + r['why']}")
        b = res["best"]
        if b:
            print(f"chosen: TUNED_BANDWIDTH = {b['bandwidth']:.1f}   # max |e| {b['max_error_q_mm']:.4f} mm")
        else:
            print("no feasible bandwidth on the grid")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
