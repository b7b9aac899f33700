"""Fast calls of CasADi functions from Python.

:class:`FastFunction` is the fast call path: ``Function.buffer()`` with
input and output numpy arrays bound once (no argument conversion per call):
the fastest call is ``f.eval()`` after writing ``f.inputs``; ``f(*args)``
adds a copy of each input. What a call costs: docs/architecture.md, "The
compiled functions and their cache". :class:`Compiled` holds a set of them.

Storage: every input and output is dense, column-major (Fortran order), as
in CasADi; SI units.
"""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["FastFunction", "Compiled"]


class FastFunction:
    """Fast call path of a ``casadi.Function`` through ``Function.buffer()``.

    ``inputs[i]`` / ``outputs[i]`` are flat float arrays bound to the
    buffer once (dense, column-major). Fastest: write into ``inputs`` and
    call :meth:`eval`. ``f(*args)`` copies the arguments in, evaluates and
    returns the outputs as views shaped like CasADi's (reused: the next call
    overwrites them; copy to keep).
    """

    def __init__(self, f: ca.Function):
        self.function = f
        self.name = f.name()
        self._buf, self._eval = f.buffer()
        self.inputs = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self.outputs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        for i, a in enumerate(self.inputs):
            self._buf.set_arg(i, memoryview(a))
        for i, a in enumerate(self.outputs):
            self._buf.set_res(i, memoryview(a))
        self.views = [a.reshape(f.size_out(i), order="F") if f.size2_out(i) > 1 else a
                      for i, a in enumerate(self.outputs)]
        self._single = len(self.views) == 1

        #: the checked call without the method dispatch of ``__call__``
        self.call = self._make_call()

    def eval(self) -> None:
        """Evaluate with whatever ``inputs`` hold; results in ``outputs`` / ``views``."""
        self._eval()

    def __call__(self, *args):
        """Copy ``args`` into the inputs, evaluate, return the output view(s).

        Shapes are checked (:class:`InputValueError`); values are not (no
        NaN/inf check on this path)."""
        return self.call(*args)

    def _bad(self, args, exc):
        shapes = [np.shape(a) for a in args]
        sizes = [a.size for a in self.inputs]
        return InputValueError(f"{self.name}: expected inputs {self.function.name_in()} with "
                               f"{sizes} entries, got {len(args)} of shapes {shapes} ({exc})")

    def _make_call(self):
        # one closure per arity: ~0.2 µs per input instead of a Python loop
        ins, ev, bad = self.inputs, self._eval, self._bad
        out = self.views[0] if self._single else self.views
        if len(ins) == 1:
            (i0,) = ins

            def call(*args):
                try:
                    (a0,) = args
                    i0[:] = a0
                except (ValueError, TypeError) as exc:
                    raise bad(args, exc) from None
                ev()
                return out
        elif len(ins) == 2:
            i0, i1 = ins

            def call(*args):
                try:
                    a0, a1 = args
                    i0[:] = a0
                    i1[:] = a1
                except (ValueError, TypeError) as exc:
                    raise bad(args, exc) from None
                ev()
                return out
        elif len(ins) == 3:
            i0, i1, i2 = ins

            def call(*args):
                try:
                    a0, a1, a2 = args
                    i0[:] = a0
                    i1[:] = a1
                    i2[:] = a2
                except (ValueError, TypeError) as exc:
                    raise bad(args, exc) from None
                ev()
                return out
        else:
            def call(*args):
                try:
                    if len(args) != len(ins):
                        raise TypeError(f"{len(args)} arguments")
                    for dst, src in zip(ins, args, strict=True):
                        dst[:] = src
                except (ValueError, TypeError) as exc:
                    raise bad(args, exc) from None
                ev()
                return out
        return call


class Compiled:
    """A set of functions, compiled (``backend == "compiled"``, ``library``
    the shared library) or on the CasADi VM (``backend == "vm"``):
    ``functions[name]`` is a ``casadi.Function``, ``fast[name]`` its
    :class:`FastFunction`; attribute access ``c.hcg`` gives the
    FastFunction. ``symbolic`` is what they were built from
    (:class:`~prr_dyn.symbolic.reduced.ReducedFunctions` or
    :class:`~prr_dyn.symbolic.step.StepFunctions`), ``flags`` the compiler
    flags per function (None on the VM)."""

    def __init__(self, functions: dict, backend: str, library: Path | None, symbolic=None,
                 flags: dict | None = None):
        self.functions = functions
        self.flags = flags
        self.backend = backend
        self.library = library
        self.symbolic = symbolic
        self.fast = {k: FastFunction(f) for k, f in functions.items()}

    def __getattr__(self, name):
        fast = self.__dict__.get("fast", {})
        if name in fast:
            return fast[name]
        raise AttributeError(name)
