"""Typed options of the built-in controllers: one frozen, validated
dataclass per controller (``PIDOptions`` in :mod:`prr_dyn.control.pid`,
``ComputedTorqueOptions``, ``SynchronizedOptions``, ``AdaptiveOptions``),
whose fields are the controller's option names (units in each field's
docstring and ``unit``), and one function that maps a mapping of
options (``--set``, an experiment file's ``controllers:`` entry, a sweep's
``gains``, ``controller_options``) onto it: :func:`parse`.

An unknown field, or a value of the wrong kind (a string for a number, a
list for a choice, ...), is an :class:`~prr_dyn.errors.InputValueError`
that names the field and lists the known ones. Ranges (ω > 0, gains ≥ 0,
0 < c < k₀, ...) stay the controllers' checks, with their own messages.
Each controller's registry factory ``make(context, **options)`` builds
the dataclass with :func:`parse` and the controller from it (its
``from_options(context, options)``), so :func:`prr_dyn.control.registry.make`
validates every option, wherever it came from.
"""
from __future__ import annotations

import dataclasses
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from prr_dyn.errors import InputValueError

from .base import DEFAULT_VELOCITY_CUTOFF_HZ

__all__ = ["ControllerOptions", "option", "parse"]


def _number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _numbers(v: Any) -> bool:
    """A number, or a (nested) sequence / array of numbers."""
    if _number(v):
        return True
    if isinstance(v, (str, bytes, Mapping)) or v is None:
        return False
    try:
        a = np.asarray(v)
    except (TypeError, ValueError):          # ragged sequences
        return False
    return a.size > 0 and a.dtype.kind in "iuf"


#: kind → (test, what the message says it must be)
_KINDS = {
    "number": (_number, "a number"),
    "numbers": (_numbers, "a number or a list of numbers"),
    "bool": (lambda v: isinstance(v, (bool, np.bool_)), "true or false"),
    "int": (lambda v: isinstance(v, (int, np.integer)) and not isinstance(v, bool), "an integer"),
}


def option(default: Any, kind: str, unit: str = "", choices: tuple | None = None,
           none: bool = True) -> Any:
    """A field: ``kind`` one of :data:`_KINDS` or "choice" (one of
    ``choices``) or "any" (checked by the controller); ``none``: None is
    accepted (the controller's default)."""
    return field(default=default, metadata={"kind": kind, "unit": unit, "choices": choices,
                                            "none": none})


@dataclass(frozen=True)
class ControllerOptions:
    """Options every built-in controller has.

    velocity_cutoff_hz : float
        Cut-off of the velocity estimators' low-pass (Hz; inf: the plain
        backward difference).
    """
    velocity_cutoff_hz: float = option(DEFAULT_VELOCITY_CUTOFF_HZ, "number", "Hz", none=False)

    #: the registry name, for messages
    controller = "controller"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            meta = f.metadata
            if value is None and meta.get("none", True):
                continue
            kind = meta.get("kind", "any")
            if kind == "any":
                continue
            if kind == "choice":
                ok = isinstance(value, (str, type(None))) and value in meta["choices"]
                what = "one of " + ", ".join(repr(c) for c in meta["choices"])
            else:
                test, what = _KINDS[kind]
                ok = test(value)
            if not ok:
                unit = f" ({meta['unit']})" if meta.get("unit") else ""
                raise InputValueError(f"{self.controller} option {f.name} must be {what}{unit}, "
                                      f"got {value!r}")

    @classmethod
    def names(cls) -> list:
        """The field names (the controller's option names), in order."""
        return [f.name for f in dataclasses.fields(cls)]

    def kwargs(self) -> dict:
        """The fields as keyword arguments of the controller's constructor
        (values not copied: a ParameterSet or a DriveFriction stays itself)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


def parse(cls: type[ControllerOptions], options: Mapping | None, controller: str) -> ControllerOptions:
    """The options dataclass ``cls`` from a mapping of option names to values.

    Parameters
    ----------
    cls : type
        A :class:`ControllerOptions` subclass.
    options : mapping or None
        {option name: value} (SI units; None: every default).
    controller : str
        The registry name, for messages.

    Returns
    -------
    ControllerOptions

    Raises
    ------
    InputValueError
        An option name that is not a field (the message lists the fields),
        or a value of the wrong kind (the message names the field).
    """
    options = dict(options or {})
    known = cls.names()
    unknown = [k for k in options if k not in known]
    if unknown:
        raise InputValueError(f"controller {controller!r}: unknown option(s) {', '.join(map(repr, unknown))} "
                              f"(known: {', '.join(known)})")
    try:
        obj = cls(**options)
    except InputValueError as exc:
        raise InputValueError(str(exc).replace(f"{cls.controller} option", f"{controller} option", 1)) from None
    return obj
