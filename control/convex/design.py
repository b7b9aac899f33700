"""The ch. 6.4 design on the ``ch6-step`` experiment: three synchronized PD
samples, the specifications, the LP and the combined controller, built on
the loop that runs (the 1 kHz discrete loop of :mod:`.sampled`, default) or,
as a diagnostic, on the continuous loop of :mod:`.samples`.

Gains (SI; docs/departures.md §7: the printed K_p = 2.0, 1.8, 3.2 and
K_d = 0.016, 0.012, 0.012 are in the units of the laboratory's software and
give settling times of minutes in SI). K_p = ω², K_d = 2ζω (1/s², 1/s) on the
feedback-linearized double integrator (6.22), chosen by the rule of
:func:`.search.search_samples` (a grid of ω, ζ; three samples that each meet
at least one specification and none all, whose LP has the largest smallest
slack with every λᵢ ≥ 5 %), run on each design's own loop:

==========  ======  ============  =======  ====================================
design      sample  ω rad/s       ζ        misses (on its loop)
==========  ======  ============  =======  ====================================
continuous  H1      60            0.7      PPA, ST
continuous  H2      60            1.0      PPA, ST
continuous  H3      100           0.4      R
discrete    H1      30            3.0      PPA, ST (robust)
discrete    H2      250           0.5      PPA (robust), R
discrete    H3      300           2.0      PPA (robust), R
==========  ======  ============  =======  ====================================

(the continuous samples are those of the earlier search on ω ≤ 100 rad/s,
whose ζ grid was not recorded: re-run on :data:`.search.OMEGAS_CONTINUOUS`
× :data:`.search.ZETAS` the rule picks (60, 0.5), (80, 2.0), (100, 0.3);
they are kept unchanged as the diagnostic. The discrete search runs on
:data:`.search.OMEGAS_DISCRETE` × :data:`.search.ZETAS_DISCRETE`, ω up to
300 rad/s, ζ up to 3.)

Specifications (bounds are choices; the thesis's 1.8 %, 0.14 s, 1 dB belong
to its hardware and its non-SI gains):

* PPA ≤ 0.05 % of the 30 mm step (15 µm);
* ST: ‖Δx‖ ≤ 5 µm (about three encoder counts of 1.5 µm) from 30 ms after the
  end of the motion on;
* R: ‖T*‖∞ ≤ 1/M* with M* from :class:`~.specs.ParameterBox` (6.84)-(6.85).

On the discrete loop PPA and ST are the worst over the nominal plant, every
vertex of the parameter box and the payload (:mod:`.specs`, "Robust test
signals"), and the LP is the multi-model LP of :mod:`.multimodel` (the
continuous diagnostic keeps (6.6), :mod:`.lp`).

Measured (``prr-dyn run ch6-step --controller cs --json``): the continuous
design meets all three on its linear loop, but on the 1 kHz run its
combination has PPA 0.074 % (the sampled-data loop it leaves out, the
zero-order hold, held feed-forward and estimator lag, predicts 0.074 %).
The discrete design, λ = (0.052, 0.672, 0.277), meets PPA (0.0490 % linear
over the box, 0.0440 % nominal run), ST (3.8 µm linear over the box, 2.9 µm
run) and R (1.583 ≤ 1.639); every sample misses one on the 1 kHz loop. Its
runs over the box: :mod:`.robustness`.

The encoder. :mod:`.noise` puts the encoder's reading error into the
1 kHz loop (an input at the measurement) and into PPA and ST as κ times its
deviation (``kappa``; convex, imposed by the multi-model LP's cuts). With
these samples the LP is feasible up to κ = 0.566 (the combination's
deviation is 0.54 µm, 3.6 % of the 15 µm PPA bound, against a slack of
2.0 %), and no triple of the search admits κ = 1 (900 s of the rule with
κ = 1: none feasible). At κ = 0.5 the runs over the box are no better than
at κ = 0 (PPA missed in 21 of 170 runs over 10 seeds at both; ``python
scripts/cs_noise.py``): the encoder's realized share varies from seed to
seed by more than the design can move, and the heaviest half-inertia vertex
misses PPA with exact encoders too (0.0507 %, the second-order term the
test signals leave out). The design therefore keeps κ = 0
(:data:`DEFAULT_KAPPA`); the encoder's deviation is reported with every
loop's sampled-data values.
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
#: 0, the encoder left out (module docstring, "The encoder").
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
    values = {s.name: prob.evaluate(cl, n, errors=e) for s, cl, e in zip(samp, loops, errors)}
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
