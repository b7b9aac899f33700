"""The ch. 6.4 design on the ``ch6-step`` experiment: three synchronized PD
samples, the specifications, the LP and the combined controller.

Gains (SI; docs/departures.md §7: the printed K_p = 2.0, 1.8, 3.2 and
K_d = 0.016, 0.012, 0.012 are in the units of the laboratory's software and
give settling times of minutes in SI). K_p = ω², K_d = 2ζω (1/s², 1/s) on the
feedback-linearized double integrator (6.22), chosen by a small search
(ω ∈ {30 … 100} rad/s, ζ ∈ {0.15 … 2}) for three samples that each meet at
least one specification, none all, and whose LP has the largest smallest
slack with every λᵢ > 0 (as in the thesis, where each sample contributes):

=======  ========  =======  =====  ==================================
sample   ω rad/s   ζ        role
=======  ========  =======  =====  ==================================
H1       60        0.7      well damped: robust, settles, path error too large
H2       60        1.0      over-damped: most robust, slow tail
H3       100       0.4      stiff, under-damped: accurate and fast, not robust
=======  ========  =======  =====  ==================================

Specifications (bounds are choices; the thesis's 1.8 %, 0.14 s, 1 dB belong
to its hardware and its non-SI gains):

* PPA ≤ 0.05 % of the 30 mm step (15 µm);
* ST: ‖Δx‖ ≤ 5 µm (about three encoder counts of 1.5 µm) from 30 ms after the
  end of the motion on;
* R: ‖T*‖∞ ≤ 1/M* with M* from :class:`~.specs.ParameterBox` (6.84)-(6.85).

Read with care: on the continuous linear loop alone a single stiff,
well-damped PD meets all three (the specifications above do not penalize
bandwidth); the conflict the thesis exploited comes from what the linear
loop leaves out (sampling, velocity estimation, encoder noise, force
limits). The samples are chosen, as in the thesis, so that each meets only
some specifications.

Measured on the 1 kHz nonlinear run (``prr-dyn run ch6-step --controller
cs``; the controller feeds forward the held-interval mean acceleration and
differences the error, as the base class advises): ST is what the
continuous linear loop predicts to ≤ 0.6 µm, and the combination meets ST
(2.8 µm) and R; PPA rises by ≈ 0.03 % on every loop (combination 0.074 %,
samples 0.054-0.091 %), a transient of the first 2 ms acceleration pulse
that acts before feedback can, so the combination misses the 0.05 % PPA
bound on the run by 1.5×. The sampled-data linear loop
(:func:`.specs.sampled_data_values`) reproduces the run to ≤ 0.7 % (PPA) and
≤ 0.3 µm (ST); a design that meets PPA on the run needs the LP on those
sampled-data loops (the Youla combination on the discrete loop), not done
here. (With ``ReferenceSample.ddq`` fed forward, one sample late, and the
velocity error v̂ − q̇^d, every loop was at PPA ≈ 0.47 %, ST 31-100 µm.)
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import lp, specs, sync_error
from .samples import SampleController
from .youla import Combination, combine

#: (name, ω rad/s, ζ) of the default samples.
DEFAULT_SAMPLES = (("H1", 60.0, 0.7), ("H2", 60.0, 1.0), ("H3", 100.0, 0.4))
DEFAULT_SIGMA = sync_error.SIGMA_THESIS
DEFAULT_PPA_BOUND = 0.05      # %
DEFAULT_BAND = 5e-6           # m
DEFAULT_SETTLE_AFTER = 0.03   # s after the end of the motion


@dataclass
class Design:
    """Samples, the specification problem, Φ (specs × samples), Ψ, the LP
    result, the combination and the specification values of every loop."""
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


def design(setup, *, samples=DEFAULT_SAMPLES, sigma: float = DEFAULT_SIGMA,
           ppa_bound: float = DEFAULT_PPA_BOUND, band: float = DEFAULT_BAND,
           settle_after: float = DEFAULT_SETTLE_AFTER, box=None, r_bound=None) -> Design:
    """The full design for an experiment setup (:func:`prr_dyn.thesis.experiments.setup`)."""
    from prr_dyn.thesis import prr
    exp = setup.experiment
    geom = prr.geometry(setup.mech)
    rho = sync_error.joint_travel(geom, exp.vertices[0], exp.vertices[-1])
    M = sync_error.coupling_matrix(sync_error.synchronization_matrix(rho), sigma)
    samp = make_samples(M, samples)
    prob = specs.problem_for(setup, settle_after=settle_after, band=band, ppa_bound=ppa_bound,
                             box=box, r_bound=r_bound)
    n = setup.mech.n
    values = {s.name: prob.evaluate(s.closed_loop(), n) for s in samp}
    Phi = np.array([[values[s.name][k] for s in samp] for k in specs.SPEC_NAMES])
    Psi = np.array([prob.bounds[k] for k in specs.SPEC_NAMES])
    res = lp.solve(Phi, Psi, specs.SPEC_NAMES)
    comb = None
    if res.feasible:
        comb = combine(samp, res.lam)
        values["combination"] = prob.evaluate(comb.closed_loop, n)
    return Design(rho, sigma, M, samp, prob, Phi, Psi, res, comb, values)
