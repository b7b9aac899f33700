"""Compiled sample laws of the built-in controllers (CasADi functions).

``law_for(controller)`` gives the :class:`~.common.Law` of a built-in
controller object — pid, ct, sync, as, adaptive, cs — or None for any other
(a user's own controller runs through the Python loop). The law is built
from the controller's options and the same symbolic model functions as its
Python reference (:mod:`prr_dyn.symbolic.reduced`, :mod:`prr_dyn.symbolic.step`)
and cached per mechanism and structure; its parameters are read from the
object each time (:meth:`~.common.Law.params_of`), so one law serves every
gain of a sweep.
"""
from __future__ import annotations

import weakref

from .common import Law, build_law, reference_rows

__all__ = ["Law", "law_for", "spec_for", "unsupported", "reference_rows"]

_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _spec(controller):
    """The :class:`~.common.LawSpec` of a built-in controller class, or None. Only
    the built-in classes themselves qualify: a subclass may change any step
    of the sample (``compute``, ``errors``, ``feedback``, ...) and runs
    through the Python loop."""
    from prr_dyn.control.adaptive import Adaptive, AdaptiveSynchronized
    from prr_dyn.control.computed_torque import ComputedTorque
    from prr_dyn.control.convex.controller import CSController
    from prr_dyn.control.pid import PID
    from prr_dyn.control.synchronized import Synchronized

    from .adaptive import AdaptiveLaw
    from .cs import ConvexLaw
    from .pid import ComputedTorqueLaw, PIDLaw
    from .sync import SynchronizedLaw
    table = {PID: PIDLaw, ComputedTorque: ComputedTorqueLaw, Synchronized: SynchronizedLaw,
             AdaptiveSynchronized: AdaptiveLaw, Adaptive: AdaptiveLaw, CSController: ConvexLaw}
    spec = table.get(type(controller))
    return spec() if spec is not None else None


def spec_for(controller):
    """The :class:`~.common.LawSpec` of a built-in controller whose law
    follows it exactly here (:func:`unsupported` is None), or None."""
    return _spec(controller) if unsupported(controller) is None else None


def unsupported(controller):
    """Why a built-in controller has no compiled law here, or None: the
    compiled laws and loop carry q as a vector of nv coordinates (nq = nv:
    no ball, free or continuous joints), and a law may not express every option
    (:meth:`~.common.LawSpec.unsupported`, e.g. A-S's projection onto
    the physically consistent set of full inertial bodies)."""
    spec = _spec(controller)
    if spec is None:
        return "not a built-in controller class"
    model = controller.context.mech.model
    if model.nq != model.nv:
        return (f"{controller.context.mech.name}: nq = {model.nq} != nv = {model.nv} (ball, free or "
                "continuous joints); the compiled loop needs nq = nv")
    return spec.unsupported(controller)


def law_for(controller, res=None):
    """The compiled-law description of ``controller`` (built once per
    mechanism and structure), or None if it has none."""
    spec = spec_for(controller)
    if spec is None:
        return None
    res = res or controller.model.res
    mech = controller.context.mech
    probe = build_key(spec, controller)
    per = _CACHE.setdefault(mech, {})
    if probe not in per:
        per[probe] = build_law(spec, controller, res)
    return per[probe]


def build_key(spec, controller) -> tuple:
    mech = controller.context.mech
    return (spec.name, mech.n, mech.model.nv, len(mech.task_coordinates)) + tuple(spec.key(controller))
