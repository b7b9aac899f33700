"""Controller registry: name → factory, used by ``prr-dyn run --controller NAME``.

A factory is ``make(context: ControllerContext, **options) -> Controller``
(:mod:`prr_dyn.control.base`). Entries are "module:function" strings,
imported on first use, so that adding a controller is one line here (or a
call of :func:`register` from anywhere) and a controller module that fails
to import does not break the others.
"""
from __future__ import annotations

import importlib

from prr_dyn.errors import InputValueError

__all__ = ["CONTROLLERS", "register", "make", "names", "describe"]

#: name → ("module:function", one-line description)
CONTROLLERS = {
    "pid": ("prr_dyn.control.pid:make", "independent-joint PID (thesis baseline)"),
    "ct": ("prr_dyn.control.computed_torque:make", "computed torque (model-based PD)"),
    "cs": ("prr_dyn.control.convex.controller:make", "convex synchronized (C-S, ch. 6)"),
    "sync": ("prr_dyn.control.synchronized:make", "synchronized control (3.10), ch. 3-4"),
    "as": ("prr_dyn.control.adaptive:make_as", "adaptive synchronized (A-S) (5.7)-(5.10), ch. 5"),
    "adaptive": ("prr_dyn.control.adaptive:make_adaptive", "adaptive control, (5.7)-(5.10) with Γ = 0"),
}


def register(name: str, factory, description: str = "") -> None:
    """Add (or replace) a controller: ``factory`` a callable or "module:function"."""
    if not isinstance(name, str) or not name:
        raise InputValueError(f"controller name must be a non-empty string, got {name!r}")
    CONTROLLERS[name] = (factory, description)


def names() -> list:
    return sorted(CONTROLLERS)


def describe() -> dict:
    return {k: v[1] for k, v in sorted(CONTROLLERS.items())}


def factory(name: str):
    if name not in CONTROLLERS:
        raise InputValueError(f"unknown controller {name!r} (known: {', '.join(names())})")
    f = CONTROLLERS[name][0]
    if isinstance(f, str):
        module, _, attr = f.partition(":")
        f = getattr(importlib.import_module(module), attr)
    return f


def make(name: str, context, **options):
    """A new controller ``name`` for ``context``; :class:`InputValueError`
    for an unknown name or bad options."""
    f = factory(name)
    try:
        return f(context, **options)
    except TypeError as exc:
        raise InputValueError(f"controller {name!r}: bad options {sorted(options)}: {exc}") from None
