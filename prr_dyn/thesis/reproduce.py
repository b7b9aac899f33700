"""``prr-dyn reproduce [--out DIR] [--runs N] [--quick]``: every thesis experiment implemented so far, one report.

Runs, with the default plant (``ideal``: URDF + drives: armature, unmodelled viscous
damping, 4000 N limits) and sensors (1.5 µm encoder counts, 0.5-count noise),
each controller with its gains from the one tuning protocol
(``prr-dyn tune``, :mod:`prr_dyn.simulation.tuning`; on the P-R-R's path
``prr-tuning``):

=========================  ============================  ==============
preset                     controllers                   thesis table
=========================  ============================  ==============
ch4-line                   sync, pid                     Table 4.2
ch4-quad                   sync, pid                     Table 4.3
ch5-line                   as, adaptive, pid             Table 5.2
ch5-quad                   as, adaptive, pid             Table 5.4
ch5-line + payload         as, adaptive, pid             Table 5.5
ch5-quad + payload         as, adaptive, pid             Table 5.6
ch6-step                   cs                  ch. 6 specifications
excitation (multi-sine)    as, adaptive                  estimator convergence (Theorem 2)
stewart-6dof (file)        pid, ct, sync, as, adaptive   beyond the thesis (§7.2's 6-DOF Stewart)
=========================  ============================  ==============

Each comparison of the tables (ch. 4, ch. 5 with and without payload) also
runs ``--runs N`` times (default 30) on every plant profile, each replicate
with its own noise seed and plant variation, the same for every controller
(:mod:`prr_dyn.thesis.repeated`, through the sweep machinery): the tables
give each metric's mean ± 95 % confidence interval, and each claim "A beats
B" is judged on the paired differences (holds / fails / not
distinguishable, :mod:`prr_dyn.simulation.statistics`; docs/experiments.md,
"Statistics of the report").

It writes into DIR (default ``runs/reproduce``): ``report.md`` (first a
summary generated from the results, :func:`summary`: the verdict counts,
which plant's columns compare with the thesis and why, one line per
failed claim or check with its cause and a link to its section; then every
table beside the thesis's numbers, the parameter estimates, the claims
table), ``calibration.json`` (the ``lab`` plant's rows of the fit, Tables 4.2
and 4.3, and of the validation, Tables 5.2-5.6, each simulated mean and
95 % interval beside the thesis's number, the identified parameters with
their intervals: :mod:`prr_dyn.thesis.calibration`), ``estimation.json``
(each mass parameter's Cramér-Rao bound from the encoder noise beside the
spread of batch least squares and of the online estimate over the runs of
the multi-sine: :mod:`prr_dyn.thesis.estimation`), ``claims.json`` (each claim with ``claim``, ``verdict``,
``mean_difference``, ``ci95``, ``runs``), figures (``<run>_pose_errors_mm_deg.png``,
``<run>_joint_errors_mm.png``: errors of all controllers of a table against
time, as Figs 4.14/4.15, 5.5/5.6; ``<run>_estimates_kg.png``: θ̂ against time,
as Fig. 5.8), ``json/<run>-<controller>.json``, the runner's JSON
summary of every run, and one animation per mechanism
(``<run>_<controller>_animation.html``, :data:`ANIMATIONS`;
:func:`prr_dyn.simulation.runner.write_animation`) of a run it makes anyway.

``--quick`` runs the same code path in a few seconds: every reference cut
to its first :data:`QUICK_DURATION` s (ch6-step's 0.5 s step is kept whole:
its settling specification needs the end of the motion), 3 repetitions, no figures or
animations; the
report says so at its top, and its numbers are not to be compared with the
thesis's. Progress over the runs goes to stderr (:mod:`prr_dyn.progress`:
a bar on a terminal, plain lines elsewhere).
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from prr_dyn.errors import PrrDynError
from prr_dyn.progress import bar as progress_bar
from prr_dyn.simulation import metrics, runner
from prr_dyn.sweep.execute import mechanism_of, truncated
from prr_dyn.thesis import beyond, experiments, repeated
from prr_dyn.thesis.experiments import DEG, MM

#: The persistently exciting trajectory of the estimator studies (ch. 5's
#: presets are not exciting enough, docs/departures.md, "Numbers taken from
#: the thesis"): around (35 mm, 35 mm, 45°), the
#: centre of the thesis's [0, 70] mm square, per coordinate
#: a₁(1 − cos ω₁t) + a₂(1 − cos ω₂t) − (a₁ + a₂), so that it starts at rest:
#: x: 12 mm @ 1.3 Hz + 6 mm @ 4.7 Hz; y: 12 mm @ 1.9 Hz + 6 mm @ 5.3 Hz;
#: φ: 2.5° @ 2.3 Hz + 2° @ 6.1 Hz. Range x, y ∈ [17, 53] mm, φ ∈ [40.5°, 49.5°].
EXCITATION = {"centre": (35 * MM, 35 * MM, 45 * DEG),
              "terms": [((12 * MM, 1.3), (6 * MM, 4.7)), ((12 * MM, 1.9), (6 * MM, 5.3)),
                        ((2.5 * DEG, 2.3), (2 * DEG, 6.1))]}


def excitation_reference(mech, duration: float = 6.0, dt: float = 1e-3, scale: float = 1.0):
    """The multi-sine :data:`EXCITATION` (amplitudes × ``scale``) as a
    :class:`~prr_dyn.reference.trajectory.Reference` through the P-R-R's IK (4.4)."""
    from prr_dyn.reference import trajectory
    from prr_dyn.thesis import experiments
    N = int(round(duration / dt)) + 1
    t = np.arange(N) * dt
    m = len(EXCITATION["centre"])
    x, dx, ddx = np.zeros((N, m)), np.zeros((N, m)), np.zeros((N, m))
    for k, (c, terms) in enumerate(zip(EXCITATION["centre"], EXCITATION["terms"], strict=True)):
        x[:, k] = c
        for a, f in terms:
            a, w = a * scale, 2 * np.pi * f
            x[:, k] += a * (1 - np.cos(w * t)) - a
            dx[:, k] += a * w * np.sin(w * t)
            ddx[:, k] += a * w * w * np.cos(w * t)
    task = trajectory.TaskTrajectory(t, x, dx, ddx, [], np.array([0.0]),
                                     {"profile": "multi-sine", "duration": float(t[-1])})
    return trajectory.to_joint_space(task, mech, experiments.prr_inverse_kinematics(mech))


def excitation_setup(mech=None, duration: float = 6.0, dt: float = 1e-3, plant=None, scale=1.0,
                     reference=None):
    """An :class:`~prr_dyn.thesis.experiments.Setup` on the excitation trajectory
    (default plant: URDF + drives); ``reference``: another exciting
    Reference instead of the multi-sine (e.g. the designed one,
    :func:`prr_dyn.identification.excitation.exciting_reference`; then
    ``duration`` and ``scale`` are its own)."""
    from prr_dyn.model import mechanism
    from prr_dyn.simulation.simulator import PlantConfig
    from prr_dyn.thesis import experiments
    mech = mech or mechanism.load("prr")
    ref = excitation_reference(mech, duration, dt, scale) if reference is None else reference
    c = np.array(EXCITATION["centre"]) if reference is None else ref.x[-1]
    what = "multi-sine" if reference is None else "exciting trajectory"
    exp = experiments.Experiment("excitation", f"{what} (estimator study, not a thesis preset)",
                                 "5.3 (Theorem 2)", np.array([ref.x[0], c]), 0.0, 0.0,
                                 duration=float(ref.t[-1]), **experiments.prr_controllers())
    return experiments.Setup(mech, exp, False, ref, plant or PlantConfig.default(mech), dt)


#: (preset, payload, controllers) in report order.
RUNS = [("ch4-line", False, ("sync", "pid")), ("ch4-quad", False, ("sync", "pid")),
        ("ch5-line", False, ("as", "adaptive", "pid")), ("ch5-quad", False, ("as", "adaptive", "pid")),
        ("ch5-line", True, ("as", "adaptive", "pid")), ("ch5-quad", True, ("as", "adaptive", "pid"))]
#: (metric, row text) of the preset tables: the model's coordinate names in
#: the metrics, the thesis's (φ for rz, experiments.THESIS_COORDINATES) in the text.
ROWS = [("max_abs_error_x_mm", "max abs x error (mm)"), ("max_abs_error_y_mm", "max abs y error (mm)"),
        ("max_abs_error_rz_deg", "max abs φ error (deg)"), ("max_abs_error_q1_mm", "max abs q1 error (mm)"),
        ("max_abs_error_q2_mm", "max abs q2 error (mm)"), ("max_abs_error_q3_mm", "max abs q3 error (mm)")]
STYLE = {"as": "-", "sync": "-", "adaptive": "--", "pid": ":", "cs": "-"}
#: Excitation runs: (key, description, matched plant and exact encoders?), controllers.
EXCITATION_RUNS = (("excitation-exact", "matched structure, exact encoders", True),
                   ("excitation-default", "default plant and encoders", False))
EXCITATION_CONTROLLERS = ("as", "adaptive")
#: The estimation study's controllers (:func:`estimation_section`) and its
#: plant: ``ideal`` without the viscous damping no controller models, so
#: that θ is the whole difference between the model and the plant.
ESTIMATION_CONTROLLERS = ("as", "adaptive")
ESTIMATION_PLANT = "ideal without its unmodelled damping"
#: One animation per mechanism: (run label, controller) of a run the report makes anyway.
ANIMATIONS = (("ch5-quad", "as"), (beyond.EXPERIMENT, "ct"))
#: Length (s) of every run in ``--quick`` mode, except ch6-step (kept whole).
QUICK_DURATION = 0.1
#: The top of a ``--quick`` report.
QUICK_BANNER = [f"**Quick run** (`prr-dyn reproduce --quick`): every run but ch6-step cut to its "
                f"first {QUICK_DURATION} s, and no figures. It checks that the pipeline works; its "
                "numbers are not comparable with the thesis's. Run `prr-dyn reproduce` for "
                "the report.", ""]
#: Number of single simulations of a full report (the progress bar adds the repeated
#: runs and the estimation batches, ESTIMATION_CONTROLLERS).
N_RUNS = (sum(len(c) for _, _, c in RUNS) + len(EXCITATION_RUNS) * len(EXCITATION_CONTROLLERS) + 1
          + beyond.N_RUNS)


def _label(name, payload):
    return f"{name}{'-payload' if payload else ''}"


def _figures(out: Path, label, runs) -> list:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    files = []
    any_run = next(iter(runs.values()))
    mech, ref = any_run.setup.mech, any_run.setup.reference
    for kind, names in (("pose_errors_mm_deg", metrics.task_metric_names(mech)),
                        ("joint_errors_mm", metrics.joint_metric_names(mech))):
        pose = kind.startswith("pose")
        panels = [{c: (run.result.t, ((ref.x[:, k] - run.result.pose[:, k]) if pose
                                      else (ref.q[:, k] - run.result.q[:, k])) * sc)
                   for c, run in runs.items()} for k, (coord, unit, sc) in enumerate(names)]
        shown = [experiments.THESIS_COORDINATES.get(coord, coord) if pose else coord
                 for coord, _, _ in names]
        files.append(runner.panel_figure(
            plt, out / f"{label}_{kind}.png", panels,
            [f"{c} error ({unit})" for c, (_, unit, _) in zip(shown, names, strict=True)],
            f"{label}: {'pose' if pose else 'joint position'} errors (desired − actual)", styles=STYLE))
    adaptive = {c: r for c, r in runs.items() if hasattr(r.controller, "history")}
    if adaptive:
        first = next(iter(adaptive.values()))
        names = first.controller.history["names"]
        true = first.controller.theta_true(first.setup.plant.pi)
        panels = [{f"{c} θ̂": (run.controller.history["t"], run.controller.history["theta_hat"][:, k])
                   for c, run in adaptive.items()} for k in range(len(names))]
        files.append(runner.panel_figure(
            plt, out / f"{label}_estimates_kg.png", panels, [f"{n} (kg)" for n in names],
            f"{label}: parameter estimates (dash-dot: plant's value)",
            styles={f"{c} θ̂": STYLE.get(c, "-") for c in adaptive}, hlines=true))
    return files


def _table(label_md, name, payload, ctrls, stats, thesis):
    """The preset's table: per plant and controller the metric's mean ± the
    half-width of its 95 % interval over ``stats.runs`` runs, the thesis's
    columns beside."""
    tcols = [c for c in (thesis[1] if thesis else {})]
    head = ["maximum absolute error"] + [f"`{c}` {p}" for p in stats.plants for c in ctrls] + \
        [f"thesis {c}" for c in tcols]
    lines = [label_md, "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for key, text in ROWS:
        row = [text] + [stats.cell(name, payload, p, c, key) for p in stats.plants for c in ctrls] + \
            [f"{thesis[1][c][key]:.4f}" for c in tcols]
        lines.append("| " + " | ".join(row) + " |")
    return lines


def _estimates(runs):
    lines = []
    for c, run in runs.items():
        if not hasattr(run.controller, "history"):
            continue
        s = run.summary
        names = list(s["theta_hat"])
        lines.append(f"- `{c}`: θ̂(end) = (" + ", ".join(f"{s['theta_hat'][k]:.4f}" for k in names) +
                     ") kg, plant (" + ", ".join(f"{s['theta_true'][k]:.4f}" for k in names) +
                     ") kg, error (" + ", ".join(f"{s['theta_error_percent'][k]:+.2f}" for k in names) +
                     ") %")
    return lines


def animations(out: Path, all_runs: dict, which=ANIMATIONS) -> list[str]:
    """The report's animations, one per mechanism.

    Parameters
    ----------
    out : Path
        The report's directory.
    all_runs : dict
        {run label: {controller: Run}}, the runs the report made.
    which : sequence of (str, str)
        (run label, controller) of each animation, default :data:`ANIMATIONS`.

    Returns
    -------
    list of str
        The markdown section linking ``<run>_<controller>_animation.html``,
        written into ``out`` (:func:`prr_dyn.simulation.runner.write_animation`).
    """
    md = ["## Animations", "", "The motion in 3D, with the desired and actual paths of the task "
          "frame (one self-contained page each, opens offline in a browser; docs/viewer.md):", ""]
    for label, c in which:
        path = runner.write_animation(all_runs[label][c], Path(out) / f"{label}_{c}_animation.html")
        md.append(f"- [{label}, `{c}`]({path.name})")
    return md + [""]


def reproduce(out="runs/reproduce", progress: bool = True, quick: bool = False,
              runs: int | None = None) -> dict:
    """Run everything (module docstring); returns {"report": path, "runs": {...},
    "claims": [...], "verdicts": [...]}. ``runs``: repetitions of every
    comparison on every plant (default :data:`~prr_dyn.thesis.repeated.DEFAULT_RUNS`,
    :data:`~prr_dyn.thesis.repeated.QUICK_RUNS` with ``quick``); ``quick``:
    every run but ch6-step cut to :data:`QUICK_DURATION` s, and no figures
    (a smoke test of the whole pipeline); ``progress``: progress over the
    runs on stderr (:mod:`prr_dyn.progress`: a bar on a terminal, lines elsewhere)."""
    from prr_dyn.simulation.plants import profile_names
    runs = repeated.check_runs((repeated.QUICK_RUNS if quick else repeated.DEFAULT_RUNS)
                               if runs is None else runs)
    total = N_RUNS + len(ESTIMATION_CONTROLLERS) + len(repeated.run_specs(RUNS, profile_names(), runs))
    with progress_bar(total, "reproduce", enabled=progress, unit="run") as bar:
        return _reproduce(Path(out), quick, bar, runs)


def _reproduce(out: Path, quick: bool, bar, n_runs: int) -> dict:
    from prr_dyn.simulation.runner import simulate
    from prr_dyn.simulation.simulator import PlantConfig, SensorConfig
    (out / "json").mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    bar.set_postfix_str("repeated runs")
    stats = repeated.run(RUNS, n_runs, duration=QUICK_DURATION if quick else None, bar=bar)
    t_stats = time.perf_counter() - t0
    mech = mechanism_of("prr")            # one mechanism (the repeated runs' too): built once

    def run(label, c, st, *, whole=False, **kw):
        bar.set_postfix_str(f"{label} {c}")
        cut = quick and not whole
        r = simulate(st.experiment, c, setup=truncated(st, QUICK_DURATION) if cut else st, **kw)
        bar.update(1)
        return r

    def figures(label, runs):
        return [] if quick else _figures(out, label, runs)

    md = ["# prr-dyn: the thesis's experiments reproduced in simulation", ""]
    if quick:
        md += QUICK_BANNER
    md += ["Plants (`prr_dyn/simulation/plants.py`): " + ", ".join(f"`{p}`" for p in stats.plants) +
           "; `ideal` is the URDF + thesis drives (14.26 kg reflected motor inertia, 8.29 N s/m "
           "viscous damping that no controller models, 4000 N drive limits). Default encoders "
           "(1.5 µm counts, 0.5-count noise), 1 kHz controllers, gains from the one tuning protocol "
           "(`prr-dyn tune prr-tuning`). Thesis columns: measured on the laboratory P-R-R. "
           "Simulated geometry: `urdf/README.md` (the thesis does not give it). Where prr-dyn "
           "departs from the printed thesis: `docs/departures.md`.", "",
           f"**Statistics.** Every table entry `sim` is the mean ± the half-width of the 95 % "
           f"Student-t confidence interval of the mean over **{n_runs} runs** per controller and "
           f"plant (`--runs N`): run r has its own encoder-noise seed and plant variation, the same "
           "for every controller, so the controllers are compared on the same noise and plants; "
           "each claim \"A beats B\" is judged on the paired differences of the largest max-abs "
           "joint error (holds: interval below 0; fails: above 0; otherwise not distinguishable). "
           f"{len(stats.rows)} runs in {t_stats:.1f} s (`prr_dyn/thesis/repeated.py`, through "
           "`simulate_batch`). The figures, estimates and JSON summaries: one run each "
           "(noise seed 0, plant `ideal`).", ""]
    verdicts, claims, all_runs = [], [], {}
    sections, thesis_cells = {}, []         # for the summary: headings, (plant, sim, thesis)
    for name, payload, ctrls in RUNS:
        label = _label(name, payload)
        st = experiments.setup(name, payload=payload, mech=mech)
        runs = {}
        for c in ctrls:
            runs[c] = run(label, c, st)
            (out / "json" / f"{label}-{c}.json").write_text(json.dumps(runs[c].summary, indent=2))
        all_runs[label] = runs
        thesis = st.experiment.thesis_table(payload)
        ref = runs[ctrls[0]].setup.reference
        table = _table(f"## {thesis[0] if thesis else label}: {label} ({st.experiment.title}, "
                       f"§{st.experiment.section}; {ref.t[-1]:.3f} s)", name, payload, ctrls, stats, thesis)
        sections[label] = heading_of(table)
        md += table
        if thesis:
            thesis_cells += [(p, stats.interval(name, payload, p, c, key).mean, thesis[1][c][key])
                             for p in stats.plants for c in ctrls if c in thesis[1] for key, _ in ROWS]
        md += ["", f"(mean ± 95 % interval over {n_runs} runs per column.)", ""] + _estimates(runs)
        figs = figures(label, runs)
        md += [""] + [f"![{f.stem}]({f.name})" for f in figs] + [""]
        claims += stats.claims(label, name, payload, ctrls)
        if "as" in runs:
            th = runs["as"].summary["theta_error_percent"]
            ok = max(abs(v) for v in th.values()) <= 1.0
            verdicts.append((label, "A-S estimates reach the true masses (≤ 1 %), one run", ok,
                             ", ".join(f"{k} {v:+.1f} %" for k, v in th.items()),
                             "estimates off by " + ", ".join(f"{k} {v:+.1f} %" for k, v in th.items()
                                                             if abs(v) > 1.0)
                             + ": the ch. 5 presets do not excite every parameter (the section "
                             "on estimator convergence runs an exciting path)"))
    # "A-S beats adaptive" the thesis's way too: adaptive = A-S at its gains with Γ = 0 (§5.4.1)
    claims += repeated.gamma0_claims(RUNS, stats, duration=QUICK_DURATION if quick else None, bar=bar)
    # the lab plant's identification judged on the tables (prr_dyn.thesis.calibration)
    md_cal, cal_doc = calibration_section(out, stats)
    sections["calibration"] = heading_of(md_cal)
    md += md_cal
    # estimator convergence on the exciting trajectory
    duration = QUICK_DURATION if quick else 6.0
    exc_heading = "Estimator convergence on a persistently exciting trajectory (Theorem 2)"
    sections.update({key: exc_heading for key, _, _ in EXCITATION_RUNS})
    md += [f"## {exc_heading}", "",
           "The ch. 5 presets are not persistently exciting (the 0.2 s line has milliseconds of "
           "acceleration, and G = 0 on the horizontal plane): the information matrix of the "
           "prediction regressor has a condition number of ~10⁴-10⁵ on them, its weakest direction "
           "a combination of m_link with m_platform and m_bracket (each link's mass is carried "
           "half by its bracket, half by the platform). The multi-sine of "
           f"`prr_dyn.thesis.reproduce.EXCITATION` ({duration:g} s, x, y ∈ [17, 53] mm, "
           "φ ∈ [40.5°, 49.5°]):", ""]
    for key, label, matched in EXCITATION_RUNS:
        plant = PlantConfig.default(mech, damping=0.0) if matched else None
        sens = SensorConfig.exact() if matched else None
        s2 = excitation_setup(mech, duration=duration, plant=plant)
        runs = {c: run(key, c, s2, sensors=sens) for c in EXCITATION_CONTROLLERS}
        for c, r in runs.items():
            (out / "json" / f"{key}-{c}.json").write_text(json.dumps(r.summary, indent=2))
        md += [f"- {label}:"] + ["  " + x for x in _estimates(runs)]
        figs = figures(key, runs)
        md += [f"  ![{f.stem}]({f.name})" for f in figs if "estimates" in f.name]
        all_runs[key] = runs
    md += [""]
    # the estimates against their Cramér-Rao bounds (prr_dyn.thesis.estimation)
    md_est = estimation_section(out, mech, quick, n_runs, bar)
    sections["estimation"] = heading_of(md_est)
    md += md_est
    # ch. 6
    try:
        st6 = experiments.setup("ch6-step", mech=mech)
        r6 = run("ch6-step", "cs", st6, whole=True)
        s6 = r6.summary
        (out / "json" / "ch6-step-cs.json").write_text(json.dumps(s6, indent=2, default=float))
        from prr_dyn.thesis import ch6_report
        md6, rows6 = ch6_report.section(r6)
        sections["ch6-step"] = heading_of(md6)
        md += md6
        verdicts += rows6
        all_runs["ch6-step"] = {"cs": r6}
    except PrrDynError as exc6:
        bar.update(1)
        md += ["## ch. 6", "", f"not run: {exc6}", ""]
    # beyond the thesis: the Gough-Stewart platform (prr_dyn.thesis.beyond)
    md_b, runs_b, verdicts_b = beyond.section(out, figures, run)
    sections[beyond.EXPERIMENT] = heading_of(md_b)
    md += md_b
    verdicts += verdicts_b
    all_runs[beyond.EXPERIMENT] = runs_b
    if not quick:
        md += animations(out, all_runs)
    md += [f"## {CLAIMS_HEADING}", "",
           f"Each comparison on paired differences d = e_A − e_B of the largest max-abs joint "
           f"error (mm) over the same {n_runs} runs (noise seeds × plant variations). \"A-S beats "
           f"adaptive\" is judged twice: with each law at its own tuned gains, and the thesis's way "
           f"(§5.4.1: its adaptive controller is the A-S law with Γ = 0, the same gains otherwise), "
           f"the claim \"{repeated.GAMMA0_CLAIM}\"; where the protocol tuned both to the same bandwidth the two "
           f"judgments are of the same runs. What makes the two laws differ (each part of the lab "
           "plant switched off in turn) and the coupling term's share of the control force per run: "
           "`python scripts/as_vs_adaptive.py` (docs/experiments.md, \"A-S against adaptive\"). "
           "`claims.json` lists them with `claim`, `verdict`, `mean_difference`, `ci95`, `runs`.", "",
           "| run | claim | verdict | mean d (mm) | 95 % interval of d (mm) | runs |",
           "|---|---|---|---|---|---|"]
    md += [f"| {c.context} | {c.claim} | {c.verdict} | {c.mean_difference:+.5f} | "
           f"[{c.ci95[0]:+.5f}, {c.ci95[1]:+.5f}] | {c.runs} |" for c in claims]
    md += ["", "Checks of one run each (noise seed 0, plant `ideal`):", "",
           "| run | check | holds | numbers |", "|---|---|---|---|"]
    md += [f"| {v[0]} | {v[1]} | {'yes' if v[2] else 'no'} | {v[3]} |" for v in verdicts]
    md += ["", f"Wall time {time.perf_counter() - t0:.1f} s."]
    sections[CLAIMS_SECTION] = CLAIMS_HEADING
    claims = [c.as_dict() for c in claims]
    lead = summary(claims, verdicts, sections, thesis_ratios(thesis_cells), n_runs,
                   SensorConfig().resolution / MM, quick)
    if cal_doc is not None:
        from prr_dyn.thesis import calibration
        at = 4 if quick else 2                          # after the heading (and the quick run's note)
        lead = lead[:at] + calibration.summary_line(cal_doc, anchor(sections["calibration"])) + lead[at:]
    top = 2 + (len(QUICK_BANNER) if quick else 0)       # after the title and the quick run's banner
    md = md[:top] + lead + md[top:]
    (out / "claims.json").write_text(json.dumps(claims, indent=2))
    (out / "report.md").write_text("\n".join(md) + "\n")
    return {"report": out / "report.md", "runs": all_runs, "claims": claims, "verdicts": verdicts}


def calibration_section(out: Path, stats) -> tuple[list, dict | None]:
    """Write ``calibration.json`` from the repeated runs on the ``lab``
    plant and return the report's calibration section.

    Parameters
    ----------
    out : Path
        The report's directory.
    stats : Repeated
        The repeated runs (:func:`prr_dyn.thesis.repeated.run`); their
        ``lab`` columns are the fit's and the validation's rows: the runs
        of Tables 4.2-5.6 the report makes anyway, at the identified
        parameters (:data:`prr_dyn.simulation.plants.LAB_FIT`).

    Returns
    -------
    tuple
        Markdown lines (:func:`prr_dyn.thesis.calibration.section`) and
        the content of ``calibration.json``; ``([], None)`` if the report
        has no ``lab`` plant.
    """
    from prr_dyn.simulation.plants import LAB_FIT
    from prr_dyn.thesis import calibration
    if "lab" not in stats.plants:
        return [], None

    def interval(name, payload, controller, metric):
        return stats.interval(name, payload, "lab", controller, metric)

    doc = calibration.document(calibration.rows(calibration.FIT_TABLES, interval),
                               calibration.rows(calibration.VALIDATION_TABLES, interval), LAB_FIT)
    (out / "calibration.json").write_text(json.dumps(doc, indent=2, default=float))
    return calibration.section(doc, stats.runs), doc


#: Window (half-samples) of the ``--quick`` study: its runs are too short for the default.
QUICK_WINDOW = 20


def estimation_section(out: Path, mech, quick: bool, n_runs: int, bar) -> list:
    """Write ``estimation.json`` and return the report's section on it.

    Parameters
    ----------
    out : Path
        The report's directory.
    mech : Mechanism
        The P-R-R.
    quick : bool
        ``--quick``: runs cut to :data:`QUICK_DURATION` s, windows of :data:`QUICK_WINDOW`.
    n_runs : int
        Runs per controller (the repeated runs' number, ≥ 30 for the criterion).
    bar : progress bar
        One step per controller.

    Returns
    -------
    list of str
        Markdown lines (:func:`prr_dyn.thesis.estimation.section`): the multi-sine
        :data:`EXCITATION` under each of :data:`ESTIMATION_CONTROLLERS`, ``n_runs``
        noise seeds, plant :data:`ESTIMATION_PLANT`, default encoders.
    """
    from prr_dyn.simulation.simulator import PlantConfig
    from prr_dyn.thesis import estimation
    st = excitation_setup(mech, duration=QUICK_DURATION if quick else 6.0,
                          plant=PlantConfig.default(mech, damping=0.0))
    studies = {}
    for c in ESTIMATION_CONTROLLERS:
        bar.set_postfix_str(f"estimation {c}")
        studies[f"multi-sine, {c} runs"] = estimation.study(st, c, n_runs,
                                                             window=QUICK_WINDOW if quick else None)
        bar.update(1)
    return estimation.write(out, studies, plant=ESTIMATION_PLANT)[0]


# ----------------------------------------------------------------- the summary
#: Key of the claims table in the ``sections`` map of :func:`summary`.
CLAIMS_SECTION = "claims"
CLAIMS_HEADING = "The thesis's qualitative claims in simulation"


def anchor(heading: str) -> str:
    """The link target of a markdown heading.

    Parameters
    ----------
    heading : str
        The heading's text, without its ``#`` marks.

    Returns
    -------
    str
        ``#`` and the heading by GitHub's rule: lower case, punctuation
        dropped, spaces as hyphens.
    """
    import re
    return "#" + re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def heading_of(lines) -> str | None:
    """The first level-2 heading of report lines.

    Parameters
    ----------
    lines : list of str
        Markdown lines of a report section.

    Returns
    -------
    str or None
        The heading's text without its ``## ``, None if there is none.
    """
    return next((x[3:] for x in lines if x.startswith("## ")), None)


def thesis_ratios(cells) -> dict:
    """How far each plant's simulated errors are from the thesis's.

    Parameters
    ----------
    cells : list of tuple
        (plant, simulated mean, thesis value) of every table entry that has
        a thesis value (mm or deg; each ratio is of like quantities).

    Returns
    -------
    dict
        {plant: geometric mean of simulated / thesis} (dimensionless);
        entries with a zero or negative side are left out.
    """
    by = {}
    for plant, sim, th in cells:
        if sim > 0 and th > 0:
            by.setdefault(plant, []).append(np.log(sim / th))
    return {p: float(np.exp(np.mean(v))) for p, v in by.items()}


def _plant_of(context: str) -> tuple[str, str]:
    """(run label, plant) of a claim's ``context`` ("LABEL, plant PLANT")."""
    label, _, plant = context.partition(", plant ")
    return label, plant


def summary(claims, checks, sections, ratios, n_runs, count_mm, quick=False) -> list:
    """The report's first section, from its results (no verdict is written in advance).

    Parameters
    ----------
    claims : list of dict
        :meth:`~prr_dyn.simulation.statistics.Claim.as_dict` of every claim
        (``context``: "LABEL, plant PLANT").
    checks : list of tuple
        The single-run checks: (run label, check, holds, numbers) and
        optionally a fifth element, the cause of a failed check.
    sections : dict
        {run label: its section's heading} (links), and
        :data:`CLAIMS_SECTION` for the claims table.
    ratios : dict
        {plant: geometric mean of simulated / thesis error over the tables}
        (:func:`thesis_ratios`).
    n_runs : int
        Runs per claim.
    count_mm : float
        One encoder count (mm): differences below it are below what the
        controllers can measure.
    quick : bool
        A ``--quick`` report (says its verdicts mean nothing).

    Returns
    -------
    list of str
        Markdown lines.
    """
    from prr_dyn.simulation.statistics import VERDICTS

    def link(label):
        h = sections.get(label)
        return f"[{label}]({anchor(h)})" if h else label

    md = ["## Summary", ""]
    if quick:
        md += ["*Quick run: the verdicts below come from cut runs and say nothing about the thesis.*", ""]
    counts = {v: sum(c["verdict"] == v for c in claims) for v in VERDICTS}
    plants = sorted({_plant_of(c["context"])[1] for c in claims})
    md += [f"**Claims** (\"A beats B\" on paired runs, {n_runs} per claim, "
           f"[table]({anchor(sections.get(CLAIMS_SECTION, CLAIMS_HEADING))})): {len(claims)} judged, "
           + ", ".join(f"{counts[v]} {v}" for v in VERDICTS) + "; per plant: "
           + "; ".join(f"`{p}` " + ", ".join(
               f"{sum(c['verdict'] == v and _plant_of(c['context'])[1] == p for c in claims)} {v}"
               for v in VERDICTS) for p in plants) + ".", ""]
    n_checks = len(checks)
    md += [f"**Single-run checks**: {sum(bool(c[2]) for c in checks)} of {n_checks} hold.", ""]
    if "lab" in ratios and "ideal" in ratios:
        md += [f"**Which columns compare with the thesis: `lab`.** The thesis measured a laboratory "
               "P-R-R; the `lab` plant adds what such a rig has and the model leaves out (drive "
               "friction, a one-sample computation delay, the current-loop lag, payload uncertainty, "
               "calibration errors: docs/plant.md), `ideal` is the URDF model alone. Over the tables' "
               f"entries (geometric mean of simulated / thesis), `lab` errors are {ratios['lab']:.2g}× "
               f"the thesis's and `ideal` errors {ratios['ideal']:.2g}×: `ideal` errors are "
               f"{ratios['lab'] / ratios['ideal']:.0f}× smaller than `lab` ones. Read `ideal` as what "
               "the control laws reach on a perfect model, not as a comparison with the thesis.", ""]
    else:
        md += ["**Which columns compare with the thesis**: those of the plant closest to the "
               "laboratory; ratios of simulated to thesis errors: "
               + (", ".join(f"`{p}` {r:.2g}×" for p, r in ratios.items()) or "none") + ".", ""]
    bad = [c for c in claims if c["verdict"] == VERDICTS[1]]
    nos = [c for c in checks if not c[2]]
    if bad or nos:
        md += ["**What fails, and why** (one line each):", ""]
    for c in bad:
        label, plant = _plant_of(c["context"])
        d, lo = c["mean_difference"], c["ci95"][0]
        a_b = c["claim"].split(" (")[0]
        b = a_b.split(" beats ")[-1]
        why = (f"the difference, {d:.4f} mm on average, is below one encoder count ({count_mm:.4g} mm): "
               "the two controllers differ by less than the encoders resolve" if d < count_mm else
               f"{b}'s error is smaller by {d:.4f} mm on average (95 % interval from {lo:.4f} mm)")
        where = "" if plant == "lab" else f" (plant `{plant}`: not the comparison with the thesis)"
        md.append(f"- **fails**: {a_b}, {link(label)}, plant `{plant}`: {why}{where}.")
    for c in nos:
        cause = c[4] if len(c) > 4 and c[4] else f"measured: {c[3]}"
        md.append(f"- **no**: {c[1]}, {link(c[0])}: {cause}.")
    if bad or nos:
        md.append("")
    return md


def _cli(args) -> int:
    res = reproduce(args.out, quick=args.quick, runs=args.runs)
    print(f"wrote {res['report']}, {len(res['claims'])} claims (claims.json) and "
          f"{len(list((Path(args.out) / 'json').glob('*.json')))} run summaries")
    return 0


def add_subparser(sub) -> None:
    """Register ``prr-dyn reproduce``."""
    p = sub.add_parser("reproduce", help="run every thesis experiment, write one report")
    p.add_argument("--out", default="runs/reproduce", help="output directory (default runs/reproduce)")
    p.add_argument("--quick", action="store_true",
                   help=f"smoke run of the pipeline: runs cut to {QUICK_DURATION} s (ch6-step whole), "
                   f"no figures, {repeated.QUICK_RUNS} repetitions; a few seconds")
    p.add_argument("--runs", type=int, default=None,
                   help=f"repetitions of every comparison per plant (noise seeds × plant variations; "
                   f"default {repeated.DEFAULT_RUNS}, {repeated.QUICK_RUNS} with --quick)")
    p.set_defaults(func=_cli)
