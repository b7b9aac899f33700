"""The ch. 6 section of the reproduction report (:mod:`.reproduce`): both
C-S designs on ``ch6-step`` (the design on the 1 kHz loop that runs and the
continuous diagnostic), each on its linear loop and on the nonlinear 1 kHz
run, the combination's runs over the parameter box and the payload, on the
laboratory plant with and without the declared friction fed forward
(:mod:`.ch6_lab`), and the ch. 6 claim's rows of the claims table.

The claim (ch. 6.4, Table 6.1, (6.93)): no sample controller meets PPA, ST
and R, their LP combination does. On the run, PPA and ST are measured on the
nominal plant, a sample's ST also over the plants of the box (the discrete
design's ST specification is robust over them), and R is the loop's
‖T*‖∞ ≤ 1/M*: on the nominal plant (the model) M* is round-off, so R is
judged on the design.
"""
from __future__ import annotations

from prr_dyn.control.convex import search, specs
from prr_dyn.thesis import ch6_lab

#: How the sample controllers were chosen (the claims table says it).
SAMPLE_RULE = ("samples chosen by a search (control/convex/search.py): synchronized PDs on an "
               "(ω, ζ) grid, each meeting at least one specification and not all, the triple "
               f"whose LP has the largest smallest slack with every λᵢ ≥ {search.LAMBDA_MIN:g}, "
               "so that each sample misses one specification")


def _all_met(entries) -> bool:
    return all(e["met"] is not False for e in entries)


def _worst(runs: dict) -> dict:
    """{"PPA", "ST"}: the worst run value over the plants of a box run
    (inf if a run is unstable)."""
    return {k: max((r[k]["value"] if r["stable"] else float("inf")) for r in runs.values())
            for k in ("PPA", "ST")}


def _table(sp: dict, title: str, box: dict | None = None) -> list:
    """Markdown table of one design; ``box``: {loop: worst PPA, ST over the
    box runs}, columns (the discrete design's PPA and ST are robust over it)."""
    extra = "" if box is None else " PPA run, worst over the box (%) | ST run, worst over the box (m) |"
    lines = [f"### {title}", "",
             "Samples (ω rad/s, ζ): " + ", ".join(f"{k} ({v['omega_rad_s']:g}, {v['zeta']:g})"
                                                   for k, v in sp["samples"].items())
             + f"; LP λ = {sp.get('lambda')}; linear loop: {sp['definition']['linear']}.", "",
             "| loop | PPA lin. (%) | ST lin. (m) | R lin. | all met (lin.) | PPA run (%) | "
             f"ST run (m) |{extra} met (run) |",
             "|---|---|---|---|---|---|---|" + ("---|---|" if box else "") + "---|"]
    run_ok = _run_verdicts(sp, box)
    for loop, d in sp["loops"].items():
        lin, nl = d["linear"], d["nonlinear"]
        cell = "" if box is None else f" {box[loop]['PPA']:.4g} | {box[loop]['ST']:.3g} |"
        lines.append(f"| {loop} | {lin['PPA']['value']:.4g} | {lin['ST']['value']:.3g} | "
                     f"{lin['R']['value']:.4g} (≤ {sp['bounds']['R']:.4g}) | "
                     f"{_all_met(lin[k] for k in specs.SPEC_NAMES)} | {nl['PPA']['value']:.4g} | "
                     f"{nl['ST']['value']:.3g} |{cell} {run_ok[loop]} |")
    return lines + [""]


def _run_verdicts(sp: dict, box: dict | None) -> dict:
    """{loop: meets all on the run}: PPA, ST on the nominal run (and the
    worst over the box, if given), R on the design (M* of the matched plant
    is round-off)."""
    out = {}
    for k, v in sp["loops"].items():
        ok = _all_met([v["nonlinear"]["PPA"], v["nonlinear"]["ST"], v["linear"]["R"]])
        if box is not None and k in box:
            ok = ok and box[k]["PPA"] <= sp["bounds"]["PPA"] and box[k]["ST"] <= sp["bounds"]["ST"]
        out[k] = ok
    return out


def _claim(sp: dict, box: dict | None):
    """(holds on the linear loop, holds on the run, numbers) of the claim."""
    loops = sp["loops"]
    lin = {k: _all_met(v["linear"][s] for s in specs.SPEC_NAMES) for k, v in loops.items()}
    run = _run_verdicts(sp, box)
    samples = [k for k in loops if k != "combination"]
    holds_lin = lin.get("combination", False) and not any(lin[k] for k in samples)
    holds_run = run.get("combination", False) and not any(run[k] for k in samples)
    c = loops.get("combination")
    worst = "" if box is None or "combination" not in box else (
        f", worst over the box PPA {box['combination']['PPA']:.4f} %, ST "
        f"{box['combination']['ST'] * 1e6:.1f} µm")
    nums = "no combination (LP infeasible)" if c is None else (
        f"combination PPA {c['linear']['PPA']['value']:.4f} % lin. / {c['nonlinear']['PPA']['value']:.4f} % "
        f"run, ST {c['linear']['ST']['value'] * 1e6:.1f} / {c['nonlinear']['ST']['value'] * 1e6:.1f} µm, "
        f"R {c['linear']['R']['value']:.3f} ≤ {sp['bounds']['R']:.3f}{worst}; samples meeting all: "
        f"lin. {[k for k in samples if lin[k]] or 'none'}, run {[k for k in samples if run[k]] or 'none'}")
    return holds_lin, holds_run, nums


def _why(sp: dict, box: dict | None, on_run: bool) -> str:
    """Why the ch. 6 claim does not hold (one clause, from the numbers):
    the specifications the combination misses, the samples that meet all
    alone (the claim says none does), on the linear loop or on the runs."""
    loops = sp["loops"]
    if "combination" not in loops:
        return "the LP finds no combination (infeasible)"
    where = "nonlinear" if on_run else "linear"
    names = ("PPA", "ST") if on_run else specs.SPEC_NAMES
    missed = [n for n in names if loops["combination"][where][n]["met"] is False]
    if on_run and box is not None and "combination" in box:
        missed += [f"{n} over the parameter box" for n in ("PPA", "ST")
                   if box["combination"][n] > sp["bounds"][n]]
    met = [k for k, ok in (_run_verdicts(sp, box) if on_run else
                           {k: _all_met(v["linear"][n] for n in specs.SPEC_NAMES)
                            for k, v in loops.items()}).items() if ok and k != "combination"]
    parts = ([f"the combination misses {', '.join(missed)}"] if missed else []) + \
        ([f"sample{'s' if len(met) > 1 else ''} {', '.join(met)} already meet{'' if len(met) > 1 else 's'} "
          "every specification alone"] if met else [])
    return "; ".join(parts) or "the combination misses a specification"


_BOX = {}


def _box(run) -> dict:
    """{loop: worst PPA, ST over the box runs} of the discrete design
    (computed once per run: the samples' box runs are 48 simulations)."""
    key = (id(run), id(run.result))
    if key not in _BOX:
        _BOX.clear()
        _BOX[key] = _box_runs(run)
    return _BOX[key]


def _box_runs(run) -> dict:
    from prr_dyn.simulation.cs_report import box_runs
    sp = run.summary["specs"]
    prob = run.controller.design.problem if run.controller.design.discrete else None
    box = {"combination": _worst(sp.get("robustness", {}))}
    for name in sp["samples"]:
        box[name] = _worst(box_runs(run.setup, "discrete", sample=name, problem=prob))
    return box


def claim_row(run, box: dict | None = None) -> dict:
    """The ch. 6 claim as one claims-table row for the run of ``cs`` on
    ch6-step (its summary's ``specs`` block): ``claim``, ``linear`` (bool:
    verdict on the 1 kHz linear loop), ``run`` (bool: on the nonlinear
    runs, nominal plant and every plant of the box), ``numbers`` (str) and
    ``samples`` (str: how the sample controllers were chosen). ``box``: the
    :func:`_box` table, if already computed."""
    sp = run.summary["specs"]
    box = _box(run) if box is None else box
    hl, hr, nums = _claim(sp, box)
    return {"claim": "C-S (ch. 6.4, Table 6.1): no sample controller meets PPA, ST and R, their "
                     "LP combination does (PPA and ST at every vertex of the parameter box and "
                     "with the payload)",
            "linear": hl, "run": hr, "numbers": nums, "samples": SAMPLE_RULE}


def section(run) -> tuple[list, list]:
    """(markdown lines, claims-table rows) of the ch. 6 section for the run
    of ``cs`` on ch6-step (its summary's ``specs`` block)."""
    sp = run.summary["specs"]
    cont = sp["other_design"]
    rob = sp.get("robustness", {})
    box = _box(run)
    md = ["## ch. 6: convex synchronized control (`cs`), ch6-step", "",
          "Bounds: " + ", ".join(f"{k} ≤ {v:.4g}" for k, v in sp["bounds"].items())
          + f" (M* = {sp['M_star']:.4g}); thesis λ = (0.4597, 0.3102, 0.2300). {SAMPLE_RULE}: "
          "re-run on the 1 kHz loop with the multi-model LP (PPA and ST on the nominal plant, "
          "every vertex of the parameter box and the payload; ω up to 300 rad/s, ζ up to 3) for the "
          "discrete design; the continuous design keeps the samples of an earlier run of the rule "
          "with (6.6) (its ζ grid was not recorded).", ""]
    md += _table(sp, "Design on the 1 kHz loop that runs (discrete: ZOH, held feed-forward, "
                     "estimator; multi-model LP; the controller runs K̄* as designed)", box)
    md += _table(cont, "Continuous design (diagnostic; LP (6.6); run through its Tustin discretization)")
    md += ["### The discrete combination over the parameter box and with the payload", "",
           "| plant | stable | PPA run (%) | ST run (m) |", "|---|---|---|---|"]
    md += [f"| {k} | {r['stable']} | {r['PPA']['value']:.4g}{'' if r['PPA']['met'] else ' ✗'} | "
           f"{r['ST']['value']:.3g}{'' if r['ST']['met'] else ' ✗'} |" for k, r in rob.items() if "PPA" in r]
    enc = ", ".join(f"{k} {v['sampled_data']['encoder_sd_m'] * 1e6:.2f}" for k, v in sp["loops"].items())
    md += ["", "The controller model keeps the URDF masses and takes each plant's drive inertia "
           "(control/convex/robustness.py); ✗ marks a bound missed. The encoder, which the "
           "design's linear loop leaves out, adds to each run's task error a part of deviation "
           f"(µm, on the 1 kHz linear loop, control/convex/noise.py): {enc} "
           "(docs/departures.md §6: with it in the LP these samples admit less than one "
           "deviation, and a fraction of one does not change the runs).", ""]
    md += ch6_lab.section(run)
    row = claim_row(run, box)
    hl_c, hr_c, nums_c = _claim(cont, None)
    # (run, check, holds, numbers, why it does not hold)
    rows = [("ch6-step", "C-S (discrete design): the LP combination meets PPA, ST, R (PPA and ST at "
             f"every vertex of the parameter box and with the payload) and no sample does, on the "
             f"linear loop ({SAMPLE_RULE})",
             row["linear"], row["numbers"], _why(sp, box, False)),
            ("ch6-step", "C-S (discrete design): the same on the nonlinear 1 kHz runs", row["run"],
             row["numbers"], _why(sp, box, True)),
            ("ch6-step", "C-S (continuous design): the LP combination meets PPA, ST, R and no sample "
             "does, on the linear loop (samples: an earlier run of the search)", hl_c, nums_c,
             _why(cont, None, False)),
            ("ch6-step", "C-S (continuous design): the same on the nonlinear 1 kHz run", hr_c, nums_c,
             _why(cont, None, True))]
    return md, rows
