"""The sample laws of the built-in controllers: each law defined once, as a CasADi function.

``law_for(controller)`` gives the :class:`~.common.Law` of a built-in
controller object — pid, ct, sync, as, adaptive, cs, each a
:class:`~.controller.LawController` — or None for any other (a user's own
controller runs through the Python loop with its own ``step``). The law is
built from the controller's options and the symbolic model functions
(:mod:`prr_dyn.symbolic.reduced`, :mod:`prr_dyn.symbolic.step`) and cached
per mechanism and structure; its parameters are read from the object each
time (:meth:`~.common.Law.params_of`), so one law serves every gain of a
sweep. The same function runs sample by sample in the Python loop
(:meth:`~.controller.LawController.step`), inside the compiled loop and as
exported C.
"""
from __future__ import annotations

import weakref

from .common import Law, build_law, reference_rows

__all__ = ["Law", "law_for", "spec_for", "unsupported", "uncompiled", "reference_rows"]

_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _spec(controller):
    """The :class:`~.common.LawSpec` of a built-in controller (a
    :class:`~.controller.LawController`: its class names its ``law_spec``),
    or None. A subclass that overrides ``step`` defines its own sample and
    runs through the Python loop."""
    if not isinstance(controller, LawController) or type(controller).step is not LawController.step:
        return None
    spec = type(controller).law_spec
    return spec() if spec is not None else None


def spec_for(controller):
    """The :class:`~.common.LawSpec` of a built-in controller whose law
    follows its options (:func:`unsupported` is None), or None."""
    return _spec(controller) if unsupported(controller) is None else None


def unsupported(controller):
    """Why a controller has no law, or None: not a built-in controller, or
    an option the law cannot express (:meth:`~.common.LawSpec.unsupported`).
    A built-in controller raises it as an
    :class:`~prr_dyn.errors.InputValueError` when first reset."""
    spec = _spec(controller)
    if spec is None:
        return "not a built-in controller class"
    return spec.unsupported(controller)


def uncompiled(controller):
    """Why a built-in controller's law is not compiled into the simulation
    loop, or None: the compiled loop carries q as a vector of nv coordinates
    (a mechanism with nq != nv, e.g. a ball joint's quaternion, runs the
    Python loop), or :meth:`~.common.LawSpec.uncompiled` (e.g. an A-S
    parameter set too large to compile in the build budget). The law then
    runs sample by sample through the Python loop, evaluated by CasADi."""
    spec = spec_for(controller)
    if spec is None:
        return unsupported(controller)
    model = controller.context.mech.model
    if model.nq != model.nv:
        return (f"{controller.context.mech.name}: nq = {model.nq} != nv = {model.nv} (ball "
                "joints); the compiled loop needs nq = nv")
    return spec.uncompiled(controller)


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


from .controller import LawController  # noqa: E402  (it imports law_for from here)

__all__ += ["LawController"]
