"""The section "beyond the thesis" of ``prr-dyn reproduce``: the thesis's
controllers on a mechanism it did not build.

§7.2 of the thesis asks for a 6-DOF Stewart experiment. Here the built-in
6-UPS Gough-Stewart platform (``urdf/stewart.urdf``) follows the experiment
file ``stewart-6dof`` (``prr_dyn/experiment_files/stewart-6dof.yaml``: a path
that translates and rotates on every segment, within the design workspace,
under v/a limits) under pid, ct, sync, as and adaptive, each with the
bandwidth the one tuning protocol chose on a different path
(``prr-dyn tune stewart-tuning``; the file's ``controllers`` entries), with
the default plant (the URDF's drives, their damping unmodelled) and
encoders. The table reports as the thesis's do: position error (mm),
orientation error (deg, the angle of the relative rotation), joint errors
(mm).
"""
from __future__ import annotations

import json
from pathlib import Path

from prr_dyn.simulation import experiment, metrics
from prr_dyn.simulation.simulator import SensorConfig

__all__ = ["EXPERIMENT", "CONTROLLERS", "section"]

EXPERIMENT = "stewart-6dof"
CONTROLLERS = ("pid", "ct", "sync", "as", "adaptive")


def _rows(mech):
    rows = [("max_position_error_mm", "max position error (mm)")]
    rows += [(f"max_abs_error_{c}_mm", f"max abs {c} error (mm)")
             for c, u, _ in metrics.task_metric_names(mech) if u == "mm"]
    if "rx" in mech.task_coordinates:
        rows.append(("max_orientation_error_deg", "max orientation error (deg)"))
    rows += [(f"max_abs_error_{c}_deg", f"max abs {c} error (deg)")
             for c, u, _ in metrics.task_metric_names(mech) if u == "deg"]
    rows += [(f"max_abs_error_{c}_{u}", f"max abs {c} error ({u})")
             for c, u, _ in metrics.joint_metric_names(mech)]
    rows += [(f"peak_{what}_{u}", f"peak {what} ({'N·m' if u == 'Nm' else u})")
             for what, u in dict.fromkeys(metrics.drive_metric_names(mech))]
    rows += [("saturated_fraction", "saturated samples (fraction)")]
    return rows


#: Simulations the section runs: the path under each controller, three on the
#: matched plant, three without armature.
N_RUNS = len(CONTROLLERS) + 3 + 3


def section(out: Path, figures, run):
    """(markdown lines, {controller: Run}, verdicts) of the section;
    ``figures(label, runs)`` draws the error figures (the report's),
    ``run(label, controller, setup, **simulate_options)`` runs one simulation
    (the report's: it keeps the progress bar and the quick mode)."""
    st = experiment.setup(EXPERIMENT)
    exp = st.experiment
    runs = {c: run(exp.name, c, st) for c in CONTROLLERS}
    for c, r in runs.items():
        (out / "json" / f"{exp.name}-{c}.json").write_text(json.dumps(r.summary, indent=2))
    md = ["## Beyond the thesis: a 6-DOF Gough-Stewart path", "",
          f"`{exp.name}` ({exp.title}; {st.reference.t[-1]:.3f} s): the built-in 6-UPS platform "
          f"({st.mech.n} actuated legs, {len(st.mech.loops)} spherical loops, nv = {st.mech.model.nv}); "
          "vertices (x, y, z mm; rotation vector rx, ry, rz deg relative to the neutral orientation) "
          "(0, 0, 600, 0, 0, 0) → (30, −20, 630, 4, −3, 6) → (−25, 25, 580, −5, 4, −6) → "
          f"(0, 0, 600, 0, 0, 0), v_max {exp.v_max} m/s, a_max {exp.a_max} m/s², dwell {exp.dwell} s. "
          "Generic Newton IK; bandwidths from `prr-dyn tune stewart-tuning` (ω rad/s: " +
          ", ".join(f"{c} {exp.controllers.get(c, {}).get('bandwidth', 'default')}" for c in CONTROLLERS) +
          "). Default plant (drive damping unmodelled) and encoders.", "",
          "| maximum | " + " | ".join(f"sim `{c}`" for c in CONTROLLERS) + " |",
          "|" + "---|" * (len(CONTROLLERS) + 1)]
    for key, text in _rows(st.mech):
        md.append(f"| {text} | " + " | ".join(f"{runs[c].metrics[key]:.4g}" for c in CONTROLLERS) + " |")
    md.append("")
    for c in ("as", "adaptive"):
        s = runs[c].summary
        md.append(f"- `{c}`: θ̂(0) = (" + ", ".join(f"{k} {v:.3f}" for k, v in s["theta0"].items()) +
                  ") kg → θ̂(end) = (" + ", ".join(f"{v:.3f}" for v in s["theta_hat"].values()) +
                  "), plant (" + ", ".join(f"{v:.3f}" for v in s["theta_true"].values()) + ") kg")
    md += ["", "A-S and adaptive start 20 % low and the path is not persistently exciting: "
           "the encoder noise moves θ̂ along the weakest direction (platform against piston and "
           "housing masses, which gravity sees almost alike), so their feed-forward stays off "
           "by kilograms and their error above ct's, whose model is exact; from the model's "
           "masses on the matched plant they equal ct (below)."]
    md += [""] + [f"![{f.stem}]({f.name})" for f in figures(exp.name, runs)] + [""]
    md_m, v_m = _matched(st, run)
    md_c, v_c = _coupled(st, run)
    md += md_m + md_c
    # below one encoder count the controllers cannot tell two errors apart
    count = SensorConfig().resolution * 1e3
    w = {c: r.metrics["max_joint_error_mm"] for c, r in runs.items()}
    why = {"as": "its mass estimates start 20 % low on a path that does not excite them, so its "
                 "feed-forward stays off where ct's model is exact (the section's note)"}
    verdicts = [(exp.name, f"{c} at least as accurate as ct (to one {count:.2g} mm encoder count)",
                 w[c] <= w["ct"] + count, f"{w[c]:.4f} vs {w['ct']:.4f} mm",
                 f"{w[c]:.4f} mm against ct's {w['ct']:.4f} mm" + (f": {why[c]}" if c in why else ""))
                for c in ("sync", "as")]
    low = min(float(runs[c].controller.history["theta_hat"].min()) for c in ("as", "adaptive"))
    verdicts.append((exp.name, "every mass estimate ≥ 0 at every sample (physically consistent)",
                     low >= 0, f"min {low:.4f} kg"))
    return md, runs, verdicts + v_m + v_c


def _matched(st, run):
    """ct, sync and A-S on the matched plant (the controllers' model: no
    drive damping; exact encoders; A-S from the model's θ) at ct's tuned ω:
    sync and A-S contain ct's feed-forward and must be as accurate."""
    from prr_dyn.simulation.simulator import PlantConfig
    exp, mech = st.experiment, st.mech
    w = exp.controllers.get("ct", {}).get("bandwidth")
    plant = PlantConfig.default(mech, damping=0.0)
    theta = list(exp.parameter_set(mech).nominal) if exp.parameters else None
    e = {}
    for c in ("ct", "sync", "as"):
        opts = {"bandwidth": w} if w else {}
        if c == "as" and theta is not None:
            opts["theta0"] = theta
        r = run(exp.name + " (matched)", c, st, plant=plant, sensors=SensorConfig.exact(),
                controller_options=opts)
        e[c] = r.metrics["max_joint_error_mm"]
    # the zero-order-hold floor: a force held over Δt cannot follow an
    # acceleration switch inside the sample better than ½ max|q̈_d| Δt²
    floor = 0.5 * float(abs(st.reference.ddq).max()) * st.dt ** 2 * 1e3
    md = [f"On the matched plant (the controllers' model: no drive damping), exact encoders, A-S "
          f"from the model's masses, all at ω = {w} rad/s: max joint error ct {e['ct']:.3g} mm, "
          f"sync {e['sync']:.3g} mm, A-S {e['as']:.3g} mm; the zero-order-hold floor "
          f"½ max|q̈_d| Δt² is {floor:.3g} mm (below it no 1 kHz controller can be told apart).", ""]
    return md, [(exp.name + " (matched)", f"{c} at least as accurate as ct (to the ZOH floor)",
                 e[c] <= max(e["ct"], floor), f"{e[c]:.3g} vs {e['ct']:.3g} mm, floor {floor:.3g} mm")
                for c in ("sync", "as")]


def _coupled(st, run):
    """The same path without the drives' armature (plant and model): H is
    strongly coupled, and the synchronized law's gains must follow Ĥ₀
    (docs/controllers.md, "sync": gain matrices)."""
    import numpy as np

    from prr_dyn.simulation.simulator import PlantConfig
    from prr_dyn.thesis.experiments import TUNED_BANDWIDTH
    exp, mech = st.experiment, st.mech
    w = TUNED_BANDWIDTH["sync"]     # the P-R-R's tuned ω, as a user would first try it
    plant = PlantConfig.default(mech, armature=0.0, damping=0.0)
    cases = (("ct", "ct", {}), ("sync", "sync (K_r, K_e ∝ Ĥ₀)", {}),
             ("sync", "sync (K_r, K_e ∝ diag Ĥ₀)", {"gain_inertia": "diagonal"}))
    out = {}
    for c, label, opts in cases:
        opts = dict(opts, bandwidth=w)
        r = run(exp.name + " (no armature)", c, st, plant=plant, model_armature=np.zeros(mech.n),
                controller_options=opts)
        out[label] = r.metrics
    md = ["Without the drives' armature (in the plant and in the controllers' model; no "
          f"damping) the inertia is strongly coupled; all at ω = {w} rad/s (the P-R-R's tuned "
          "synchronized bandwidth):", "",
          "| controller | max joint error (mm) | peak force (N) | saturated samples |", "|---|---|---|---|"]
    md += [f"| {k} | {m['max_joint_error_mm']:.4g} | {m['peak_force_N']:.4g} | "
           f"{m['saturated_fraction']:.3f} |" for k, m in out.items()]
    e = {k: m["max_joint_error_mm"] for k, m in out.items()}
    count = SensorConfig().resolution * 1e3
    ok = e["sync (K_r, K_e ∝ Ĥ₀)"] <= e["ct"] + count
    return md + [""], [(exp.name + " (no armature)",
                        f"sync (gains ∝ Ĥ₀) as accurate as ct (to one {count:.2g} mm count)", ok,
                        f"{e['sync (K_r, K_e ∝ Ĥ₀)']:.4f} vs {e['ct']:.4f} mm; gains ∝ diag Ĥ₀: "
                        f"{e['sync (K_r, K_e ∝ diag Ĥ₀)']:.4f} mm")]
