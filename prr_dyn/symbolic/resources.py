"""A mechanism's symbolic and compiled functions, built once per process.

:func:`resources` is the one place that builds them for the layers above:
the controllers' model (:class:`prr_dyn.control.base.ControllerModel`), the
simulator (:mod:`prr_dyn.simulation.simulator`, which re-exports it), the
joint-space references (:mod:`prr_dyn.reference.trajectory`) and the
identification's regressors. It lives in the symbolic layer because all it
does is build symbolic-layer objects: the reduced model
(:mod:`~prr_dyn.symbolic.reduced`), its compiled library
(:func:`~prr_dyn.symbolic.export.load_compiled`) and the plant step
(:mod:`~prr_dyn.symbolic.step`), compiled and cached on disk by the one
compile path (:func:`prr_dyn.symbolic.build.load_library`).
"""
from __future__ import annotations

import os
import weakref
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from . import export, reduced, step

if TYPE_CHECKING:
    from prr_dyn.model.mechanism import Mechanism

__all__ = ["Resources", "resources", "OPT_IN_FLAGS", "opt_in_flags"]

#: Flags of every per-sample library (the compiled loops of
#: :mod:`prr_dyn.simulation.loop`, the plant step) when ``$PRR_DYN_O1`` is
#: set (any non-empty value; separate cache entries). Measured with
#: ``scripts/bench_loop.py``: docs/architecture.md, "Where a compiled
#: sample's time goes".
OPT_IN_FLAGS = ("-fPIC", "-O1")


def opt_in_flags() -> tuple[str, ...] | None:
    """:data:`OPT_IN_FLAGS` if ``$PRR_DYN_O1`` is set, else None (the
    compile path's size policy, :func:`prr_dyn.symbolic.build.optimization_flags`)."""
    return OPT_IN_FLAGS if os.environ.get("PRR_DYN_O1") else None


@dataclass
class Resources:
    """Symbolic and compiled functions of one mechanism: ``funcs``
    (:class:`~prr_dyn.symbolic.reduced.ReducedFunctions`), ``compiled``
    (:class:`~prr_dyn.symbolic.fast.Compiled`: closure, hcg, Y, ...),
    ``step`` (:class:`~prr_dyn.symbolic.fast.Compiled`: step, task, plant_fd,
    model; its ``step`` for plants without calibration errors, γ = 0).
    :meth:`step_for` gives the step library of a plant's γ."""
    funcs: Any
    compiled: Any
    step: Any
    mech: Any = None
    geometry_step: Any = None

    def step_for(self, geometry: Any) -> Any:
        """The step library for calibration errors ``geometry`` (γ): ``step``
        if γ = 0, else the variant whose ``step`` models γ (built on first
        use: a plant with calibration errors pays its compile then)."""
        import numpy as np
        if not np.any(np.asarray(geometry, float)):
            return self.step
        if self.geometry_step is None:
            self.geometry_step = step.load_step(self.mech, self.funcs, substeps=self.step.substeps,
                                                flags=opt_in_flags(), geometry=True)
        return self.geometry_step


_RESOURCES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def resources(mech: Mechanism, substeps: int | None = None) -> Resources:
    """The :class:`Resources` of ``mech``, built (and compiled, cached on
    disk) on first use and kept for the mechanism's lifetime."""
    substeps = step.DEFAULT_SUBSTEPS if substeps is None else substeps
    per = _RESOURCES.setdefault(mech, {})
    if substeps not in per:
        base = next(iter(per.values()), None)
        funcs = base.funcs if base else reduced.reduced_functions(mech)
        compiled = base.compiled if base else export.load_compiled(mech, funcs=funcs)
        per[substeps] = Resources(funcs, compiled, step.load_step(mech, funcs, substeps=substeps,
                                                                  flags=opt_in_flags(), geometry=False),
                                  mech)
    return per[substeps]
