"""Controller registry: name → factory, used by ``prr-dyn run --controller NAME``.

A factory is ``make(context: ControllerContext, **options) -> Controller``
(:mod:`prr_dyn.control.base`). Entries are "module:function" strings,
imported on first use, so that adding a controller is one line here (or a
call of :func:`register` from anywhere) and a controller module that fails
to import does not break the others.

Gains come in layers (:func:`layered_options`), and every controller built
by :func:`make` says which one its gains came from (``gain_source``, in the
run's JSON and table):

1. ``experiment`` / ``tuned``: the experiment's ``controllers`` entry (an
   experiment file's: ``experiment``; the thesis's presets': ``tuned``);
   on a plant profile other than ``ideal`` the experiment's options tuned
   on that profile (``plant_controllers``, source ``tuned``) replace its
   gains; without them the ideal plant's gains (or the rule) are used and
   ``gain_note`` says so;
2. ``set``: the caller's options (``--set``, ``controller_options``, a
   sweep's), each over the experiment's option of the same name; the run's
   ``gain_source`` is ``set`` when they name a gain (:data:`GAIN_OPTIONS`),
   and ``gain_sources`` gives the source of each gain option (e.g.
   ``kp`` set, ``bandwidth`` tuned: the PID's K_i, K_d from the tuned ω);
3. ``rule``: no layer names a gain: the controller computes its bandwidth
   from the mechanism (:mod:`prr_dyn.control.gain_rule`); ``design`` for a
   controller whose gains are its design's (``gain_origin``: cs, the ch. 6
   convex design on this mechanism).

The built-in controllers' options are typed: each factory maps them onto
its frozen options dataclass (:func:`options`, :mod:`prr_dyn.control.options`),
so an unknown or ill-typed option, from ``--set``, an experiment file or a
sweep, is an :class:`InputValueError` naming it.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from prr_dyn.errors import InputValueError

if TYPE_CHECKING:
    from prr_dyn.control.base import Controller, ControllerContext

#: A factory: ``make(context, **options) -> Controller``, or its "module:function".
Factory = str | Callable[..., "Controller"]

__all__ = ["CONTROLLERS", "GAIN_OPTIONS", "GAIN_SOURCES", "register", "make", "names", "describe",
           "layered_options", "options", "option_names"]

#: Options that set a controller's gains (rad/s, SI gains).
GAIN_OPTIONS = ("bandwidth", "kp", "ki", "kd", "kr", "ke", "lam", "gamma")
#: Where a run's gains came from (module docstring).
GAIN_SOURCES = ("experiment", "tuned", "rule", "design", "set")

#: name → ("module:function", one-line description)
CONTROLLERS: dict[str, tuple[Factory, str]] = {
    "pid": ("prr_dyn.control.pid:make", "independent-joint PID (thesis baseline)"),
    "ct": ("prr_dyn.control.computed_torque:make", "computed torque (model-based PD)"),
    "cs": ("prr_dyn.control.convex.controller:make", "convex synchronized (C-S, ch. 6)"),
    "sync": ("prr_dyn.control.synchronized:make", "synchronized control (3.10), ch. 3-4"),
    "as": ("prr_dyn.control.adaptive:make_as", "adaptive synchronized (A-S) (5.7)-(5.10), ch. 5"),
    "adaptive": ("prr_dyn.control.adaptive:make_adaptive", "adaptive control, (5.7)-(5.10) with Γ = 0"),
}


def register(name: str, factory: Factory, description: str = "") -> None:
    """Add (or replace) a controller.

    Parameters
    ----------
    name : str
        Registry name (``prr-dyn run --controller NAME``).
    factory : callable or str
        ``make(context, **options) -> Controller``, or its "module:function".
    description : str, optional
        One line for ``prr-dyn run --help`` and :func:`describe`.

    Raises
    ------
    InputValueError
        ``name`` is not a non-empty string.
    """
    if not isinstance(name, str) or not name:
        raise InputValueError(f"controller name must be a non-empty string, got {name!r}")
    CONTROLLERS[name] = (factory, description)


def names() -> list[str]:
    """The registered controller names, sorted."""
    return sorted(CONTROLLERS)


def describe() -> dict[str, str]:
    """Name → one-line description of every registered controller."""
    return {k: v[1] for k, v in sorted(CONTROLLERS.items())}


def factory(name: str) -> Callable[..., Controller]:
    """The factory of controller ``name``, imported on first use;
    :class:`InputValueError` for an unknown name."""
    if name not in CONTROLLERS:
        raise InputValueError(f"unknown controller {name!r} (known: {', '.join(names())})")
    f = CONTROLLERS[name][0]
    if isinstance(f, str):
        module, _, attr = f.partition(":")
        f = getattr(importlib.import_module(module), attr)
    return f


def _gains_of(options: dict) -> dict:
    return {k: v for k, v in options.items() if k in GAIN_OPTIONS}


def layered_options(name: str, experiment: Any = None, profile: str = "ideal",
                    options: dict | None = None) -> tuple[dict, str, dict, str | None]:
    """The options controller ``name`` runs with (module docstring).

    Parameters
    ----------
    name : str
        A registry name.
    experiment : Experiment, optional
        Its ``controllers``, ``gains_source`` and ``plant_controllers``.
    profile : str, optional
        The plant profile the controller runs on (default ``ideal``).
    options : dict, optional
        The caller's options (SI units).

    Returns
    -------
    tuple
        (options, source of the gains: "experiment", "tuned", "set" or
        "rule", {gain option: source}, a note for the reports or None).
    """
    options = dict(options or {})
    base: dict = {}
    source, note = "rule", None
    if experiment is not None:
        base = dict(experiment.controllers.get(name, {}))
        if _gains_of(base):
            source = getattr(experiment, "gains_source", "experiment")
        if profile != "ideal":
            tuned = getattr(experiment, "plant_controllers", {}).get(profile, {}).get(name)
            if tuned:
                base = {k: v for k, v in base.items() if k not in GAIN_OPTIONS} | dict(tuned)
                source = "tuned"
            elif not _gains_of(options):
                using = (f"its {source} gains for the ideal plant" if _gains_of(base)
                         else "the gain rule's, from this mechanism")
                note = (f"plant {profile!r}: {experiment.name} has no gains of {name} tuned on "
                        f"this plant; using {using}")
    sources = {k: source for k in _gains_of(base)} | {k: "set" for k in _gains_of(options)}
    if _gains_of(options):
        source = "set"
    return {**base, **options}, source, sources, note


def options(name: str, mapping: dict | None = None) -> Any:
    """The options dataclass of controller ``name`` from ``mapping``
    (:func:`prr_dyn.control.options.parse`: an unknown or ill-typed option
    is an :class:`InputValueError` naming it and listing the known ones),
    or ``mapping`` itself (a dict) for a controller without one (a
    registered factory with no ``options_class``)."""
    from prr_dyn.control.options import parse
    cls = getattr(factory(name), "options_class", None)
    return dict(mapping or {}) if cls is None else parse(cls, mapping, name)


def option_names(name: str) -> list | None:
    """The option names of controller ``name`` (its options dataclass's
    fields), or None for a controller without a dataclass."""
    cls = getattr(factory(name), "options_class", None)
    return None if cls is None else cls.names()


def make(name: str, context: ControllerContext, **options: Any) -> Controller:
    """A new controller.

    Parameters
    ----------
    name : str
        A registry name (:data:`CONTROLLERS`): "pid", "ct", "sync", "as",
        "adaptive", "cs"; docs/controllers.md describes each law and its
        options.
    context : ControllerContext
        Mechanism, controller model, sample period Δt (s), force limits
        (N | N·m), experiment and reference.
    **options
        The law's options (gains, bandwidths, ...), in SI units, over the
        experiment's (:func:`layered_options`, with ``context.experiment``
        and ``context.plant_profile``).

    Returns
    -------
    Controller
        A discrete-time controller: ``reset(t0, y0, ref0)``, then
        ``step(t, y, ref) -> τ`` (N | N·m) per sample; ``gain_source``,
        ``gain_sources`` and ``gain_note`` say where its gains came from.

    Raises
    ------
    InputValueError
        An unknown name, an unknown option or an option with a bad value.
    """
    f = factory(name)
    merged, source, sources, note = layered_options(name, context.experiment, context.plant_profile,
                                                    options)
    try:
        ctrl = f(context, **merged)
    except TypeError as exc:
        raise InputValueError(f"controller {name!r}: bad options {sorted(merged)}: {exc}") from None
    if getattr(ctrl, "rule", None) is not None:
        sources["bandwidth"] = "rule"
    origin = getattr(type(ctrl), "gain_origin", None)
    if origin is not None and source == "rule":       # no layer gave gains: the design's
        source = origin
    ctrl.gain_source, ctrl.gain_sources = source, sources
    rule_note = getattr(getattr(ctrl, "rule", None), "note", "")
    ctrl.gain_note = "; ".join(x for x in (note, rule_note) if x) or None
    return ctrl
