"""``prr-dyn run EXPERIMENT [--controller NAME] [--payload] [--plant ideal|lab]
[--plant-variation K] [--out DIR] [--json] [--no-animation]``.

Simulates an experiment — a preset (the thesis's, :mod:`prr_dyn.thesis.experiments`)
or an experiment file (YAML, :mod:`prr_dyn.simulation.experiment_file`), on
any mechanism — under a registered
controller (:mod:`prr_dyn.control.registry`) with a named plant profile
(``--plant``, default ``ideal``; variation ``--plant-variation``,
:mod:`prr_dyn.simulation.plants`) and the default sensors
(:mod:`prr_dyn.simulation.simulator`), and writes into DIR (default
``runs/<experiment>[-payload]-<controller>[-<plant>[<K>]]``, the plant part
only for a profile other than ``ideal``):

* ``signals.csv``: one row per 1 ms sample, SI units in the column names
  (desired and true joint positions, encoder readings, desired and true
  task pose named by the model's ``<task>`` coordinates, commanded and
  applied forces ``_N`` of prismatic drives and torques ``_Nm`` of
  revolute ones, residuals);
* ``pose_errors.png``, ``joint_errors.png`` (errors against time, as the
  thesis's Figures 4.14/4.15, 5.5/5.6) and ``path.png`` (platform path);
* ``table.md``: the metrics beside the thesis's table for that experiment;
* ``metrics.json``: the metrics (:mod:`prr_dyn.simulation.metrics`: the
  unit in every name, mm/deg and N/Nm by the joint's and the coordinate's
  kind), ``payload`` (true whenever a payload is in the plant), gains,
  ``wall_s`` and ``real_time_factor``;
* ``animation.html``: the motion in 3D with the desired and actual paths of
  the task frame, one self-contained page (:func:`write_animation`;
  ``--no-animation`` leaves it out).

``--json`` prints the metrics plus ``wall_s`` and ``real_time_factor`` on
stdout. Progress goes to stderr once a run has taken more than a second
(:mod:`prr_dyn.progress`: a bar on a terminal, plain lines elsewhere), so
``--json`` output stays clean. Bad input (unknown experiment or controller, bad
options) raises :class:`~prr_dyn.errors.InputValueError`: one line on
stderr, exit status 2.
"""
from __future__ import annotations

import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from prr_dyn.control import base, registry
from prr_dyn.errors import InputValueError, PrrDynError
from prr_dyn.simulation import experiment as experiments
from prr_dyn.simulation import metrics

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from prr_dyn.control.base import Controller
    from prr_dyn.model.mechanism import Mechanism
    from prr_dyn.simulation.config import PlantConfig, SensorConfig
    from prr_dyn.simulation.simulator import Simulator

__all__ = ["Run", "simulate", "prepare", "run_setup", "write_outputs", "write_animation", "markdown_table",
           "add_subparser"]


@dataclass
class Run:
    setup: object
    controller: object
    result: object
    metrics: dict
    #: (profile name, variation) of the plant, when a named profile was chosen
    plant_profile: tuple | None = None

    @property
    def summary(self) -> dict:
        """The metrics, the run's identity, the gains and where they came
        from: ``gain_source`` ("experiment", "tuned", "rule" or "set",
        :mod:`prr_dyn.control.registry`), ``gain_sources`` per gain option,
        ``gain_rule`` (the rule's ω and its limits, when it chose ω) and
        ``gain_note`` (when there is one)."""
        out = dict(self.metrics)
        c = self.controller
        out.update(experiment=self.setup.experiment.name, controller=c.name,
                   payload=self.setup.payload, duration_s=self.result.duration,
                   wall_s=self.result.wall_s, real_time_factor=self.result.real_time_factor,
                   gains=c.gains(), gain_source=getattr(c, "gain_source", None),
                   gain_sources=getattr(c, "gain_sources", None))
        if getattr(c, "rule", None) is not None:
            out["gain_rule"] = c.rule.as_dict()
        if getattr(c, "gain_note", None):
            out["gain_note"] = c.gain_note
        if self.plant_profile is not None:
            out.update(plant=self.plant_profile[0], plant_variation=self.plant_profile[1])
        out.update(self.result.diagnostics or {})
        report = _run_report(self.controller)
        if report is not None:                            # cs: "specs"
            out.update(report.run_summary(self))
        elif hasattr(self.controller, "run_summary"):     # e.g. the adaptive laws' estimates
            out.update(self.controller.run_summary(self))
        return out


def _run_report(controller):
    """The module that reports a run of ``controller`` beyond the metrics
    (``run_summary(run)``, ``run_markdown(run)``), or None (then the
    controller's own ``run_summary``/``run_markdown``, if it has them): the
    cs controller's report simulates its samples and the parameter box, so
    it lives in this layer (:mod:`prr_dyn.simulation.cs_report`)."""
    if getattr(controller, "name", None) == "cs":
        from prr_dyn.simulation import cs_report  # same layer; it imports this module
        return cs_report
    return None


def _parse_options(pairs) -> dict:
    """``["kp=3e5", "bandwidth=100"]`` → {"kp": 300000.0, "bandwidth": 100.0}."""
    out = {}
    for p in pairs or []:
        key, sep, val = p.partition("=")
        if not sep or not key.isidentifier():
            raise InputValueError(f"--set expects NAME=VALUE, got {p!r}")
        try:
            out[key] = json.loads(val)
        except json.JSONDecodeError:
            raise InputValueError(f"--set {key}: {val!r} is not a number or JSON value") from None
    return out


def simulate(experiment: str | Path | experiments.Experiment, controller: str = "pid", *,
             payload: bool = False, sensors: SensorConfig | None = None, plant: PlantConfig | None = None,
             setup: experiments.Setup | None = None, controller_options: dict | None = None,
             progress: bool = False, model_armature: ArrayLike | None = None,
             plant_profile: str = "ideal", compiled: bool | None = None) -> Run:
    """Set up ``experiment`` (a preset name, an experiment file or an
    :class:`~prr_dyn.simulation.experiment.Experiment`), build ``controller``
    through the registry, simulate.

    ``plant`` (a :class:`~prr_dyn.simulation.simulator.PlantConfig`) and ``sensors``
    override the defaults; ``model_armature`` the controller model's armature
    (default: the plant's, a datasheet value).

    Parameters
    ----------
    experiment : str or Path or Experiment
        A preset name (``prr_dyn.simulation.experiment.preset_names()``),
        the path of an experiment file (YAML), or an experiment.
    controller : str, optional
        A registry name (:data:`prr_dyn.control.registry.CONTROLLERS`);
        default ``"pid"``.
    payload : bool, optional
        The experiment's payload variant.
    sensors : SensorConfig, optional
        Encoder quantization (m | rad), noise and seed; default
        :class:`~prr_dyn.simulation.simulator.SensorConfig()`.
    plant : PlantConfig, optional
        The plant (π, armature, friction, force limits in N | N·m, delay,
        drive lag, calibration errors); default the experiment's.
    setup : Setup, optional
        A setup already built (:func:`prr_dyn.simulation.experiment.setup`);
        ``experiment`` and ``payload`` are then not used.
    controller_options : dict, optional
        The controller's options (SI units; docs/controllers.md), over the
        experiment's (:func:`prr_dyn.control.registry.layered_options`:
        naming a gain replaces the experiment's gains; the run's
        ``gain_source`` is then ``set``).
    progress : bool, optional
        A progress bar on stderr (terminal only).
    model_armature : array_like, shape (n,), optional
        Reflected motor inertia the controller's model knows (kg | kg·m²).
    plant_profile : str, optional
        The name of the plant's profile (``plant`` is built from it by the
        caller): the experiment's gains tuned on it are used, if any.
    compiled : bool, optional
        :meth:`~prr_dyn.simulation.simulator.Simulator.run`'s: None the
        compiled loop when the controller's law compiles, False the Python
        loop (the same law, nothing to compile: for short runs).

    Returns
    -------
    Run
        The setup, the controller, the
        :class:`~prr_dyn.simulation.simulator.SimResult` and the metrics
        (:func:`prr_dyn.simulation.metrics.compute`).

    Raises
    ------
    InputValueError
        An unknown experiment or controller, or bad options.
    ExperimentFileError
        An experiment file that is missing or malformed.
    ClosureError
        The loop does not close at the start or during the run.
    """
    st = setup or experiments.setup(experiment, payload=payload, plant=plant)
    if plant is not None and setup is not None:
        st.plant = plant
    sim, ctrl = prepare(st, controller, sensors=sensors, controller_options=controller_options,
                        model_armature=model_armature, plant_profile=plant_profile)
    res = sim.run(ctrl, st.reference, progress=progress, compiled=compiled,
                  label=f"{st.experiment.name} {controller}")
    return Run(st, ctrl, res, metrics.compute(st.mech, res, st.reference, st.plant.force_limit))


def prepare(st: experiments.Setup, controller: str, *, sensors: SensorConfig | None = None,
            controller_options: dict | None = None, model_armature: ArrayLike | None = None,
            plant_profile: str = "ideal") -> tuple[Simulator, Controller]:
    """The simulator and the controller of a run of ``st``, as :func:`simulate`
    runs them (and ``prr-dyn export --controller ... --experiment``
    records them, :mod:`prr_dyn.interop.controller_export`).

    Parameters
    ----------
    st : Setup
        Mechanism, experiment, reference, plant and Δt (s).
    controller : str
        A registry name (:data:`prr_dyn.control.registry.CONTROLLERS`).
    sensors : SensorConfig, optional
        Encoder quantization (m | rad), noise and seed; default
        :class:`~prr_dyn.simulation.simulator.SensorConfig()`.
    controller_options : dict, optional
        The controller's options (SI units), over the experiment's
        ``controllers:`` entry for ``controller``.
    model_armature : array_like, shape (n,), optional
        Reflected motor inertia the controller's model knows (kg | kg·m²);
        default the plant's.

    Returns
    -------
    (Simulator, Controller)
        The simulator of ``st``'s plant at ``st.dt`` and a new controller
        (:func:`prr_dyn.control.registry.make`), not yet reset.

    Raises
    ------
    InputValueError
        An unknown controller, an unknown option or an option with a bad value.
    """
    from prr_dyn.control import registry
    from prr_dyn.simulation.simulator import Simulator
    sim = Simulator(st.mech, st.plant, sensors, dt=st.dt)
    arm = st.plant.armature if model_armature is None else np.asarray(model_armature, float)
    model = base.ControllerModel(st.mech, arm, resources=sim.res)
    ctx = base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, st.experiment,
                                 st.reference, sensors=sim.sensors, plant_profile=plant_profile)
    ctrl = registry.make(controller, ctx, **(controller_options or {}))
    return sim, ctrl


def run_setup(experiment: str | Path | experiments.Experiment, controller: str, *,
              set_options: list[str] | None = None, payload: bool = False, plant: str = "ideal",
              variation: int = 0, mech: Mechanism | None = None) -> tuple[experiments.Setup, dict]:
    """The setup and the controller options of ``prr-dyn run EXPERIMENT
    --controller NAME [--set NAME=VALUE ...] [--payload] [--plant P]
    [--plant-variation K]``: the setup (its plant the profile's) and the
    ``--set`` options, checked against the controller's typed options over
    the experiment's ``controllers:`` entry (:func:`prr_dyn.control.registry.options`);
    :func:`prr_dyn.control.registry.make` layers them over the experiment's
    entry and the gains tuned on the plant profile
    (:func:`prr_dyn.control.registry.layered_options`). The one path of
    ``prr-dyn run`` and ``prr-dyn export --controller ... --experiment``.

    Parameters
    ----------
    experiment : str or Path or Experiment
        A preset name, a shipped experiment file's name, the path of an
        experiment file (YAML) or an experiment.
    controller : str
        A registry name.
    set_options : list of str, optional
        ``NAME=VALUE`` pairs (``--set``; VALUE a number or JSON, SI units).
    payload : bool, optional
        The experiment's payload variant.
    plant : str, optional
        Plant profile (:data:`prr_dyn.simulation.plants.PROFILES`); default ``"ideal"``.
    variation : int, optional
        Variation number (≥ 0) of the profile's random draws.
    mech : Mechanism, optional
        The experiment's mechanism, already loaded (default: loaded from
        the experiment's model, as ``prr-dyn run`` does).

    Returns
    -------
    (Setup, dict)
        The setup (its plant the profile's) and the ``--set`` options.

    Raises
    ------
    InputValueError
        An unknown experiment, controller or plant profile, a negative
        variation or a malformed ``--set`` pair (all before the setup's work).
    ExperimentFileError
        An experiment file that is missing or malformed.
    """
    from prr_dyn.simulation import plants
    exp = experiments.resolve(experiment)               # typed errors before any work
    registry.factory(controller)
    if plant not in plants.PROFILES:
        raise InputValueError(f"--plant {plant!r}: unknown plant profile (known: "
                              f"{', '.join(plants.profile_names())})")
    if variation < 0:
        raise InputValueError(f"--plant-variation must be >= 0, got {variation}")
    options = _parse_options(set_options)               # a bad --set before the setup's work
    registry.options(controller, exp.controller_options(controller, options))
    st = experiments.setup(exp, payload=payload, mech=mech)
    st.plant = plants.plant_profile(st, plant, variation)
    return st, options


# --------------------------------------------------------------------------
# outputs
# --------------------------------------------------------------------------

def _labels(mech):
    """(name, SI unit) per task coordinate, named as in the metrics (the model's <task>)."""
    return [(c, "rad" if u == "deg" else "m") for c, u, _ in metrics.task_metric_names(mech)]


def write_csv(run: Run, path: Path) -> None:
    mech, r, ref = run.setup.mech, run.result, run.setup.reference
    n = mech.n
    ju = ["m" if u == "mm" else "rad" for _, u, _ in metrics.joint_metric_names(mech)]
    fu = [u for _, u in metrics.drive_metric_names(mech)]
    task = _labels(mech)
    head = ["t_s"]
    head += [f"q{i + 1}_desired_{ju[i]}" for i in range(n)]
    head += [f"q{i + 1}_{ju[i]}" for i in range(n)]
    head += [f"q{i + 1}_encoder_{ju[i]}" for i in range(n)]
    head += [f"dq{i + 1}_{ju[i]}_per_s" for i in range(n)]
    head += [f"{c}_desired_{u}" for c, u in task] + [f"{c}_{u}" for c, u in task]
    head += [f"tau{i + 1}_commanded_{fu[i]}" for i in range(n)]
    head += [f"tau{i + 1}_{fu[i]}" for i in range(n)]
    head += ["closure_residual_m", "velocity_residual_m_per_s"]
    data = np.column_stack([r.t, ref.q, r.q, r.y, r.dq, ref.x, r.pose, r.tau_cmd, r.tau,
                            r.closure_residual, r.velocity_residual])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for row in data:
            w.writerow([f"{v:.9g}" for v in row])


def panel_figure(plt, path: Path, panels, ylabels, title: str, *, styles=None, hlines=None) -> Path:
    """Stacked panels against time (s), saved as PNG. ``panels``: one dict
    per panel, series label → (t, y); ``styles``: label → line style;
    ``hlines``: one value per panel (dash-dot reference line) or None. A
    legend is drawn when a panel has more than one series."""
    styles = styles or {}
    fig, axes = plt.subplots(len(panels), 1, sharex=True, figsize=(7, 2.2 * len(panels)), squeeze=False)
    for k, (ax, series, ylabel) in enumerate(zip(axes[:, 0], panels, ylabels, strict=True)):
        for label, (t, y) in series.items():
            ax.plot(t, y, styles.get(label, "-"), lw=0.8, label=label)
        if hlines is not None:
            ax.axhline(hlines[k], color="k", lw=0.6, ls="-.")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    if len(panels[0]) > 1:
        axes[0, 0].legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("t (s)")
    axes[0, 0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_figures(run: Run, out: Path, extra_runs=()) -> list:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    mech, r, ref = run.setup.mech, run.result, run.setup.reference
    title = f"{run.setup.experiment.name}{' + payload' if run.setup.payload else ''}: {run.controller.name}"
    files = []
    names = metrics.task_metric_names(mech)
    files.append(panel_figure(plt, out / "pose_errors.png",
                              [{"": (r.t, (ref.x[:, k] - r.pose[:, k]) * s)} for k, (c, unit, s) in enumerate(names)],
                              [f"{c} error ({unit})" for c, unit, _ in names], f"pose errors, {title}"))
    jn = metrics.joint_metric_names(mech)
    files.append(panel_figure(plt, out / "joint_errors.png",
                              [{"": (r.t, (ref.q[:, i] - r.q[:, i]) * s)} for i, (c, unit, s) in enumerate(jn)],
                              [f"e_{c} ({unit})" for c, unit, _ in jn], f"joint position errors, {title}"))
    pos = [k for k, (c, u, _) in enumerate(names) if u == "mm"][:2]
    if len(pos) == 2:
        fig, ax = plt.subplots(figsize=(5, 5))
        a, b = pos
        ax.plot(ref.x[:, a] * 1e3, ref.x[:, b] * 1e3, "k:", lw=1.5, label="desired")
        ax.plot(r.pose[:, a] * 1e3, r.pose[:, b] * 1e3, lw=0.8, label="actual")
        ax.set_xlabel(f"{names[a][0]} (mm)")
        ax.set_ylabel(f"{names[b][0]} (mm)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend()
        ax.grid(alpha=0.3)
        ax.set_title(f"platform path, {title}")
        fig.tight_layout()
        fig.savefig(out / "path.png", dpi=110)
        plt.close(fig)
        files.append(out / "path.png")
    return files


def markdown_table(run: Run) -> str:
    """The run's metrics beside the thesis's table for the experiment."""
    exp, payload = run.setup.experiment, run.setup.payload
    thesis = exp.thesis_table(payload)
    name = run.controller.name
    where = f" (thesis §{exp.section})" if exp.section not in ("", "–") else \
        (f" ({exp.source})" if exp.source and exp.source != "preset" else "")
    lines = [f"# {exp.name}{' with payload' if payload else ''}: {exp.title}{where}", "",
             f"Controller `{name}`; simulated {run.result.duration:.3f} s at 1 kHz "
             f"(wall {run.result.wall_s:.2f} s, {run.result.real_time_factor:.0f}× real time)."
             + (f" Plant profile `{run.plant_profile[0]}`, variation {run.plant_profile[1]} "
                "(docs/plant.md)." if run.plant_profile else ""), ""]
    keys = [k for k in run.metrics if k.startswith(("max_abs_error_", "max_position_error",
                                                    "max_orientation_error"))
            and not isinstance(run.metrics[k], list)]
    if thesis:
        label, cols = thesis
        head = ["metric", f"simulated `{name}`"] + [f"thesis {c} ({label})" for c in cols]
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        for k in keys:
            row = [k, f"{run.metrics[k]:.4f}"] + [
                f"{cols[c][k]:.4f}" if k in cols[c] else "–" for c in cols]
            lines.append("| " + " | ".join(row) + " |")
        lines += ["", f"Thesis values: {label}, measured on the laboratory P-R-R "
                  "(maximum absolute errors)."]
    else:
        lines += ["| metric | simulated |", "|---|---|"]
        lines += [f"| {k} | {run.metrics[k]:.4f} |" for k in keys]
        if exp.notes:
            lines += ["", exp.notes]
    lines += ["", "| other metric | value |", "|---|---|"]
    for k, v in run.metrics.items():
        if k in keys:
            continue
        shown = ", ".join(f"{x:.4g}" for x in v) if isinstance(v, list) else f"{v:.4g}"
        lines.append(f"| {k} | {shown} |")
    g = run.controller.gains()
    source = getattr(run.controller, "gain_source", None)
    if g:
        where = f"; source `{source}`: {_SOURCE_WORDS.get(source, source)}" if source else ""
        lines += ["", f"Gains (SI{where}): " + "; ".join(f"{k} = {v}" for k, v in g.items())]
    rule = getattr(run.controller, "rule", None)
    if rule is not None:
        lines += ["", f"Gain rule: ω = {rule.bandwidth:.1f} rad/s, set by the {rule.binding} limit "
                  f"(chatter {_rad(rule.chatter_limit)}, sampling {_rad(rule.sampling_limit)}, "
                  f"force {_rad(rule.force_limit)}; chatter at rest {rule.chatter:.3g} against the "
                  f"bound {rule.ripple_bound:.3g}; docs/controllers.md, \"Gains\")."]
    if getattr(run.controller, "gain_note", None):
        lines += ["", f"Note: {run.controller.gain_note}."]
    report = _run_report(run.controller)
    if report is not None:                                 # cs: Table 6.1
        lines += ["", report.run_markdown(run)]
    elif hasattr(run.controller, "run_markdown"):
        lines += ["", run.controller.run_markdown(run)]
    return "\n".join(lines) + "\n"


#: The table's words for a gain source.
_SOURCE_WORDS = {"experiment": "the experiment file's controllers entry",
                 "tuned": "the P-R-R presets' tuning (prr-dyn tune)",
                 "rule": "the gain rule of this mechanism",
                 "design": "the controller's design on this mechanism (ch. 6)",
                 "set": "the caller's options (--set)"}


def _rad(w: float) -> str:
    return f"{w:.1f} rad/s" if np.isfinite(w) else "none"


def write_animation(run: Run, path) -> Path:
    """Write the run's motion as one self-contained HTML page (3D, play/pause,
    time slider; :func:`prr_dyn.simulation.view.animation_html`): the true closed
    configurations, at most :data:`~prr_dyn.simulation.view.MAX_FRAMES` frames,
    and the desired and actual paths of the task frame.

    Parameters
    ----------
    run : Run
    path : str or Path
        The ``.html`` file to write.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    PrrDynError
        The file cannot be written.
    """
    from prr_dyn.simulation import view
    exp = run.setup.experiment
    title = (f"{exp.name}{' + payload' if run.setup.payload else ''}: {run.controller.name}, "
             f"{run.result.duration:.3f} s simulated")
    page = view.animation_html(run.setup.mech, run.result.t, run.result.q_full,
                               run.setup.reference.q_full, title=title)
    return view.write_html(path, page)


def write_outputs(run: Run, out, *, animation: bool = True) -> dict:
    """Write the run's files into directory ``out`` (module docstring);
    ``animation=False`` leaves out ``animation.html``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputValueError(f"--out {out}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_csv(run, out / "signals.csv")
        figs = write_figures(run, out)
        (out / "table.md").write_text(markdown_table(run))
        (out / "metrics.json").write_text(json.dumps(run.summary, indent=2))
    except OSError as exc:
        raise PrrDynError(f"cannot write the run into {out}: {exc.strerror or exc}") from None
    anim = write_animation(run, out / "animation.html") if animation else None
    return {"csv": out / "signals.csv", "table": out / "table.md", "json": out / "metrics.json",
            "figures": figs, "animation": anim}


# --------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------

def _cli(args) -> int:
    t0 = time.perf_counter()
    st, options = run_setup(args.experiment, args.controller, set_options=args.set, payload=args.payload,
                            plant=args.plant, variation=args.plant_variation)
    exp = st.experiment
    run = simulate(exp, args.controller, setup=st, progress=True,   # on stderr: --json keeps stdout clean
                   controller_options=options, plant_profile=args.plant)  # the gains tuned on that plant, if any
    run.plant_profile = (args.plant, args.plant_variation)
    tag = "" if args.plant == "ideal" else f"-{args.plant}{args.plant_variation}"
    out = Path(args.out) if args.out else Path("runs") / (
        f"{exp.name}{'-payload' if args.payload else ''}-{args.controller}{tag}")
    paths = write_outputs(run, out, animation=not args.no_animation)
    summary = run.summary
    summary["total_wall_s"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(markdown_table(run))
        print(f"wrote {paths['csv']}, {paths['table']}, {paths['json']}, "
              f"{', '.join(str(p) for p in paths['figures'])}"
              + (f", {paths['animation']}" if paths["animation"] else ""))
    return 0


def add_subparser(sub) -> None:
    """Register ``prr-dyn run``."""
    p = sub.add_parser("run", help="simulate an experiment (preset or file) under a controller")
    p.add_argument("experiment", help=f"preset ({', '.join(experiments.preset_names())}) or "
                                      "experiment file (YAML, docs/experiments.md)")
    p.add_argument("--controller", default="pid",
                   help="registered controller: " + ", ".join(f"{k} ({v})" for k, v in
                                                            registry.describe().items()))
    p.add_argument("--payload", action="store_true",
                   help="the payload variant (ch5-*: 0.846 kg at the platform centre, as in the thesis)")
    p.add_argument("--plant", default="ideal",
                   help="plant profile: ideal (URDF drives, no delay) or lab (drive friction, "
                        "uncertain payload, calibration errors, one-sample delay, drive lag; the controllers "
                        "then run with the gains tuned on it where the experiment has them, else with "
                        "the experiment's or the gain rule's, and the report says so; docs/plant.md)")
    p.add_argument("--plant-variation", type=int, default=0, metavar="K",
                   help="variation number of the plant profile's random draws (default 0)")
    p.add_argument("--out", default=None, help="output directory (default runs/<experiment>-<controller>)")
    p.add_argument("--set", action="append", metavar="NAME=VALUE",
                   help="controller option, e.g. --set bandwidth=100 (repeatable)")
    p.add_argument("--json", action="store_true", help="print metrics, wall_s, real_time_factor as JSON")
    p.add_argument("--no-animation", action="store_true",
                   help="do not write animation.html (the 3D motion, docs/viewer.md)")
    p.set_defaults(func=_cli)
