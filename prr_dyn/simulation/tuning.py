"""``prr-dyn tune EXPERIMENT [--controllers NAME ...] [--plant ideal|lab]
[--plant-variation K] [--quick] [--json]``: the one tuning protocol, on any
mechanism and plant.

Every controller is tuned the same way, so that comparisons are fair:

1. **Path**: the experiment's own (a preset or an experiment file). For the
   thesis's comparisons the P-R-R is tuned on ``prr-tuning``, a triangle
   that spans the presets' workspace and speeds without being one of them
   (:mod:`prr_dyn.thesis.experiments`).
2. **Same plant, drives and sensors** as ``prr-dyn run``: the plant
   profile ``--plant`` (default ``ideal``: the URDF's armature, damping and
   force limits, the experiment's payload; ``lab``: its variation
   ``--plant-variation``, :mod:`prr_dyn.simulation.plants`) and the default
   :class:`~prr_dyn.simulation.simulator.SensorConfig` (encoder counts,
   0.5-count noise, seed 0); the controller's model with armature, without
   friction or payload. A controller is tuned on the plant it will run on:
   the P-R-R's ω on the ideal plant are :data:`prr_dyn.thesis.experiments.TUNED_BANDWIDTH`,
   on the ``lab`` plant :data:`prr_dyn.thesis.experiments.LAB_TUNED`.
3. **One parameter per controller**, the closed-loop bandwidth ω (rad/s;
   each controller's docstring says where it puts its poles). Grid:
   :data:`GRID`, 24 values geometric from 20 to 600 rad/s (``--quick``: 8).
4. **Criterion**: minimize the largest joint error max_i max_t |e_i| over
   the run (mm for prismatic joints, deg for revolute ones; on a mechanism
   with both, over the joints of the first actuated joint's kind), subject to
   (a) the run completes (no closure failure: the motion stayed in the
   workspace),
   (b) saturated samples ≤ :data:`MAX_SATURATED` (2 %: the drives may clip
   at the trapezoid's acceleration steps, not persistently),
   (c) force ripple at rest ≤ :data:`RIPPLE_FRACTION` (1 %) of the drive's
   force limit (N or N·m), at every drive: the standard deviation of τ over the last
   :data:`RIPPLE_WINDOW_S` (0.25 s) of the run, which ends at rest (the
   sensors' noise fed back through the gains, which heats motors and
   excites the structure on a real machine). A path whose final rest is
   shorter than 0.25 s is measured over its whole final rest
   (:func:`ripple_window`); one whose final rest is shorter than
   :data:`MIN_RIPPLE_WINDOW_S` is refused, naming the dwell it needs.

:func:`tune` returns every grid point and the chosen one; the command
prints the ``controllers:`` entry of an experiment file (:func:`yaml_lines`).
The P-R-R's tuned ω are written into its presets by hand
(:data:`prr_dyn.thesis.experiments.TUNED_BANDWIDTH`, for the ``lab`` plant
:data:`~prr_dyn.thesis.experiments.LAB_TUNED`). A controller given no gains
at all uses the gain rule (:mod:`prr_dyn.control.gain_rule`), which keeps
within (b) and (c) by construction.
"""
from __future__ import annotations

import json

import numpy as np

from prr_dyn.control.gain_rule import RIPPLE_FRACTION  # the protocol's ripple bound, shared with the rule
from prr_dyn.errors import InputValueError, PrrDynError

__all__ = ["GRID", "QUICK_GRID", "MAX_SATURATED", "RIPPLE_FRACTION", "RIPPLE_WINDOW_S",
           "MIN_RIPPLE_WINDOW_S", "final_rest", "ripple_window", "evaluate", "yaml_lines", "tune",
           "format_result", "add_subparser"]

GRID = np.geomspace(20.0, 600.0, 24)
QUICK_GRID = np.geomspace(20.0, 600.0, 8)
MAX_SATURATED = 0.02
RIPPLE_WINDOW_S = 0.25
#: Shortest ripple window (s): 50 samples at 1 kHz estimate a standard
#: deviation to about 10 % (relative standard error 1/√(2N)).
MIN_RIPPLE_WINDOW_S = 0.05


def final_rest(reference) -> int:
    """Samples of the rest that ends ``reference``
    (:class:`~prr_dyn.reference.trajectory.Reference`): those after the last
    one where a desired joint velocity or acceleration is nonzero."""
    moving = np.flatnonzero(np.any(reference.dq != 0.0, axis=1) | np.any(reference.ddq != 0.0, axis=1))
    return len(reference.t) - 1 - (int(moving[-1]) if moving.size else -1)


def ripple_window(st) -> int:
    """Samples over which the force ripple at rest is measured on the setup
    ``st``: the last :data:`RIPPLE_WINDOW_S` of the run, or the whole final
    rest when that is shorter (the run's last sample is left out: its force
    is not applied).

    Raises
    ------
    InputValueError
        The final rest is shorter than :data:`MIN_RIPPLE_WINDOW_S`; the
        message names the dwell (s) the path needs.
    """
    rest = final_rest(st.reference) - 1
    window = min(int(round(RIPPLE_WINDOW_S / st.dt)), rest)
    need = int(np.ceil(MIN_RIPPLE_WINDOW_S / st.dt))
    if window < need:
        raise InputValueError(
            f"{st.experiment.name}: the path ends with a rest of {max(rest, 0) * st.dt:.3f} s, too short "
            f"to measure the force ripple at rest (tuning needs at least {MIN_RIPPLE_WINDOW_S} s, "
            f"ideally {RIPPLE_WINDOW_S} s): give the experiment a dwell (or a duration past the last "
            f"arrival) of at least {(need + 1) * st.dt:.3f} s")
    return window


def evaluate(st, controller: str, bandwidth: float, options=None) -> dict:
    """One grid point: run ``controller`` at ``bandwidth`` on the setup ``st``
    (:class:`~prr_dyn.simulation.experiment.Setup`); the criterion's numbers,
    named with their units as the metrics are (:mod:`prr_dyn.simulation.metrics`):
    ``max_error_q_<unit>`` and ``rms_error_q_<unit>`` (the largest over the
    joints of that unit: mm prismatic, deg revolute), ``ripple_<unit>`` and
    the peak ``peak_force_N`` / ``peak_torque_Nm`` (N prismatic drives, Nm
    revolute), ``criterion``: the name of the error the choice minimises."""
    from prr_dyn.simulation.metrics import drive_metric_names, joint_metric_names
    from prr_dyn.simulation.runner import simulate
    opts = dict(options or {}, bandwidth=float(bandwidth))
    try:
        run = simulate(st.experiment, controller, setup=st, controller_options=opts)
    except PrrDynError as exc:
        return {"bandwidth": float(bandwidth), "ok": False, "why": str(exc)[:80]}
    m = run.metrics
    window = ripple_window(st)
    std = np.std(run.result.tau[-window - 1:-1], axis=0)
    lim = np.broadcast_to(np.asarray(st.plant.force_limit, float), std.shape)
    criterion = "max_error_q_" + joint_metric_names(st.mech)[0][1]
    row = {"bandwidth": float(bandwidth), "criterion": criterion}
    for unit in dict.fromkeys(u for _, u, _ in joint_metric_names(st.mech)):
        row[f"max_error_q_{unit}"] = m[f"max_joint_error_{unit}"]
        row[f"rms_error_q_{unit}"] = max(m[f"rms_error_q_{unit}"])
    drives = drive_metric_names(st.mech)
    for what, unit in dict.fromkeys(drives):
        row[f"ripple_{unit}"] = float(max(x for x, d in zip(std, drives, strict=True) if d == (what, unit)))
        row[f"peak_{what}_{unit}"] = m[f"peak_{what}_{unit}"]
    sat = m["saturated_fraction"]
    bad = [w for w, b in (("saturation", sat > MAX_SATURATED),
                          ("ripple", bool(np.any(std > RIPPLE_FRACTION * lim))),
                          ("error not finite", not np.isfinite(row[criterion]))) if b]
    row.update(ok=not bad, why=",".join(bad), saturated_fraction=sat)
    return row


def tune(controller: str, st, grid=GRID, options=None, bar=None) -> dict:
    """The protocol (module docstring) for one controller on the setup ``st``:
    {"controller", "rows": [evaluate(...) per ω], "best": the chosen row or None}.
    ``bar`` (a :func:`prr_dyn.progress.bar`) advances once per grid point."""
    grid = np.asarray(grid, float)
    if grid.ndim != 1 or grid.size == 0 or not np.all(np.isfinite(grid)) or np.any(grid <= 0):
        raise InputValueError(f"the bandwidth grid must be positive numbers (rad/s), got {grid}")
    ripple_window(st)                      # a path too short to judge is refused before any run
    rows = []
    for w in grid:
        rows.append(evaluate(st, controller, w, options))
        if bar is not None:
            bar.update(1)
    feasible = [r for r in rows if r["ok"]]
    best = min(feasible, key=lambda r: r[r["criterion"]]) if feasible else None
    return {"controller": controller, "rows": rows, "best": best}


def format_result(res, st) -> str:
    """The grid of one :func:`tune` result as a text table, every column
    with its unit (the row names of :func:`evaluate`)."""
    from prr_dyn.simulation.metrics import drive_metric_names, joint_metric_names
    units = list(dict.fromkeys(u for _, u, _ in joint_metric_names(st.mech)))
    drives = list(dict.fromkeys(drive_metric_names(st.mech)))
    cols = [(f"max_error_q_{u}", f"max|e| {u}", ".4f") for u in units]
    cols += [(f"rms_error_q_{u}", f"rms {u}", ".4f") for u in units]
    cols += [("saturated_fraction", "sat %", ".2f")]
    cols += [(f"ripple_{u}", f"ripple {u}", ".2f") for _, u in drives]
    cols += [(f"peak_{w}_{u}", f"peak {u}", ".1f") for w, u in drives]
    width = [max(9, len(h)) for _, h, _ in cols]
    out = [f"== {res['controller']} on {st.experiment.name} ({st.reference.t[-1]:.2f} s) ==",
           f"{'ω rad/s':>9s} " + " ".join(f"{h:>{n}s}" for (_, h, _), n in zip(cols, width, strict=True))
           + "  verdict"]
    for r in res["rows"]:
        if "criterion" not in r:
            out.append(f"{r['bandwidth']:9.1f} " + " ".join(f"{'–':>{n}s}" for n in width)
                       + f"  fails: {r['why']}")
            continue
        vals = [100 * r[k] if k == "saturated_fraction" else r[k] for k, _, _ in cols]
        out.append(f"{r['bandwidth']:9.1f} " + " ".join(f"{v:>{n}{f}}" for v, (_, _, f), n
                                                         in zip(vals, cols, width, strict=True))
                   + f"  {'ok' if r['ok'] else 'rejected: ' + r['why']}")
    b = res["best"]
    if b:
        out.append(f"chosen: bandwidth = {b['bandwidth']:.1f} rad/s   # max |e| "
                   f"{b[b['criterion']]:.4f} {b['criterion'].rsplit('_', 1)[1]}")
    else:
        lim = np.broadcast_to(np.asarray(st.plant.force_limit, float), (st.mech.n,))
        bounds = ", ".join(sorted({f"{RIPPLE_FRACTION * x:g} {u}" for x, (_, u) in
                                   zip(lim, drive_metric_names(st.mech), strict=True)}))
        out.append(f"no feasible bandwidth on the grid: every point failed its run or was rejected "
                   f"(saturated samples > {100 * MAX_SATURATED:g} %, or force ripple at rest over the last "
                   f"{ripple_window(st) * st.dt:.3f} s > {100 * RIPPLE_FRACTION:g} % of the drive's force "
                   f"limit: {bounds})")
    return "\n".join(out)


def yaml_lines(results) -> str:
    """The ``controllers:`` entry of an experiment file
    (:mod:`prr_dyn.simulation.experiment_file`) holding the bandwidths (rad/s)
    that :func:`tune` chose; controllers without a feasible one are left
    out, with a comment."""
    out = ["controllers:"]
    for r in results:
        b = r["best"]
        out.append(f"  {r['controller']}: {{bandwidth: {b['bandwidth']:.1f}}}" if b else
                   f"  # {r['controller']}: no feasible bandwidth on the grid")
    return "\n".join(out)


def _cli(args) -> int:
    from prr_dyn.control import registry
    from prr_dyn.simulation import experiment, plants
    exp = experiment.resolve(args.experiment)
    for c in args.controllers:
        registry.factory(c)
    st = experiment.setup(exp)
    st.plant = plants.plant_profile(st, args.plant, args.plant_variation)
    from prr_dyn.progress import bar as progress_bar
    grid = QUICK_GRID if args.quick else GRID
    with progress_bar(len(grid) * len(args.controllers), "tuning", enabled=True,
                      unit="run") as bar:
        results = [tune(c, st, grid, bar=bar) for c in args.controllers]
    if args.json:
        print(json.dumps(results, indent=2))
    else:
        print("\n\n".join(format_result(r, st) for r in results))
        print(f"\n# paste into the experiment file (bandwidths in rad/s, tuned on {exp.name}, "
              f"plant {args.plant}):")
        print(yaml_lines(results))
    return 0


def add_subparser(sub) -> None:
    """Register ``prr-dyn tune``."""
    p = sub.add_parser("tune", help="the one tuning protocol (bandwidth grid) on an experiment")
    p.add_argument("experiment", help="preset or experiment file (the tuning path)")
    p.add_argument("--controllers", nargs="+", default=["pid", "ct"],
                   help="registered controllers (default: pid ct)")
    p.add_argument("--plant", default="ideal",
                   help="plant profile to tune on (default ideal; docs/plant.md)")
    p.add_argument("--plant-variation", type=int, default=0, metavar="K",
                   help="variation number of the plant profile (default 0)")
    p.add_argument("--quick", action="store_true", help="8-point grid instead of 24")
    p.add_argument("--json", action="store_true", help="print every grid point as JSON")
    p.set_defaults(func=_cli)
