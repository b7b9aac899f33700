"""The ch. 6 section of the reproduction report (:mod:`.reproduce`): both
C-S designs on ``ch6-step`` (the design on the 1 kHz loop that runs and the
continuous diagnostic), each on its linear loop and on the nonlinear 1 kHz
run, the combination's runs over the parameter box and the payload, and the
ch. 6 claim's rows of the claims table.

The claim (ch. 6.4, Table 6.1, (6.93)): no sample controller meets PPA, ST
and R, their LP combination does. On the run, PPA and ST are measured on the
nominal plant, a sample's ST also over the plants of the box (the discrete
design's ST specification is robust over them), and R is the loop's
‖T*‖∞ ≤ 1/M*: on the nominal plant (the model) M* is round-off, so R is
judged on the design.
"""
from __future__ import annotations

from prr_dyn.control.convex import search, specs

#: How the sample controllers were chosen (the claims table says it).
SAMPLE_RULE = ("samples chosen by a search (control/convex/search.py): synchronized PDs on an "
               "(ω, ζ) grid, each meeting at least one specification and not all, the triple "
               f"whose LP has the largest smallest slack with every λᵢ ≥ {search.LAMBDA_MIN:g}")


def _all_met(entries) -> bool:
    return all(e["met"] is not False for e in entries)


def _table(sp: dict, title: str, box_st: dict | None = None) -> list:
    """Markdown table of one design; ``box_st``: {loop: worst ST (m) over the
    box runs}, a column (the discrete design's ST is judged there too)."""
    box = "" if box_st is None else " ST run, worst over the box (m) |"
    lines = [f"### {title}", "",
             "Samples (ω rad/s, ζ): " + ", ".join(f"{k} ({v['omega_rad_s']:g}, {v['zeta']:g})"
                                                   for k, v in sp["samples"].items())
             + f"; LP λ = {sp.get('lambda')}; linear loop: {sp['definition']['linear']}.", "",
             "| loop | PPA lin. (%) | ST lin. (m) | R lin. | all met (lin.) | PPA run (%) | "
             f"ST run (m) |{box} met (run) |", "|---|---|---|---|---|---|---|" + ("---|" if box else "") + "---|"]
    for loop, d in sp["loops"].items():
        lin, nl = d["linear"], d["nonlinear"]
        met = _all_met([nl["PPA"], nl["ST"], lin["R"]])
        cell = ""
        if box_st is not None:
            met = met and box_st[loop] <= sp["bounds"]["ST"]
            cell = f" {box_st[loop]:.3g} |"
        lines.append(f"| {loop} | {lin['PPA']['value']:.4g} | {lin['ST']['value']:.3g} | "
                     f"{lin['R']['value']:.4g} (≤ {sp['bounds']['R']:.4g}) | "
                     f"{_all_met(lin[k] for k in specs.SPEC_NAMES)} | {nl['PPA']['value']:.4g} | "
                     f"{nl['ST']['value']:.3g} |{cell} {met} |")
    return lines + [""]


def _claim(sp: dict, box_st: dict | None):
    """(holds on the linear loop, holds on the run, numbers) of the claim."""
    loops = sp["loops"]
    lin = {k: _all_met(v["linear"][s] for s in specs.SPEC_NAMES) for k, v in loops.items()}
    run = {}
    for k, v in loops.items():
        ok = _all_met([v["nonlinear"]["PPA"], v["nonlinear"]["ST"], v["linear"]["R"]])
        if box_st is not None and k in box_st:
            ok = ok and box_st[k] <= sp["bounds"]["ST"]
        run[k] = ok
    samples = [k for k in loops if k != "combination"]
    holds_lin = lin.get("combination", False) and not any(lin[k] for k in samples)
    holds_run = run.get("combination", False) and not any(run[k] for k in samples)
    c = loops.get("combination")
    nums = "no combination (LP infeasible)" if c is None else (
        f"combination PPA {c['linear']['PPA']['value']:.4f} % lin. / {c['nonlinear']['PPA']['value']:.4f} % "
        f"run, ST {c['linear']['ST']['value'] * 1e6:.1f} / {c['nonlinear']['ST']['value'] * 1e6:.1f} µm, "
        f"R {c['linear']['R']['value']:.3f} ≤ {sp['bounds']['R']:.3f}; samples meeting all: "
        f"lin. {[k for k in samples if lin[k]] or 'none'}, run {[k for k in samples if run[k]] or 'none'}")
    return holds_lin, holds_run, nums


def section(run) -> tuple[list, list]:
    """(markdown lines, claims-table rows) of the ch. 6 section for the run
    of ``cs`` on ch6-step (its summary's ``specs`` block)."""
    from prr_dyn.control.convex.robustness import box_runs
    sp = run.summary["specs"]
    cont = sp["other_design"]
    rob = sp.get("robustness", {})
    # the discrete design's ST is robust over the box: judge the samples' run ST there too
    def worst_st(runs):
        return max((r["ST"]["value"] if r["stable"] else float("inf")) for r in runs.values())
    box_st = {"combination": worst_st(rob)}
    for name in sp["samples"]:
        box_st[name] = worst_st(box_runs(run.setup, "discrete", sample=name))
    md = ["## ch. 6: convex synchronized control (`cs`), ch6-step", "",
          "Bounds: " + ", ".join(f"{k} ≤ {v:.4g}" for k, v in sp["bounds"].items())
          + f" (M* = {sp['M_star']:.4g}); thesis λ = (0.4597, 0.3102, 0.2300). {SAMPLE_RULE}: "
          "re-run on the 1 kHz loop (ω up to 200 rad/s: no ω ≤ 100 rad/s meets PPA there) for the "
          "discrete design; the continuous design keeps the samples of an earlier run of the rule "
          "(its ζ grid was not recorded).", ""]
    md += _table(sp, "Design on the 1 kHz loop that runs (discrete: ZOH, held feed-forward, "
                     "estimator; the controller runs K̄* as designed)", box_st)
    md += _table(cont, "Continuous design (diagnostic; run through its Tustin discretization)")
    md += ["### The discrete combination over the parameter box and with the payload", "",
           "| plant | stable | PPA run (%) | ST run (m) |", "|---|---|---|---|"]
    md += [f"| {k} | {r['stable']} | {r['PPA']['value']:.4g}{'' if r['PPA']['met'] else ' ✗'} | "
           f"{r['ST']['value']:.3g}{'' if r['ST']['met'] else ' ✗'} |" for k, r in rob.items() if "PPA" in r]
    md += ["", "The controller model keeps the URDF masses and takes each plant's drive inertia. "
           "PPA is missed where the drive is at half its datasheet inertia and with the payload: "
           "no synchronized PD of the search grid meets PPA there on the 1 kHz linear loop "
           "(control/convex/robustness.py).", ""]
    rows = []
    for name, s, bst in (("discrete design", sp, box_st), ("continuous design", cont, None)):
        hl, hr, nums = _claim(s, bst)
        rows.append(("ch6-step", f"C-S ({name}): the LP combination meets PPA, ST, R and no sample "
                     "does, on the linear loop (" + (SAMPLE_RULE if bst is not None else
                                                     "samples: an earlier run of the search") + ")", hl, nums))
        rows.append(("ch6-step", f"C-S ({name}): the same on the nonlinear 1 kHz run", hr, nums))
    return md, rows
