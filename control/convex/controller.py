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
design does not change. What the design reads of the mechanism and the
experiment is a :class:`~.inputs.CSDesignInputs` (:mod:`.design`); a
mechanism outside the design's scope is a
:class:`~prr_dyn.errors.ControllerScopeError` (:func:`.inputs.check_scope`).
After a run, the runner adds ``specs`` to its summary
(:mod:`prr_dyn.simulation.cs_report`, above this layer: it simulates the
samples and the box): each specification's value, bound and whether it is
met, on the design's linear loop and in the nonlinear run
(docs/controllers.md, "cs").
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

from ..base import ControllerContext, feedforward_friction
from ..laws.controller import LawController
from ..laws.cs import ConvexLaw
from . import design as design_mod
from .inputs import check_scope
from .mismatch import Dynamics, PlantParameters

__all__ = ["CSController", "DesignSetup", "make"]

_DESIGNS = {}

#: The keyword options of :func:`.design.design` a CSController passes on.
DESIGN_OPTIONS = frozenset({"samples", "sigma", "ppa_bound", "band", "settle_after", "box", "r_bound",
                            "kappa", "sensors", "inputs", "design_inputs", "infeasible"})


@dataclass(frozen=True)
class DesignSetup:
    """What :func:`.design.design` reads of a run: the mechanism, the
    experiment, its reference, the nominal plant (:class:`.mismatch.PlantParameters`)
    and Δt (s)."""
    mech: object
    experiment: object
    reference: object
    plant: object
    dt: float


def _key(value):
    """``value`` if hashable, else its identity (a box holding arrays)."""
    try:
        hash(value)
    except TypeError:
        return ("id", id(value))
    return value


def _design_for(context: ControllerContext, **kw):
    """The design of the context's experiment (cached per experiment and options)."""
    exp, ref = context.experiment, context.reference
    check_scope(context.mech)
    if exp is None or ref is None:
        raise InputValueError("the cs controller needs an experiment and its reference "
                              "(rho of (6.11) and the specifications come from them)")
    key = (exp.name, id(context.mech), id(ref), context.dt,
           tuple(sorted((k, _key(v)) for k, v in kw.items())))
    if key not in _DESIGNS:
        Dynamics.use(context.mech, context.model.res)   # no second ControllerModel (mismatch.Dynamics)
        st = DesignSetup(context.mech, exp, ref, PlantParameters.default(context.mech), context.dt)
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
        An unknown ``design`` or ``sample``, infeasible specifications with
        ``infeasible="none"`` (the default runs the LP's maximin-slack
        compromise and the report says so), or no friction to feed forward.
    ControllerScopeError
        A mechanism the ch. 6 design does not cover (:func:`.inputs.check_scope`).
    """
    name = "cs"
    law_spec = ConvexLaw
    #: the run's ``gain_source``: K̄*_d is the ch. 6 design's on this mechanism
    #: (its samples, their LP's λ), not a bandwidth rule
    gain_origin = "design"

    def __init__(self, context: ControllerContext, *, sample: str | None = None,
                 design: str = "discrete", with_summary: bool = True, friction_feedforward=False,
                 **design_options):
        super().__init__(context)
        #: the drive friction fed forward (a DriveFriction) or None
        self.friction = feedforward_friction(context, friction_feedforward)
        if design not in ("discrete", "continuous"):
            raise InputValueError(f"design must be 'discrete' or 'continuous', got {design!r}")
        self.design_kind = design
        unknown = sorted(set(design_options) - DESIGN_OPTIONS)
        if unknown:
            raise InputValueError(f"cs: unknown option(s) {', '.join(unknown)} (the controller's: sample, "
                                  f"design, with_summary, friction_feedforward; the design's: "
                                  f"{', '.join(sorted(DESIGN_OPTIONS))})")
        #: the options of :func:`.design.design` this controller was made with
        self.design_options = dict(design_options)
        self.design = _design_for(context, discrete=design == "discrete", **design_options)
        self.sample = sample
        self.with_summary = with_summary
        d = self.design
        if sample is None:
            if d.combination is None:       # infeasible="none"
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
        #: the run's report, built once (:mod:`prr_dyn.simulation.cs_report`)
        self._summary = None

    def gains(self) -> dict:
        d = self.design
        out = {"sigma_m": d.sigma, "rho_m": d.rho.tolist(), "lp_feasible": bool(d.lp.feasible),
               "samples": {s.name: {"kp_per_s2": s.kp.tolist(), "kd_per_s": s.kd.tolist()}
                           for s in d.samples},
               "controller_order": int(self.Kd.nx), "design": self.design_kind,
               "discretization": "none (designed at 1 kHz)" if self.design.discrete else "tustin"}
        if self.sample is None:
            out["lambda"] = (d.lp.lam if d.lp.feasible else d.lp.best).tolist()
        else:
            out["sample"] = self.sample
        return out

    def other_design(self) -> design_mod.Design:
        """The design of the other kind (continuous for the discrete, and the
        converse) with the same options, for the run's report."""
        other = self.design_kind != "discrete"
        return _design_for(self.context, discrete=other, **self.design_options)


def make(context: ControllerContext, **options) -> CSController:
    """Registry factory: ``CSController(context, **options)``."""
    return CSController(context, **options)
