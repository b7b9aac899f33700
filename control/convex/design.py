"""The ch. 6.4 design on an experiment (the thesis's ``ch6-step``, or any
mechanism in scope): three synchronized PD samples, the specifications, the
LP and the combined controller, built on the loop that runs (the 1 kHz
discrete loop of :mod:`.sampled`, default) or, as a diagnostic, on the
continuous loop of :mod:`.samples`. The samples (ω, ζ) and σ are the same
on every mechanism: they act on the feedback-linearized double integrator
(6.22) of each joint, whatever its unit (σ, a length on the P-R-R's
prismatic joints, is read in rad on a revolute one).

Sample gains (SI; docs/departures.md §7): K_p = ω², K_d = 2ζω (1/s², 1/s)
on the feedback-linearized double integrator (6.22), ω (rad/s) and ζ
(dimensionless) per sample (:data:`DISCRETE_SAMPLES`, :data:`DEFAULT_SAMPLES`
for the continuous diagnostic), chosen by the rule of
:func:`.search.search_samples` (a grid of ω, ζ; three samples that each meet
at least one specification and none all, whose LP has the largest smallest
slack with every λᵢ ≥ 5 %), run on each design's own loop.

What the design reads of the mechanism and the experiment (the joint
travels ρ of (6.11), the parameter box, the workspace sample of M*, the
payload, the bounds) is a :class:`~.inputs.CSDesignInputs`: the
experiment's ``design_inputs`` factory of the ``cs`` options (the thesis's
P-R-R presets', :mod:`prr_dyn.thesis.ch6_inputs`) or the generic one
(:func:`.inputs.generic_inputs`).

Specifications (the bounds are choices; the thesis's ch6-step values below,
scaled by :func:`.inputs.default_bounds` on another step):

* PPA ≤ :data:`DEFAULT_PPA_BOUND` % of the 30 mm step;
* ST: ‖Δx‖ ≤ :data:`DEFAULT_BAND` m from :data:`DEFAULT_SETTLE_AFTER` s
  after the end of the motion on;
* R: ‖T*‖∞ ≤ 1/M* with M* over the inputs' parameter box (6.84)-(6.85).

On the discrete loop PPA and ST are the worst over the nominal plant, every
vertex of the parameter box and the payload (:mod:`.specs`, "Robust test
signals"), and the LP is the multi-model LP of :mod:`.multimodel` (the
continuous diagnostic keeps (6.6), :mod:`.lp`). The encoder's reading error
can enter PPA and ST as κ times its deviation (``kappa``, :mod:`.noise`;
default :data:`DEFAULT_KAPPA`). The samples' history and what each design
meets, measured: docs/controllers.md, "cs", and docs/departures.md §6.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from prr_dyn.errors import InputValueError

from ..base import DEFAULT_VELOCITY_CUTOFF_HZ
from . import inputs as inputs_mod
from . import lp, multimodel, noise, specs, sync_error
from .samples import SampleController, T_star
from .youla import Combination, combine

#: (name, ω rad/s, ζ) of the continuous (diagnostic) design's samples.
DEFAULT_SAMPLES = (("H1", 60.0, 0.7), ("H2", 60.0, 1.0), ("H3", 100.0, 0.4))
#: (name, ω rad/s, ζ) of the discrete design's samples: the result of
#: :func:`.search.search_samples` on the 1 kHz loop (module docstring).
DISCRETE_SAMPLES = (("H1", 30.0, 3.0), ("H2", 250.0, 0.5), ("H3", 300.0, 2.0))
DEFAULT_SIGMA = sync_error.SIGMA_THESIS
DEFAULT_PPA_BOUND = inputs_mod.THESIS_PPA_BOUND      # %
DEFAULT_BAND = inputs_mod.THESIS_BAND                # m
DEFAULT_SETTLE_AFTER = inputs_mod.THESIS_SETTLE_AFTER  # s after the end of the motion
#: The multiple κ of the encoder's deviation in PPA and ST (:mod:`.noise`):
#: 0, the encoder left out (docs/departures.md §6, "The encoder in the design").
DEFAULT_KAPPA = 0.0


@dataclass
class Design:
    """Samples, the specification problem, Φ (specs × samples), Ψ, the LP
    result, the combination and the specification values of every loop;
    ``discrete``: designed on the 1 kHz loop (else the continuous diagnostic);
    ``inputs``: the :class:`~.inputs.CSDesignInputs` it was made from;
    ``compromise``: the LP is infeasible and ``combination`` is the
    maximin-slack λ's (the specifications are not guaranteed, and are
    reported as measured)."""
    rho: np.ndarray
    sigma: float
    coupling: np.ndarray
    samples: tuple
    problem: specs.SpecProblem
    Phi: np.ndarray
    Psi: np.ndarray
    lp: lp.LPResult
    combination: Combination | None
    values: dict = field(default_factory=dict)      # loop name → spec values
    discrete: bool = False
    inputs: inputs_mod.CSDesignInputs | None = None
    compromise: bool = False

    @property
    def name(self) -> str:
        return "discrete" if self.discrete else "continuous"

    def table(self) -> dict:
        """{loop: {spec: {value, bound, met}}} on the linear loop."""
        b = self.problem.bounds
        out = {}
        for name, v in self.values.items():
            out[name] = {k: {"value": v[k], "bound": b[k], "met": bool(v[k] <= b[k])}
                         for k in specs.SPEC_NAMES}
            out[name]["settling_time_s"] = v["settling_time_s"]
            out[name]["R_dB"] = v["R_dB"]
        return out


def make_samples(coupling, table=DEFAULT_SAMPLES):
    return tuple(SampleController(name, w * w, 2 * z * w, coupling) for name, w, z in table)


def estimator_alpha(dt: float) -> float:
    """The pole α = exp(−2π f_c Δt) of the controllers' velocity estimator
    (:class:`prr_dyn.control.base.VelocityEstimator`, default cut-off)."""
    return float(np.exp(-2.0 * np.pi * DEFAULT_VELOCITY_CUTOFF_HZ * dt))


#: The bounds' keys in :attr:`~.inputs.CSDesignInputs.scaling`.
_SCALING_KEYS = {"ppa_bound": "PPA", "band": "ST_band", "settle_after": "ST_time", "r_bound": "R"}


def resolve_inputs(setup, *, inputs=None, design_inputs=None, ppa_bound=None, band=None,
                   settle_after=None, box=None, r_bound=None) -> inputs_mod.CSDesignInputs:
    """The :class:`~.inputs.CSDesignInputs` of ``setup`` (``mech``,
    ``experiment``, ``reference``): ``inputs`` if given, else made by the
    factory ``design_inputs``, else by the experiment's (its ``cs`` option
    ``design_inputs``), else by :func:`.inputs.generic_inputs`; the bounds
    given here (% , m, s) win over the factory's defaults, and ``box`` /
    ``r_bound`` replace the inputs' box / R bound. ``scaling`` says, for a
    bound given, whether it is the experiment file's (``controllers.cs``)."""
    exp = setup.experiment
    if inputs is None:
        factory = design_inputs
        if factory is None and exp is not None and hasattr(exp, "controller_options"):
            factory = exp.controller_options("cs").get("design_inputs")
        factory = factory or inputs_mod.generic_inputs
        inputs = factory(setup.mech, exp, setup.reference, ppa_bound=ppa_bound, band=band,
                         settle_after=settle_after)
    else:
        given = {k: v for k, v in (("ppa_bound", ppa_bound), ("band", band),
                                   ("settle_after", settle_after)) if v is not None}
        if given:
            inputs = replace(inputs, **given)
    if box is not None:
        inputs = replace(inputs, box=box)
    if r_bound is not None:
        inputs = replace(inputs, r_bound=float(r_bound))
    file_opts = exp.controllers.get("cs", {}) if exp is not None and hasattr(exp, "controllers") else {}
    scaling = dict(inputs.scaling)
    for key, value in (("ppa_bound", ppa_bound), ("band", band), ("settle_after", settle_after),
                       ("r_bound", r_bound)):
        if value is not None:
            scaling[_SCALING_KEYS[key]] = ("given (experiment file, controllers.cs)"
                                           if file_opts.get(key) == value else "given (option)")
    return replace(inputs, scaling=scaling)


def problem(setup, *, discrete: bool = True, ppa_bound: float | None = None,
            band: float | None = None, settle_after: float | None = None, box=None,
            r_bound=None, kappa: float = DEFAULT_KAPPA, sensors=None, inputs=None,
            design_inputs=None) -> specs.SpecProblem:
    """The specification problem of the design: continuous (nominal test
    signal) or the 1 kHz loop, whose PPA and ST are robust over the plants of
    :func:`.specs.box_plants` (every vertex of the inputs' box and the
    payload) and include the share of the encoders ``sensors`` (an object
    with ``resolution`` and ``noise_std``, m | rad, e.g. a
    :class:`~prr_dyn.simulation.config.SensorConfig`; needed when
    ``kappa`` > 0) at ``kappa`` times its deviation (:mod:`.noise`; 0: left
    out; a negative or non-finite ``kappa`` is an
    :class:`~prr_dyn.errors.InputValueError`). ``inputs``,
    ``design_inputs`` and the bounds: :func:`resolve_inputs`."""
    if isinstance(kappa, bool) or not isinstance(kappa, (int, float, np.floating)) \
            or not np.isfinite(kappa) or kappa < 0:
        raise InputValueError(f"kappa (the encoder share's multiple of its deviation) must be a "
                              f"finite number >= 0, got {kappa!r}")
    if kappa > 0 and discrete and sensors is None:
        raise InputValueError("kappa > 0 needs the encoders the design assumes (sensors=, e.g. "
                              "prr_dyn.simulation.config.SensorConfig())")
    inp = resolve_inputs(setup, inputs=inputs, design_inputs=design_inputs, ppa_bound=ppa_bound,
                        band=band, settle_after=settle_after, box=box, r_bound=r_bound)
    common = {"settle_after": inp.settle_after, "band": inp.band, "ppa_bound": inp.ppa_bound,
              "r_bound": inp.r_bound, "inputs": inp}
    if not discrete:
        return specs.problem_for(setup, **common)
    cases = specs.box_plants(setup.mech, inp.box, payload_pi=inp.payload_pi)
    return specs.problem_for(setup, **common, discrete=True,
                             alpha=estimator_alpha(setup.dt), cases=cases, robust=("PPA", "ST"),
                             encoder=noise.EncoderNoise.of(sensors, kappa) if kappa > 0 else None)


def design(setup, *, discrete: bool = True, samples=None, sigma: float = DEFAULT_SIGMA,
           ppa_bound: float | None = None, band: float | None = None,
           settle_after: float | None = None, box=None, r_bound=None,
           kappa: float = DEFAULT_KAPPA, sensors=None, inputs=None, design_inputs=None,
           infeasible: str = "compromise") -> Design:
    """The full design for an experiment setup (``mech``, ``experiment``,
    ``reference``, ``plant``, ``dt``; e.g.
    :func:`prr_dyn.simulation.experiment.setup`): on the 1 kHz loop
    (default) or, ``discrete=False``, the continuous diagnostic. What it
    reads of the mechanism: :func:`resolve_inputs`. ``infeasible``: what an
    infeasible LP gives, ``"compromise"`` (default) the combination of the
    LP's maximin-slack λ (its smallest relative slack is negative: some
    specification is missed, by the least relative margin the samples
    allow; ``Design.compromise``), ``"none"`` no combination."""
    if infeasible not in ("compromise", "none"):
        raise InputValueError(f"infeasible must be 'compromise' or 'none', got {infeasible!r}")
    inp = resolve_inputs(setup, inputs=inputs, design_inputs=design_inputs, ppa_bound=ppa_bound,
                        band=band, settle_after=settle_after, box=box, r_bound=r_bound)
    rho = np.asarray(inp.rho, float)
    M = sync_error.coupling_matrix(sync_error.synchronization_matrix(rho), sigma)
    if samples is None:
        samples = DISCRETE_SAMPLES if discrete else DEFAULT_SAMPLES
    samp = make_samples(M, samples)
    prob = problem(setup, discrete=discrete, kappa=kappa, sensors=sensors, inputs=inp)
    n = setup.mech.n
    plant = prob.plant(n)
    loops = [s.closed_loop(plant) for s in samp]
    unstable = [s.name for s, cl in zip(samp, loops, strict=True) if not cl.is_stable()]
    if unstable:
        raise InputValueError(
            f"cs design on {setup.mech.name}: sample(s) {', '.join(unstable)} of "
            f"{[tuple(x) for x in samples]} (name, ω rad/s, ζ) do not stabilize the "
            f"{'1 kHz' if discrete else 'continuous'} loop with the coupling of this step "
            f"(ρ = {np.round(rho, 6).tolist()} m | rad, σ = {sigma}); give other samples "
            "(the cs option samples) or a longer design step")
    errors = [prob.case_errors(cl, n) for cl in loops]
    values = {s.name: prob.evaluate(cl, n, errors=e) for s, cl, e in zip(samp, loops, errors, strict=True)}
    Phi = np.array([[values[s.name][k] for s in samp] for k in specs.SPEC_NAMES])
    Psi = np.array([prob.bounds[k] for k in specs.SPEC_NAMES])
    if discrete:
        res = multimodel.for_problem(prob, np.array(errors), [T_star(cl, n).minreal() for cl in loops],
                                     loops)
    else:
        res = lp.solve(Phi, Psi, specs.SPEC_NAMES)
    comb = None
    lam = res.lam if res.feasible else (res.best if infeasible == "compromise" else None)
    if lam is not None:
        comb = combine(samp, lam, plant=plant)
        values["combination"] = prob.evaluate(comb.closed_loop, n)
    return Design(rho, sigma, M, samp, prob, Phi, Psi, res, comb, values, bool(discrete), inp,
                  compromise=not res.feasible and comb is not None)
