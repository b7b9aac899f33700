"""Controller registry: name → factory, used by ``prr-dyn run --controller NAME``.

A factory is ``make(context: ControllerContext, **options) -> Controller``
(:mod:`prr_dyn.control.base`). Entries are "module:function" strings,
imported on first use, so that adding a controller is one line here (or a
call of :func:`register` from anywhere) and a controller module that fails
to import does not break the others.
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

__all__ = ["CONTROLLERS", "register", "make", "names", "describe"]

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
        The law's options (gains, bandwidths, ...), in SI units.

    Returns
    -------
    Controller
        A discrete-time controller: ``reset(t0, y0, ref0)``, then
        ``step(t, y, ref) -> τ`` (N | N·m) per sample.

    Raises
    ------
    InputValueError
        An unknown name, an unknown option or an option with a bad value.
    """
    f = factory(name)
    try:
        return f(context, **options)
    except TypeError as exc:
        raise InputValueError(f"controller {name!r}: bad options {sorted(options)}: {exc}") from None
