"""The base of every built-in controller: a sample law defined once.

A built-in controller (pid, ct, sync, as, adaptive, cs) is a
:class:`LawController`: its options and gains are Python attributes, and
its sample — errors, model queries, estimator update, force — is *one*
CasADi function, the law of its :class:`~.common.LawSpec`
(``law_spec``), built from those options (:func:`~prr_dyn.control.laws.law_for`).
The same function

* runs here, one sample per :meth:`LawController.step`, in the Python
  simulation loop or in a loop written by hand (evaluated by CasADi's
  virtual machine: nothing to compile);
* is inlined into the compiled simulation loop
  (:mod:`prr_dyn.simulation.loop`) and exported as C
  (:mod:`prr_dyn.control.laws.deploy`).

There is no second implementation to keep equal to it. The state after
:meth:`~LawController.reset` is the law's own ``init`` function (the same
one the exported C calls), so a run of the Python loop and of the compiled
loop start from the same vector.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from prr_dyn.errors import ClosureError, InputValueError
from prr_dyn.symbolic.fast import FastFunction

from ..base import Controller
from . import law_for, reference_rows, unsupported

if TYPE_CHECKING:
    from .common import Law

__all__ = ["LawController"]


class LawController(Controller):
    """A controller whose sample is its compiled law (module docstring).

    Subclasses set ``law_spec`` (a :class:`~.common.LawSpec` class) and
    build their options and gains in ``__init__``; they do not implement
    ``compute``. After :meth:`reset`, ``law_state`` is the law's state
    vector (layout ``self.law.state``), advanced by every :meth:`step`.
    """
    law_spec: Any = None

    _law: Law | None = None

    @classmethod
    def from_options(cls, context: Any, options: Any) -> LawController:
        """The controller of ``context`` (a ControllerContext) with
        ``options``, its :class:`~prr_dyn.control.options.ControllerOptions`
        dataclass (validated field names and kinds): the one entry point the
        registry's factories use."""
        return cls(context, **options.kwargs())

    @property
    def law(self) -> Law:
        """The :class:`~.common.Law` of this controller's options (built
        once per mechanism and structure; its parameters are read from the
        object at every :meth:`reset`)."""
        if self._law is None:
            why = unsupported(self)
            if why is not None:
                raise InputValueError(f"{self.name}: {why}")
            self._law = law_for(self)
        return self._law

    def _fast(self) -> tuple[FastFunction, FastFunction]:
        law = self.law
        cached = getattr(self, "_fast_fns", None)
        if cached is None or cached[0] is not law:
            cached = (law, FastFunction(law.function), FastFunction(law.init))
            self._fast_fns = cached
        return cached[1], cached[2]

    def _reset(self, t0: float, y0: np.ndarray, ref0: Any) -> None:
        """Python-side bookkeeping of a subclass at reset (reports); the law's
        state comes from its ``init`` function."""

    def reset(self, t0: float, y0: np.ndarray, ref0: Any) -> None:
        """Start at t0 with the first reading y0 (n,) (m | rad) and the first
        reference sample: the law's ``init`` (y0, r0, p, q_guess), q_guess
        the reference's first closed configuration (else the neutral one).

        Raises
        ------
        InputValueError
            No reference sample (every built-in law tracks a reference).
        ClosureError
            The controller's model does not close at y0.
        """
        if type(self).step is not LawController.step:      # a subclass with its own sample
            super().reset(t0, y0, ref0)
            return
        if ref0 is None:
            raise InputValueError(f"{self.name}: a built-in controller needs a reference sample "
                                  "(run it with a reference)")
        super().reset(t0, y0, ref0)
        step, init = self._fast()
        law = self.law
        self._params = law.params_of(self)
        self._ref, self._rows = None, None
        ii = init.inputs
        ii[0][:] = y0
        ii[1][:] = self._row(ref0)
        ii[2][:] = self._params
        ii[3][:] = self.model._guess
        init.eval()
        if init.outputs[1][0] != 1.0:
            raise ClosureError(f"{self.name}: controller model: no closure at the first reading "
                               f"q_a = {np.asarray(y0)}")
        self.law_state = init.outputs[0].copy()
        step.inputs[3][:] = self._params
        self._logs: list[np.ndarray] = []
        self._times: list[float] = []
        self._pending = False

    def _row(self, ref: Any) -> np.ndarray:
        if ref.ref is not self._ref:
            self._ref, self._rows = ref.ref, reference_rows(ref.ref)
        return self._rows[ref.k]

    def step(self, t: float, y: np.ndarray, ref: Any) -> np.ndarray:
        """τ_k (n,) (N | N·m): one evaluation of the law at the reading
        y_k (m | rad) and the reference sample ref_k."""
        step = self._fast()[0]
        fi, fo = step.inputs, step.outputs
        fi[0][:] = self.law_state
        fi[1][:] = y
        fi[2][:] = self._row(ref)
        step.eval()
        if fo[2][0] != 1.0:
            raise ClosureError(f"{self.name}: controller model: no closure at q_a = {np.asarray(y)} "
                               f"(t = {t:.4f} s)")
        tau = fo[0].copy()
        if not np.all(np.isfinite(tau)):
            raise InputValueError(self.non_finite_message(t))
        self.law_state = fo[1].copy()
        self._logs.append(fo[2].copy())
        self._times.append(t)
        self._pending = True
        return tau

    def non_finite_message(self, t: float) -> str:
        """The error of a non-finite force at time t (s) (both loops raise it)."""
        return f"{self.name}: the law's force is not finite at t = {t:.4f} s"

    def finish(self) -> None:
        """Write the state and the logs of the samples run by :meth:`step`
        into the Python attributes the reports read (``load`` of the law's
        spec); called by the simulator at the end of a run."""
        if getattr(self, "_pending", False):
            logs = np.array(self._logs)
            self.load_run(self.law_state, logs, np.asarray(self._times))
            self._pending = False

    def load_run(self, x: np.ndarray, logs: np.ndarray, t: np.ndarray) -> None:
        """The final state vector ``x`` and the (N, log size) ``logs`` of a
        run's samples at times ``t`` (s), from either loop."""
        self.law_state = np.asarray(x, float).copy()
        law = self.law
        #: the law's logs of the last run, {name: (N, ...) array} (layout ``law.log``) and ``t`` (s)
        self.run_logs = {k: law.log.columns(logs, k) for k in law.log.names()} | {"t": np.asarray(t)}
        law.load(self, x, logs, t)
