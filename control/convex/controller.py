"""The convex synchronized (C-S) controller for the simulator and runner
(``prr-dyn run ch6-step --controller cs``), ch. 6.4.

Per 1 kHz sample, with the encoder reading y_k and the velocity estimate v̂_k
of :class:`~prr_dyn.control.base.VelocityEstimator` (backward difference
through the shared 200 Hz first-order low-pass; the controller never sees
the plant's velocity or acceleration):

    e_k = y_k − q^d_k,  ê_k = F(e)_k  (the estimator applied to e)   (thesis sign: e = q − q^d)
    x_{k+1} = A x_k + B (e_k, ê_k),  v_k = C x_k + D (e_k, ê_k)    (6.8)-(6.10), 1 kHz
    τ_k = Ĥ(y_k)(ā_k + v_k) + Ĉ(y_k, v̂_k) v̂_k + Ĝ(y_k)         (6.21), (6.86)

ā_k = (q̇^d_{k+1} − q̇^d_k)/Δt is the held-interval mean acceleration.
(A, B, C, D) (:attr:`CSController.Kd`, a
:class:`~.statespace.DiscreteStateSpace`) is the whole per-sample law's
data: the law is the same for every loop, only the matrices change.

* Default (``design="discrete"``): K̄* is the Youla-realized combination of
  :mod:`.youla` designed on the 1 kHz loop itself (:mod:`.sampled`: zero-order
  hold, held feed-forward, estimator lag), for the λ of the LP on that loop
  (:mod:`.design`). It runs as designed: no discretization.
* ``design="continuous"``: the diagnostic design on the continuous loop,
  run through its bilinear (Tustin) discretization.
* ``sample="H1"``: one sample controller of the design alone, the static
  PD −K̂ᵢ (6.87) (D = −K̂ᵢ, no states).

Ĥ, Ĉ, Ĝ are the controller model's (:class:`~prr_dyn.control.base.ControllerModel`:
URDF + armature, no damping, no payload). ``friction_feedforward`` (default
False, the thesis's law) adds a drive friction f̂(v̂) at the velocity
estimate to τ_k (:func:`~prr_dyn.control.base.feedforward_friction`); the
design does not change. After a run, :meth:`CSController.run_summary` adds
``specs`` to the runner's summary: each specification's value, bound and
whether it is met, on the design's linear loop and in the nonlinear run
(docs/controllers.md, "cs").
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError

from ..base import ControllerContext, feedforward_friction
from ..laws.controller import LawController
from ..laws.cs import ConvexLaw
from . import design as design_mod
from . import specs

__all__ = ["CSController", "make"]

_DESIGNS = {}


def _design_for(context: ControllerContext, **kw):
    """The design of the context's experiment (cached per experiment and options)."""
    from prr_dyn.simulation.simulator import PlantConfig
    from prr_dyn.thesis import experiments
    exp, ref = context.experiment, context.reference
    if exp is None or ref is None:
        raise InputValueError("the cs controller needs an experiment and its reference "
                              "(rho of (6.11) and the specifications come from them)")
    key = (exp.name, id(ref), context.dt, tuple(sorted(kw.items())))
    if key not in _DESIGNS:
        st = experiments.Setup(context.mech, exp, False, ref, PlantConfig.default(context.mech),
                               context.dt)
        _DESIGNS[key] = design_mod.design(st, **kw)
    return _DESIGNS[key]


class CSController(LawController):
    """The C-S controller (module docstring).

    Parameters
    ----------
    context : ControllerContext
        Mechanism, controller model, Δt (s), force limits, experiment (its
        path and geometry set the design), reference.
    sample : str, optional
        None runs the combination; a sample name ("H1", "H2", "H3") that
        sample controller alone.
    design : {"discrete", "continuous"}, optional
        The 1 kHz design (default) or the continuous diagnostic.
    with_summary : bool, optional
        Compute :meth:`run_summary` (its runs) after a run.
    friction_feedforward : bool or DriveFriction, optional
        Add a drive friction f̂(v̂) at the velocity estimate; default off.
    **design_options
        Options of :func:`.design.design` (``samples``, ``sigma`` (m),
        ``ppa_bound`` (%), ``band`` (m), ``settle_after`` (s), ``box``,
        ``r_bound``, ``kappa``).

    Raises
    ------
    InputValueError
        An unknown ``design`` or ``sample``, infeasible specifications, or
        no friction to feed forward.
    """
    name = "cs"
    law_spec = ConvexLaw

    def __init__(self, context: ControllerContext, *, sample: str | None = None,
                 design: str = "discrete", with_summary: bool = True, friction_feedforward=False,
                 **design_options):
        super().__init__(context)
        #: the drive friction fed forward (a DriveFriction) or None
        self.friction = feedforward_friction(context, friction_feedforward)
        if design not in ("discrete", "continuous"):
            raise InputValueError(f"design must be 'discrete' or 'continuous', got {design!r}")
        self.design_kind = design
        self.design = _design_for(context, discrete=design == "discrete", **design_options)
        self.sample = sample
        self.with_summary = with_summary
        d = self.design
        if sample is None:
            if d.combination is None:
                raise InputValueError("the specifications are infeasible: " + d.lp.message())
            K = d.combination.K
            self.Kd = d.combination.discrete(self.dt)
        else:
            names = [s.name for s in d.samples]
            if sample not in names:
                raise InputValueError(f"unknown sample {sample!r} (samples: {', '.join(names)})")
            K = d.samples[names.index(sample)].controller()
            self.Kd = d.samples[names.index(sample)].controller(self.dt)
        self.K = K
        #: state of K̄*_d at the end of the last run
        self.x = np.zeros(self.Kd.nx)
        self._summary = None

    def gains(self) -> dict:
        d = self.design
        out = {"sigma_m": d.sigma, "rho_m": d.rho.tolist(),
               "samples": {s.name: {"kp_per_s2": s.kp.tolist(), "kd_per_s": s.kd.tolist()}
                           for s in d.samples},
               "controller_order": int(self.Kd.nx), "design": self.design_kind,
               "discretization": "none (designed at 1 kHz)" if self.design.discrete else "tustin"}
        if self.sample is None:
            out["lambda"] = d.lp.lam.tolist()
        else:
            out["sample"] = self.sample
        return out

    # -- the runner's summary --------------------------------------------------
    def run_markdown(self, run) -> str:
        """Table 6.1 and (6.93) in simulation: each sample's and the
        combination's specification values, linear loop and nonlinear run,
        beside the thesis's printed values."""
        summary = self.run_summary(run)
        if not summary:
            return ""
        sp = summary["specs"]
        return specs_markdown(sp) + "\n\n" + specs_markdown(sp["other_design"])

    def run_summary(self, run) -> dict:
        """``{"specs": ...}`` for the runner's JSON (module docstring)."""
        if not self.with_summary:
            return {}
        if self._summary is None:
            rep = spec_report(self.design, run)
            other = "continuous" if self.design_kind == "discrete" else "discrete"
            rep["other_design"] = spec_report(_design_for(self.context, discrete=other == "discrete"),
                                              run, design_option=other, include_main=False)
            if self.sample is None:
                from .robustness import box_runs
                rep["robustness"] = box_runs(run.setup, self.design_kind, problem=self.design.problem)
            self._summary = {"specs": rep}
        return self._summary


#: M* below this is floating-point round-off of H_p⁻¹Ĥ − I (no mismatch).
M_STAR_ROUNDOFF = 1e-9


def _nonlinear_values(design, run) -> dict:
    prob = design.problem
    ref, res = run.setup.reference, run.result
    err = np.linalg.norm(res.pose[:, :2] - ref.x[:, :2], axis=1)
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
    from prr_dyn.simulation import runner
    from prr_dyn.simulation.config import SensorConfig

    from .noise import EncoderNoise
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
        opts = {"with_summary": False, "design": kind,
                "friction_feedforward": ctrl.friction if ctrl.friction is not None else False}
        if name != "combination":
            opts["sample"] = name
        runs[name] = runner.simulate(run.setup.experiment.name, "cs", setup=run.setup,
                                     controller_options=opts)
    out = {"design": design.name,
           "samples": {s.name: {"omega_rad_s": float(np.sqrt(s.kp[0])),
                                "zeta": float(s.kd[0] / (2 * np.sqrt(s.kp[0])))} for s in design.samples},
           "bounds": {k: float(b[k]) for k in specs.SPEC_NAMES},
           "units": specs.SPEC_UNITS,
           "definition": {"PPA": "100 max_t |platform xy error| / translation (%)",
                          "ST": f"max |platform xy error| (m) for t >= t_f + {design.problem.settle_after} s "
                                f"(t_f = {design.problem.t_f} s end of motion), bound = band",
                          "R": "||T*||_inf (ratio) <= 1/M*, (6.84)-(6.85)",
                          "linear": ("the 1 kHz linear loop (ZOH, held feed-forward, estimator; PPA and "
                                     "ST worst over the nominal plant, the parameter-box vertices and "
                                     "the payload)"
                                     if design.discrete else "the continuous linear loop")},
           "M_star": design.problem.mismatch.M_star if design.problem.mismatch else None,
           "lambda": design.lp.lam.tolist() if design.lp.feasible else None,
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
            + [str(x) for x in thesis]) + " |")
    b = report["bounds"]
    lines.append("| bound | " + " | ".join(f"{b[k]:.4g}" for k in specs.SPEC_NAMES) + " | "
                 + f"{b['PPA']:.4g} | {b['ST']:.4g} | {b['PPA']:.4g} | {b['ST']:.4g} | | | "
                 + " | ".join(str(x) for x in THESIS_TABLE_6_1["bound"]) + " |")
    lines += ["", "Definitions: " + "; ".join(f"{k}: {v}" for k, v in report["definition"].items()) + ".",
              "Sampled-data linear: the linearized plant under the run's own 1 kHz loop "
              "(held q̈^d_k, velocity estimator, the run's discrete controller; "
              "specs.sampled_data_values): the discrete design's own loop, a diagnostic for "
              "the continuous one.",
              "The thesis's values were measured with its own specification definitions and "
              "laboratory gains (not SI); ✗ marks a specification not met."]
    return "\n".join(lines)


def make(context: ControllerContext, **options) -> CSController:
    """Registry factory: ``CSController(context, **options)``."""
    return CSController(context, **options)
