"""C-S (the discrete design's combination) on the laboratory plant, ch6-step,
with and without the lab plant's declared drive friction fed forward, and
the ablations that name the cause of each specification missed.

    python scripts/cs_lab.py [--variations 4] [--seeds 3] [--json]

(the ch. 6 section of ``prr-dyn reproduce`` runs the same study,
:func:`section`: once the design and the compiled loops exist, measured
1.3 s for the 10 cases × 12 runs).

Each case is one :func:`~prr_dyn.simulation.batch.simulate_batch` of
variations × seeds runs (plant variations ``plant_profile(st, "lab", k)``,
encoder noise seeds). Per run PPA and ST as the design specifies them
(:func:`prr_dyn.control.convex.robustness.judge`: the true platform pose
against the reference; PPA ≤ 0.05 %, ST: error ≤ 5 µm after t_f + 30 ms);
reported as mean ± the 95 % Student-t half-width over the runs
(:func:`prr_dyn.simulation.statistics.mean_ci`), per variation over the
seeds and over all runs, with the number of runs that meet each bound. R
(‖T*‖∞ ≤ 1/M*) is a property of the design, not of a run.

Cases (the fed-forward friction is the lab plant's declared one,
``plants.lab_friction(mech)``, the same in every variation):

* ``lab``: the lab plant, no feed-forward (the thesis's law);
* ``lab+ff``: the lab plant, friction fed forward;
* ablations of ``lab+ff``, one element of the lab plant switched off by
  ``dataclasses.replace`` on its PlantConfig: ``delay=0`` (the one-sample
  computation delay the design does not include), ``drive_lag=0`` (the
  drives' current-loop lag, which it does not include either),
  ``geometry=None`` (the
  calibration errors: the platform pose of the true geometry, not the
  nominal one the controller's kinematics uses), ``pi`` nominal (the ±2 %
  carried mass), exact encoders (``SensorConfig.exact()``, one seed: no
  noise to vary), and ``friction=declared`` (the lab's added friction off:
  the URDF's declared friction in the plant and fed forward);
* the delay, the drive lag and the calibration errors off, with and
  without the feed-forward (what the feed-forward does where nothing else
  misses);
* ``all off``: every element off (the ideal plant with exact encoders, as
  a check).

``friction_feedforward=True`` would feed forward the URDF's declared
friction (for the P-R-R its viscous 8.29 N s/m only), not the lab's: the
lab friction is passed as a DriveFriction.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from prr_dyn.control.convex.design import problem as make_problem
from prr_dyn.control.convex.robustness import judge
from prr_dyn.simulation import plants as P
from prr_dyn.simulation.batch import simulate_batch
from prr_dyn.simulation.simulator import SensorConfig
from prr_dyn.simulation.statistics import mean_ci
from prr_dyn.thesis import experiments

EXPERIMENT = "ch6-step"

#: The loop's timing the design does not include, off: the delay and the drive lag.
TIMING_OFF = {"delay": 0, "drive_lag": 0.0}
#: The case with the timing and the calibration errors off, friction fed forward.
BOTH_OFF = "lab+ff, delay=0, drive_lag=0, geometry=None"


def lab_plants(st, variations, **off):
    """The lab plant of each variation with the fields ``off`` replaced."""
    return [dataclasses.replace(P.plant_profile(st, "lab", k), **off) for k in variations]


def run_case(st, prob, plant_list, seeds, ff, sensors=None, design_options=None) -> dict:
    """PPA (%) and ST (m) of every run (variation-major, then seed) of the cs
    combination on ``plant_list`` × ``seeds``; ``ff``: the DriveFriction fed
    forward or False; ``design_options``: further options of the design
    (e.g. ``{"kappa": 0.5}``, :func:`prr_dyn.control.convex.design.design`)."""
    runs = [(p, s) for p in plant_list for s in seeds]
    opts = {"with_summary": False, "design": "discrete", "friction_feedforward": ff,
            **(design_options or {})}
    if opts.get("kappa", 0):                    # the encoders the design assumes: the default ones
        opts.setdefault("sensors", SensorConfig())
    b = simulate_batch(st, "cs", controller_options=opts, plants=[p for p, _ in runs],
                       seeds=[s for _, s in runs], sensors=sensors, signals=True)
    j = [judge(r.pose, st.reference, prob) for r in b.results]
    return {"PPA": np.array([x["PPA"]["value"] for x in j]),
            "ST": np.array([x["ST"]["value"] for x in j]),
            "stable": np.array([x["stable"] for x in j])}


def summarize(vals: dict, n_var: int, n_seed: int, prob) -> dict:
    """Mean ± CI over all runs and per variation (over the seeds), runs meeting each bound."""
    out = {"runs": int(vals["PPA"].size), "stable": int(vals["stable"].sum())}
    for k, bound in (("PPA", prob.ppa_bound), ("ST", prob.band)):
        v = vals[k]
        ci = mean_ci(v, name=k) if v.size > 1 else None
        per = v.reshape(n_var, n_seed)
        out[k] = {"mean": float(v.mean()), "half_width": ci.half_width if ci else 0.0,
                  "max": float(v.max()), "bound": float(bound), "met_runs": int((v <= bound).sum()),
                  "met": bool(np.all(v <= bound)),
                  "per_variation_mean": per.mean(axis=1).tolist(),
                  "per_variation_half_width": [mean_ci(r).half_width if n_seed > 1 else 0.0
                                               for r in per]}
    return out


def study(st=None, prob=None, variations=range(4), seeds=range(3), design_options=None) -> dict:
    """{case: summary} (module docstring), plus the bounds; ``st``: the
    ch6-step setup (default built), ``prob``: its discrete design's
    :class:`~prr_dyn.control.convex.specs.SpecProblem` (default built);
    ``design_options``: of the design that runs (:func:`run_case`)."""
    st = experiments.setup(EXPERIMENT) if st is None else st
    prob = make_problem(st, discrete=True) if prob is None else prob
    variations, seeds = list(variations), list(seeds)
    lab_fr = P.lab_friction(st.mech, dt=st.dt)
    declared = st.mech.drive_friction
    nominal_pi = st.plant.pi
    cases = {
        "lab": (lab_plants(st, variations), False, None),
        "lab+ff": (lab_plants(st, variations), lab_fr, None),
        "lab+ff, delay=0": (lab_plants(st, variations, delay=0), lab_fr, None),
        "lab+ff, drive_lag=0": (lab_plants(st, variations, drive_lag=0.0), lab_fr, None),
        "lab+ff, geometry=None": (lab_plants(st, variations, geometry=None), lab_fr, None),
        "lab+ff, carried mass nominal": (lab_plants(st, variations, pi=nominal_pi), lab_fr, None),
        "lab+ff, exact encoders": (lab_plants(st, variations), lab_fr, SensorConfig.exact()),
        "lab+ff, friction=declared": (lab_plants(st, variations, friction=declared), declared, None),
        BOTH_OFF: (lab_plants(st, variations, **TIMING_OFF, geometry=None), lab_fr, None),
        "lab, delay=0, drive_lag=0, geometry=None": (
            lab_plants(st, variations, **TIMING_OFF, geometry=None), False, None),
        "all off": (lab_plants(st, variations, **TIMING_OFF, geometry=None, pi=nominal_pi,
                               friction=declared), declared, SensorConfig.exact()),
    }
    out = {"experiment": EXPERIMENT, "variations": variations, "seeds": seeds,
           "bounds": {"PPA_percent": prob.ppa_bound, "ST_m": prob.band,
                      "ST_after_s": prob.t_f + prob.settle_after},
           "cases": {}}
    for name, (plist, ff, sensors) in cases.items():
        seeds_c = seeds if sensors is None else seeds[:1]     # exact encoders: no noise to vary
        vals = run_case(st, prob, plist, seeds_c, ff, sensors, design_options)
        out["cases"][name] = summarize(vals, len(variations), len(seeds_c), prob)
    return out


#: The single ablations of ``lab+ff`` (one element of the lab plant off).
ABLATIONS = ("delay=0", "drive_lag=0", "geometry=None", "carried mass nominal", "exact encoders",
             "friction=declared")


def reasons(rep: dict) -> dict:
    """{spec: text} for each specification ``lab+ff`` misses: the single
    ablations that lower its mean by more than a quarter, and the value and
    runs meeting it with the delay, the drive lag and the calibration errors off."""
    cases, out = rep["cases"], {}
    base = cases["lab+ff"]
    for k, unit, scale in (("PPA", "%", 1.0), ("ST", "µm", 1e6)):
        if base[k]["met"]:
            continue
        m0 = base[k]["mean"]
        hits = sorted((cases[f"lab+ff, {a}"][k]["mean"], a) for a in ABLATIONS
                       if cases[f"lab+ff, {a}"][k]["mean"] < 0.75 * m0)
        both = cases[BOTH_OFF]
        out[k] = (f"mean {m0 * scale:.4g} {unit}; "
                  + (", ".join(f"{a} → {v * scale:.4g} {unit}" for v, a in hits) or "no single element")
                  + f"; delay=0, drive_lag=0 and geometry=None → {both[k]['mean'] * scale:.4g} {unit} "
                    f"({both[k]['met_runs']}/{both['runs']} runs met)")
    return out


def markdown(rep: dict) -> str:
    b = rep["bounds"]
    lines = [f"C-S combination (discrete design) on the lab plant, {rep['experiment']}, variations "
             f"{rep['variations']} × seeds {rep['seeds']}; bounds PPA ≤ {b['PPA_percent']:g} %, "
             f"ST ≤ {b['ST_m'] * 1e6:g} µm after t = {b['ST_after_s']:g} s; mean ± 95 % CI (max), "
             "runs meeting the bound", "",
             "| case | PPA (%) | PPA met | ST (µm) | ST met | in the ST band over the last 50 ms |",
             "|---|---|---|---|---|---|"]
    for name, c in rep["cases"].items():
        p, s = c["PPA"], c["ST"]
        lines.append(f"| {name} | {p['mean']:.4f} ± {p['half_width']:.4f} ({p['max']:.4f}) | "
                     f"{p['met_runs']}/{c['runs']} | {s['mean'] * 1e6:.2f} ± {s['half_width'] * 1e6:.2f} "
                     f"({s['max'] * 1e6:.2f}) | {s['met_runs']}/{c['runs']} | {c['stable']}/{c['runs']} |")
    lines += ["", "Per plant variation (mean ± 95 % CI over the seeds):", "",
              "| variation | PPA lab (%) | PPA lab+ff (%) | ST lab (µm) | ST lab+ff (µm) |", "|---|---|---|---|---|"]
    a, f = rep["cases"]["lab"], rep["cases"]["lab+ff"]

    def pv(c, k, i, scale):
        return f"{c[k]['per_variation_mean'][i] * scale:.4g} ± {c[k]['per_variation_half_width'][i] * scale:.2g}"
    for i, k in enumerate(rep["variations"]):
        lines.append(f"| {k} | {pv(a, 'PPA', i, 1)} | {pv(f, 'PPA', i, 1)} | {pv(a, 'ST', i, 1e6)} | "
                     f"{pv(f, 'ST', i, 1e6)} |")
    why = reasons(rep)
    lines += [""] + [f"- {k} missed with the feed-forward: {v}." for k, v in why.items()]
    return "\n".join(lines)


def section(run) -> list:
    """Markdown lines of the "laboratory plant" table of the ch. 6 report for
    the ``cs`` run on ch6-step (its setup and its design's problem: the
    design is reused, each case is one compiled batch)."""
    rep = study(run.setup, run.controller.design.problem)
    return ["### The combination on the laboratory plant (docs/plant.md)", "",
            "The lab plant (friction with Coulomb and Stribeck terms, ±2 % carried mass, one "
            f"sample of computation delay, a {1e3 * P.LAB_DRIVE_LAG:.2f} ms drive lag, calibration errors), "
            "with and without the lab's "
            "declared drive friction fed forward (`friction_feedforward`), and the elements of "
            "the lab plant switched off one at a time (`python scripts/cs_lab.py`). PPA and ST "
            "are those of the true platform pose: a calibration error offsets the platform at "
            "perfect joint tracking, which no controller of the encoders removes; the design "
            "includes neither the delay nor the drive lag. R is the design's (not judged on a run).", "",
            markdown(rep), ""]
