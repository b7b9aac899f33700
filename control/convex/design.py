"""The ch. 6.4 design on the ``ch6-step`` experiment: three synchronized PD
samples, the specifications, the LP and the combined controller, built on
the loop that runs (the 1 kHz discrete loop of :mod:`.sampled`, default) or,
as a diagnostic, on the continuous loop of :mod:`.samples`.

Sample gains (SI; docs/departures.md §7): K_p = ω², K_d = 2ζω (1/s², 1/s)
on the feedback-linearized double integrator (6.22), ω (rad/s) and ζ
(dimensionless) per sample (:data:`DISCRETE_SAMPLES`, :data:`DEFAULT_SAMPLES`
for the continuous diagnostic), chosen by the rule of
:func:`.search.search_samples` (a grid of ω, ζ; three samples that each meet
at least one specification and none all, whose LP has the largest smallest
slack with every λᵢ ≥ 5 %), run on each design's own loop.

Specifications (the bounds are choices, defaults below):

* PPA ≤ :data:`DEFAULT_PPA_BOUND` % of the 30 mm step;
* ST: ‖Δx‖ ≤ :data:`DEFAULT_BAND` m from :data:`DEFAULT_SETTLE_AFTER` s
  after the end of the motion on;
* R: ‖T*‖∞ ≤ 1/M* with M* from :class:`~.specs.ParameterBox` (6.84)-(6.85).

On the discrete loop PPA and ST are the worst over the nominal plant, every
vertex of the parameter box and the payload (:mod:`.specs`, "Robust test
signals"), and the LP is the multi-model LP of :mod:`.multimodel` (the
continuous diagnostic keeps (6.6), :mod:`.lp`). The encoder's reading error
can enter PPA and ST as κ times its deviation (``kappa``, :mod:`.noise`;
default :data:`DEFAULT_KAPPA`). The samples' history and what each design
meets, measured: docs/controllers.md, "cs", and docs/departures.md §6.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from prr_dyn.errors import InputValueError

from . import lp, multimodel, noise, specs, sync_error
from .samples import SampleController, T_star
from .youla import Combination, combine

#: (name, ω rad/s, ζ) of the continuous (diagnostic) design's samples.
DEFAULT_SAMPLES = (("H1", 60.0, 0.7), ("H2", 60.0, 1.0), ("H3", 100.0, 0.4))
#: (name, ω rad/s, ζ) of the discrete design's samples: the result of
#: :func:`.search.search_samples` on the 1 kHz loop (module docstring).
DISCRETE_SAMPLES = (("H1", 30.0, 3.0), ("H2", 250.0, 0.5), ("H3", 300.0, 2.0))
DEFAULT_SIGMA = sync_error.SIGMA_THESIS
DEFAULT_PPA_BOUND = 0.05      # %
DEFAULT_BAND = 5e-6           # m
DEFAULT_SETTLE_AFTER = 0.03   # s after the end of the motion
#: The multiple κ of the encoder's deviation in PPA and ST (:mod:`.noise`):
#: 0, the encoder left out (docs/departures.md §6, "The encoder in the design").
DEFAULT_KAPPA = 0.0


@dataclass
class Design:
    """Samples, the specification problem, Φ (specs × samples), Ψ, the LP
    result, the combination and the specification values of every loop;
    ``discrete``: designed on the 1 kHz loop (else the continuous diagnostic)."""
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
    from prr_dyn.control.base import DEFAULT_VELOCITY_CUTOFF_HZ
    return float(np.exp(-2.0 * np.pi * DEFAULT_VELOCITY_CUTOFF_HZ * dt))


def problem(setup, *, discrete: bool = True, ppa_bound: float = DEFAULT_PPA_BOUND,
            band: float = DEFAULT_BAND, settle_after: float = DEFAULT_SETTLE_AFTER, box=None,
            r_bound=None, kappa: float = DEFAULT_KAPPA) -> specs.SpecProblem:
    """The specification problem of the design: continuous (nominal test
    signal) or the 1 kHz loop, whose PPA and ST are robust over the plants of
    :func:`.specs.box_plants` (every vertex of ``box`` and the payload) and
    include the share of the runs' encoders (default
    :class:`~prr_dyn.simulation.config.SensorConfig`) at ``kappa`` times its
    deviation (:mod:`.noise`; 0: left out; a negative or non-finite
    ``kappa`` is an :class:`~prr_dyn.errors.InputValueError`)."""
    if isinstance(kappa, bool) or not isinstance(kappa, (int, float, np.floating)) \
            or not np.isfinite(kappa) or kappa < 0:
        raise InputValueError(f"kappa (the encoder share's multiple of its deviation) must be a "
                              f"finite number >= 0, got {kappa!r}")
    if not discrete:
        return specs.problem_for(setup, settle_after=settle_after, band=band, ppa_bound=ppa_bound,
                                 box=box, r_bound=r_bound)
    from prr_dyn.simulation.config import SensorConfig
    from prr_dyn.thesis import experiments
    cases = specs.box_plants(setup.mech, box, payload_pi=experiments.payload_pi(setup.mech))
    return specs.problem_for(setup, settle_after=settle_after, band=band, ppa_bound=ppa_bound,
                             box=box, r_bound=r_bound, discrete=True,
                             alpha=estimator_alpha(setup.dt), cases=cases, robust=("PPA", "ST"),
                             encoder=noise.EncoderNoise.of(SensorConfig(), kappa) if kappa > 0 else None)


def design(setup, *, discrete: bool = True, samples=None, sigma: float = DEFAULT_SIGMA,
           ppa_bound: float = DEFAULT_PPA_BOUND, band: float = DEFAULT_BAND,
           settle_after: float = DEFAULT_SETTLE_AFTER, box=None, r_bound=None,
           kappa: float = DEFAULT_KAPPA) -> Design:
    """The full design for an experiment setup (:func:`prr_dyn.thesis.experiments.setup`):
    on the 1 kHz loop (default) or, ``discrete=False``, the continuous diagnostic."""
    from prr_dyn.thesis import prr
    exp = setup.experiment
    geom = prr.geometry(setup.mech)
    rho = sync_error.joint_travel(geom, exp.vertices[0], exp.vertices[-1])
    M = sync_error.coupling_matrix(sync_error.synchronization_matrix(rho), sigma)
    if samples is None:
        samples = DISCRETE_SAMPLES if discrete else DEFAULT_SAMPLES
    samp = make_samples(M, samples)
    prob = problem(setup, discrete=discrete, ppa_bound=ppa_bound, band=band,
                   settle_after=settle_after, box=box, r_bound=r_bound, kappa=kappa)
    n = setup.mech.n
    plant = prob.plant(n)
    loops = [s.closed_loop(plant) for s in samp]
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
    if res.feasible:
        comb = combine(samp, res.lam, plant=plant)
        values["combination"] = prob.evaluate(comb.closed_loop, n)
    return Design(rho, sigma, M, samp, prob, Phi, Psi, res, comb, values, bool(discrete))
