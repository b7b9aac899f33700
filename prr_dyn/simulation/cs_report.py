"""The run report of the convex synchronized (C-S) controller, ch. 6.4:
Table 6.1 / (6.93) in simulation, and the runs over the parameter box.

It lives above the control layer because it simulates: besides the main
run, one run per sample controller and per design (:func:`spec_report`,
through :func:`prr_dyn.simulation.runner.simulate`) and one run per plant
of the parameter box and the payload (:func:`box_runs`, through
:func:`prr_dyn.simulation.batch.simulate_batch`). The runner adds
:func:`run_summary` (``specs``) to the summary of every ``cs`` run and
:func:`run_markdown` to its table.

Per loop: each specification's ``value``, ``bound`` and ``met`` on the
design's linear loop (``linear``), in the nonlinear run (``nonlinear``:
PPA and ST from the true task pose's positional rows; R the loop's ‖T*‖∞
against 1/M* measured along the run, null when plant and model inertias
agree) and on the 1 kHz linear loop of the run's controller
(``sampled_data``). ``inputs`` says what the design read of the mechanism
and how its bounds were set (:class:`~prr_dyn.control.convex.inputs.CSDesignInputs`).
SI units (m, s; PPA in %).
"""
from __future__ import annotations

import numpy as np

from prr_dyn.control.convex import design as design_mod
from prr_dyn.control.convex import specs
from prr_dyn.control.convex.noise import EncoderNoise
from prr_dyn.control.convex.robustness import judge
from prr_dyn.errors import InputValueError, PrrDynError
from prr_dyn.simulation.batch import simulate_batch
from prr_dyn.simulation.config import PlantConfig, SensorConfig

__all__ = ["run_summary", "run_markdown", "spec_report", "specs_markdown", "box_runs",
           "THESIS_TABLE_6_1", "M_STAR_ROUNDOFF"]


def run_summary(run) -> dict:
    """``{"specs": ...}`` of a ``cs`` run (module docstring): the
    :func:`spec_report` of its design and of the other design, and, for the
    combination, :func:`box_runs`; {} if the controller was made with
    ``with_summary=False``. Built once per run (kept on the controller)."""
    ctrl = run.controller
    if not ctrl.with_summary:
        return {}
    if ctrl._summary is None:
        rep = spec_report(ctrl.design, run)
        other = "continuous" if ctrl.design_kind == "discrete" else "discrete"
        rep["other_design"] = spec_report(ctrl.other_design(), run, design_option=other,
                                          include_main=False)
        if ctrl.sample is None:
            rep["robustness"] = box_runs(run.setup, ctrl.design_kind, problem=ctrl.design.problem,
                                         design_options=ctrl.design_options)
        ctrl._summary = {"specs": rep}
    return ctrl._summary


def run_markdown(run) -> str:
    """Table 6.1 and (6.93) in simulation: each sample's and the
    combination's specification values, linear loop and nonlinear run
    (beside the thesis's printed values on the thesis's P-R-R inputs)."""
    summary = run_summary(run)
    if not summary:
        return ""
    sp = summary["specs"]
    return specs_markdown(sp) + "\n\n" + specs_markdown(sp["other_design"])


def box_runs(setup, design: str = "discrete", sample: str | None = None, box=None,
             problem=None, seeds=None, sensors=None, design_options=None) -> dict:
    """{plant name: {"stable", "PPA", "ST"}} of the cs loop (combination, or
    ``sample``) of ``design`` on every plant of
    :func:`~prr_dyn.control.convex.mismatch.box_plants` over the design's
    parameter box (``box`` to replace it) and with its payload; PPA, ST as
    {value, bound, met} (:func:`~prr_dyn.control.convex.robustness.judge`).
    At each plant the controller model keeps the URDF masses and takes the
    plant's drive inertia; the runs go through the compiled batch, one call
    per drive inertia. ``problem``: the design's
    :class:`~prr_dyn.control.convex.specs.SpecProblem` (t_f, bounds;
    default built from ``setup``). ``seeds`` (a list of encoder seeds):
    {plant name: [one entry per seed]} instead; ``sensors``: the runs'
    SensorConfig (default the simulator's, also the encoders of a design
    with ``kappa``); ``design_options``: further options of the design
    (e.g. ``{"kappa": 0.5}``)."""
    mech, ref = setup.mech, setup.reference
    opts = {**(design_options or {}), "with_summary": False, "design": design}
    if opts.get("kappa", 0):                # the encoders the design assumes: the default ones
        opts.setdefault("sensors", SensorConfig())
    if sample is not None:
        opts["sample"] = sample
    keys = ("inputs", "design_inputs", "ppa_bound", "band", "settle_after", "r_bound")
    inp = design_mod.resolve_inputs(setup, box=box, **{k: opts[k] for k in keys if k in opts})
    params = specs.box_plants(mech, inp.box, payload_pi=inp.payload_pi)
    plants = {k: PlantConfig.default(mech, pi=p.pi, armature=p.armature) for k, p in params.items()}
    groups: dict = {}
    for name, plant in plants.items():
        groups.setdefault(tuple(plant.armature), []).append(name)
    if problem is None:
        problem = design_mod.problem(setup, discrete=design == "discrete", inputs=inp)
    seed_list = [None] if seeds is None else list(seeds)
    out: dict = {}
    for names in groups.values():
        runs = [(k, s) for k in names for s in seed_list]
        try:
            batch = simulate_batch(setup, "cs", controller_options=opts, sensors=sensors,
                                   plants=[plants[k] for k, _ in runs], signals=True,
                                   seeds=None if seeds is None else [s for _, s in runs])
        except PrrDynError as exc:
            bad = {"stable": False, "error": str(exc)}
            out.update({k: bad if seeds is None else [bad] * len(seed_list) for k in names})
            continue
        for (name, _), res in zip(runs, batch.results, strict=True):
            entry = judge(res.pose, ref, problem)
            if seeds is None:
                out[name] = entry
            else:
                out.setdefault(name, []).append(entry)
    return {k: out[k] for k in plants}


#: M* below this is floating-point round-off of H_p⁻¹Ĥ − I (no mismatch).
M_STAR_ROUNDOFF = 1e-9


def _nonlinear_values(design, run) -> dict:
    prob = design.problem
    ref, res = run.setup.reference, run.result
    rows = list(prob.rows)
    err = np.linalg.norm(res.pose[:, rows] - ref.x[:, rows], axis=1)
    after = ref.t >= prob.t_f + prob.settle_after - 1e-12
    L, U, M = specs.run_mismatch(run.setup.mech, res.q_full[::10], run.setup.plant)
    return {"PPA": 100.0 * float(err.max()) / prob.translation,
            "ST": float(err[after].max()) if after.any() else 0.0,
            "settling_time_s": specs.settling_time(ref.t, err, prob.band, prob.t_f),
            # M* of a run whose plant is the model is round-off (~1e-16): no
            # mismatch, so no robustness bound to check (reported as null)
            "R_bound": (1.0 / M) if M > M_STAR_ROUNDOFF else None, "M_star_run": M}


def _entry(value, bound):
    met = None if bound is None else bool(value <= bound)      # None: nothing to check
    return {"value": float(value), "bound": None if bound is None or not np.isfinite(bound) else float(bound),
            "met": met}


def spec_report(design, run, design_option: str | None = None, include_main: bool = True) -> dict:
    """Linear and nonlinear specification values of the combination and the
    samples of ``design``; ``run`` is the main run (reused if it ran this
    design, ``include_main``), the other loops are simulated on its setup."""
    from prr_dyn.simulation import runner  # same layer; runner reports through this module
    encoder = EncoderNoise.of(SensorConfig())          # the sensors of the runs below
    b = design.problem.bounds
    runs = {}
    ctrl = run.controller
    if include_main:
        runs["combination" if ctrl.sample is None else ctrl.sample] = run
    kind = design_option or ctrl.design_kind
    for name in ["combination"] + [s.name for s in design.samples]:
        if name in runs or (name == "combination" and design.combination is None):
            continue
        opts = {**ctrl.design_options, "with_summary": False, "design": kind,
                "friction_feedforward": ctrl.friction if ctrl.friction is not None else False}
        if name != "combination":
            opts["sample"] = name
        runs[name] = runner.simulate(run.setup.experiment.name, "cs", setup=run.setup,
                                     controller_options=opts)
    coords = [run.setup.mech.task_coordinates[i] for i in design.problem.rows]
    err = f"|task position error ({' '.join(coords)})|"
    out = {"design": design.name,
           "samples": {s.name: {"omega_rad_s": float(np.sqrt(s.kp[0])),
                                "zeta": float(s.kd[0] / (2 * np.sqrt(s.kp[0])))} for s in design.samples},
           "bounds": {k: float(b[k]) for k in specs.SPEC_NAMES},
           "units": specs.SPEC_UNITS,
           "definition": {"PPA": f"100 max_t {err} / translation of the design step (%)",
                          "ST": f"max {err} (m) for t >= t_f + {design.problem.settle_after} s "
                                f"(t_f = {design.problem.t_f} s end of motion), bound = band",
                          "R": "||T*||_inf (ratio) <= 1/M*, (6.84)-(6.85)",
                          "linear": ("the 1 kHz linear loop (ZOH, held feed-forward, estimator; PPA and "
                                     "ST worst over the nominal plant, the parameter-box vertices and "
                                     "the payload)"
                                     if design.discrete else "the continuous linear loop")},
           "M_star": design.problem.mismatch.M_star if design.problem.mismatch else None,
           "inputs": design.inputs.describe() if design.inputs is not None else None,
           "lambda": design.lp.lam.tolist() if design.lp.feasible else None,
           "combination": ("the LP's lambda: every specification guaranteed on the linear loop"
                           if design.lp.feasible else
                           "the LP's maximin-slack lambda (LP infeasible: not every specification is "
                           "met; the values say which)" if design.compromise else None),
           "lambda_run": (design.lp.lam if design.lp.feasible else design.lp.best).tolist()
           if design.combination is not None else None,
           "lp": design.lp.message(), "diagnostic_6_7": design.lp.diagnostic_67,
           "loops": {}}
    for name, r in runs.items():
        lin = design.values[name]
        nl = _nonlinear_values(design, r)
        sd = specs.sampled_data_values(design.problem, r.controller.Kd, r.controller.velocity.alpha,
                                       encoder)
        if r.controller.design is not design:
            raise InputValueError("spec_report: a run of another design")
        out["loops"][name] = {
            "linear": {k: _entry(lin[k], b[k]) for k in specs.SPEC_NAMES}
            | {"settling_time_s": lin["settling_time_s"], "R_dB": lin["R_dB"]},
            "nonlinear": {"PPA": _entry(nl["PPA"], b["PPA"]), "ST": _entry(nl["ST"], b["ST"]),
                          "R": _entry(lin["R"], nl["R_bound"]),
                          "settling_time_s": nl["settling_time_s"], "M_star_run": nl["M_star_run"]},
            "sampled_data": {"PPA": _entry(sd["PPA"], b["PPA"]), "ST": _entry(sd["ST"], b["ST"]),
                             "settling_time_s": sd["settling_time_s"],
                             "encoder_sd_m": sd["encoder_sd_m"]},
        }
    return out


#: Table 6.1 and (6.93) as printed: PPA (×100 %), ST (s), R (dB); bounds (6.90).
THESIS_TABLE_6_1 = {"H1": (1.13, 0.193, 0.604), "H2": (1.52, 0.014, 2.010), "H3": (3.28, 0.204, 0.424),
                    "combination": (1.08, 0.016, 0.637), "bound": (1.8, 0.14, 1.0)}


def specs_markdown(report: dict) -> str:
    """Markdown table of a :func:`spec_report`: one row per loop."""
    units = report["units"]
    head = ["loop"] + [f"{k} linear ({units[k]})" for k in specs.SPEC_NAMES] + \
        [f"{k} nonlinear ({units[k]})" for k in ("PPA", "ST")] + \
        [f"{k} sampled-data linear ({units[k]})" for k in ("PPA", "ST")] + \
        ["met (linear)", "met (nonlinear)"] + \
        ["thesis PPA (%)", "thesis ST (s)", "thesis R (dB)"]
    thesis_cols = (report.get("inputs") or {}).get("source", "").startswith("thesis")
    if not thesis_cols:
        head = head[:-3]
    lines = [f"## Table 6.1 / (6.93) in simulation ({report.get('design', '')} design)", "",
             f"λ = {report['lambda']}; M* = {report['M_star']}; LP: {report['lp']}; linear: "
             f"{report['definition'].get('linear', '')}", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def cell(entry):
        return f"{entry['value']:.4g}" + ("" if entry["met"] else " ✗")
    for name, loop in report["loops"].items():
        lin, nl = loop["linear"], loop["nonlinear"]
        thesis = THESIS_TABLE_6_1.get(name, ("–", "–", "–"))
        lines.append("| " + " | ".join(
            [name] + [cell(lin[k]) for k in specs.SPEC_NAMES] + [cell(nl["PPA"]), cell(nl["ST"])]
            + [cell(loop["sampled_data"][k]) for k in ("PPA", "ST")]
            + [str(all(lin[k]["met"] for k in specs.SPEC_NAMES)),
               str(nl["PPA"]["met"] and nl["ST"]["met"] and nl["R"]["met"] is not False)]
            + ([str(x) for x in thesis] if thesis_cols else [])) + " |")
    b = report["bounds"]
    lines.append("| bound | " + " | ".join(f"{b[k]:.4g}" for k in specs.SPEC_NAMES) + " | "
                 + f"{b['PPA']:.4g} | {b['ST']:.4g} | {b['PPA']:.4g} | {b['ST']:.4g} | | |"
                 + (" " + " | ".join(str(x) for x in THESIS_TABLE_6_1["bound"]) + " |" if thesis_cols else ""))
    lines += ["", "Definitions: " + "; ".join(f"{k}: {v}" for k, v in report["definition"].items()) + ".",
              "Sampled-data linear: the linearized plant under the run's own 1 kHz loop "
              "(held q̈^d_k, velocity estimator, the run's discrete controller; "
              "specs.sampled_data_values): the discrete design's own loop, a diagnostic for "
              "the continuous one.",
              ("The thesis's values were measured with its own specification definitions and "
               "laboratory gains (not SI); " if thesis_cols else "")
              + "✗ marks a specification not met."]
    inp = report.get("inputs") or {}
    if inp.get("scaling"):
        lines.append("Bounds: " + "; ".join(f"{k} {inp['scaling'][k]}" for k in
                                            ("PPA", "ST_band", "ST_time", "R") if k in inp["scaling"])
                     + f" (design inputs: {inp.get('source')}).")
    return "\n".join(lines)


