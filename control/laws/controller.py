"""A built-in controller driven by its compiled law, one sample per call.

:class:`LawController` has the :class:`~prr_dyn.control.base.Controller`
interface (``reset``, ``step``) so that the Python simulation loop can run
the compiled law exactly where it runs the Python reference: the test of
their equality, and a compiled controller for a loop written by hand. The
Python object it wraps supplies the parameters and the initial state (its
own ``reset``), and receives the state back after each sample.
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import ClosureError, InputValueError
from prr_dyn.symbolic.fast import FastFunction

from . import law_for, reference_rows

__all__ = ["LawController"]


class LawController:
    """``LawController(controller)``: the compiled law of a built-in controller."""

    def __init__(self, controller, law=None):
        self.law = law or law_for(controller)
        if self.law is None:
            raise InputValueError(f"{type(controller).__name__} has no compiled law")
        self.python = controller
        self.name = controller.name
        self.fast = FastFunction(self.law.function)
        self._rows = None
        self._ref = None

    def reset(self, t0, y0, ref0) -> None:
        self.python.reset(t0, y0, ref0)
        law, fi = self.law, self.fast.inputs
        fi[0][:] = law.state_of(self.python)
        fi[3][:] = law.params_of(self.python)
        self._logs = []

    def _row(self, ref):
        if ref.ref is not self._ref:
            self._ref, self._rows = ref.ref, reference_rows(ref.ref)
        return self._rows[ref.k]

    def step(self, t, y, ref) -> np.ndarray:
        fi, fo = self.fast.inputs, self.fast.outputs
        fi[1][:] = y
        fi[2][:] = self._row(ref)
        self.fast.eval()
        if fo[2][0] != 1.0:
            raise ClosureError(f"{self.name}: compiled law: no closure at q_a = {y}")
        fi[0][:] = fo[1]
        self._logs.append(fo[2].copy())
        return fo[0].copy()

    def finish(self, t) -> None:
        """Write the final state and the logs (samples at ``t``) into the Python controller."""
        logs = np.array(self._logs) if self._logs else np.zeros((0, self.law.log.size))
        self.law.load(self.python, self.fast.inputs[0], logs, np.asarray(t)[:len(logs)])

    def gains(self) -> dict:
        return self.python.gains()

    def diagnostics(self) -> dict:
        return self.python.diagnostics()
