"""The compiled back end of the model queries: ``mech.state(...)`` and
:func:`prr_dyn.forward_dynamics` / :func:`~prr_dyn.inverse_dynamics` /
:func:`~prr_dyn.bias_force` in C (thesis ch. 2, (2.6)-(2.9)).

Dependency direction: this module imports the model layer
(:mod:`prr_dyn.model.closure`, :mod:`prr_dyn.model.state`); the model layer
never imports it at import time. :mod:`prr_dyn.model.backend` imports it on
the first compiled query and keeps the :class:`CompiledQueries` on the
mechanism (``mech._queries``).

Four functions of :class:`~prr_dyn.symbolic.reduced.ReducedFunctions`'
closure, T and hcg, fused and compiled into one cached library
(:func:`prr_dyn.symbolic.build.load_library`):

``state(q_a, dq_a, q_guess) -> q, v, T, Tdot, H, C, G, residual, checks``
    The closure (Newton from q_guess), then at that q the quantities of
    :class:`~prr_dyn.model.state.State`.
``at(q, dq_a) -> v, T, Tdot, H, C, G, checks``
    The same at a given consistent q (after a Pinocchio closure solve).
``inverse_dynamics(q, dq_a, ddq_a) -> tau_a``
    (2.7), as :func:`prr_dyn.model.state.inverse_dynamics`.
``forward_dynamics(q, dq_a, tau_a) -> ddq_a, pivot``
    q̈_a = H⁻¹(τ_a − C q̇_a − G) by an LDLᵀ factorization of H; ``pivot`` is
    the smallest pivot of D (H is positive definite iff it is > 0, the
    condition under which the Cholesky factorization of the Pinocchio path
    exists).

``checks`` = [inputs finite, closure converged, outputs finite, λ] where
λ ≤ log μ is a lower bound of the log of the homogenized inverse condition
number μ of K_p (:func:`prr_dyn.model.closure.homogenized_inverse_condition`):
with K_h the homogenized kept rows of K_p (n_p columns) and K_h = QR,

    μ = σ_min/σ_max ≥ (∏σ_i)/σ_max^{n_p} ≥ ∏|R_ii| / ‖K_h‖_F^{n_p}

(since ∏σ_i = ∏|R_ii| ≤ σ_min σ_max^{n_p−1} and σ_max ≤ ‖K_h‖_F). Where
λ clears the singularity threshold the SVD is skipped; elsewhere the exact
check of the Pinocchio path runs, so both back ends raise
:class:`~prr_dyn.errors.SingularConfiguration` at the same states.

Every check that fails falls back to the Pinocchio path's own code for the
error (or, for a closure the compiled Newton misses, for the solve): the
two back ends raise the same typed errors with the same messages. Both
Newton solves take the same full steps Δq_p = −K_p⁺Φ from the same start
while a full step decreases max|Φ| (always from a warm start); only where
the Pinocchio solve would backtrack, far from ``q_guess``, could the two
reach different assembly branches. Pass ``q_guess`` to choose the branch.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

from prr_dyn.errors import InputValueError, SingularConfiguration
from prr_dyn.model import closure
from prr_dyn.model.state import State, as_vector, constraint_jacobian

from . import build, reduced
from .codegen import c_prefix
from .fast import FastFunction

__all__ = ["CompiledQueries", "query_functions", "load_queries", "QUERY_NAMES"]

QUERY_NAMES = ("state", "at", "inverse_dynamics", "forward_dynamics")

#: |x| ≤ this is false exactly for x = ±inf and NaN (the C compiler keeps the
#: comparison: no -ffast-math, :func:`prr_dyn.symbolic.build.optimization_flags`).
_DBL_MAX = np.finfo(float).max

#: λ must clear log(threshold) by this much (a factor 2) before the exact
#: check is skipped: margin for the round-off of the QR (≲ 1e-10 relative at
#: μ ≥ 1e-6), so the bound never accepts a state the SVD would reject.
_MARGIN = math.log(2.0)


def _finite(*xs):
    total = sum(ca.sum1(ca.vec(x)) for x in xs)
    return ca.if_else(ca.fabs(total) <= _DBL_MAX, 1, 0)


def _log_regularity_bound(mech, funcs, q):
    """λ ≤ log μ (module docstring); 0 (μ = 1) without passive coordinates."""
    ip = [int(i) for i in mech.idx_p]
    if not ip:
        return ca.SX(0.0)
    rows = [int(r) for r in funcs.rows]
    Kp = funcs.K(q)[rows, ip]
    Kh = ca.mtimes(ca.mtimes(ca.diag(mech.row_scale[rows]), Kp),
                   ca.diag(mech.passive_column_scale))
    _, R = ca.qr(Kh)
    logdet = sum(ca.log(ca.fabs(R[i, i])) for i in range(len(ip)))
    return logdet - len(ip) * ca.log(ca.norm_fro(Kh))


def _ldl_solve(H, b):
    """H⁻¹b by LDLᵀ (H symmetric, n×n, n small), and the smallest pivot."""
    n = H.shape[0]
    L = [[None] * n for _ in range(n)]
    D = []
    for j in range(n):
        D.append(H[j, j] - sum(L[j][k] ** 2 * D[k] for k in range(j)))
        for i in range(j + 1, n):
            L[i][j] = (H[i, j] - sum(L[i][k] * L[j][k] * D[k] for k in range(j))) / D[j]
    y = []
    for i in range(n):
        y.append(b[i] - sum(L[i][k] * y[k] for k in range(i)))
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = y[i] / D[i] - sum(L[k][i] * x[k] for k in range(i + 1, n))
    pivot = D[0]
    for d in D[1:]:
        pivot = ca.fmin(pivot, d)
    return ca.vertcat(*x), pivot


def query_functions(mech, funcs: reduced.ReducedFunctions | None = None) -> dict:
    """{name: casadi.Function} of :data:`QUERY_NAMES` (module docstring)."""
    funcs = funcs or reduced.reduced_functions(mech)
    n = mech.n
    q, dq_a = ca.SX.sym("q", mech.model.nq), ca.SX.sym("dq_a", n)
    T, Tdot = funcs.T(q, dq_a)
    H, C, G = funcs.hcg(q, dq_a)
    outs = [ca.mtimes(T, dq_a), T, Tdot, H, C, G]
    checks = ca.vertcat(_finite(*outs[1:]), _log_regularity_bound(mech, funcs, q))
    names = ["v", "T", "Tdot", "H", "C", "G"]
    at = ca.Function("at", [q, dq_a], [ca.densify(ca.cse(x)) for x in outs + [checks]],
                     ["q", "dq_a"], names + ["checks"])

    Q_a, V_a, Q_g = ca.MX.sym("q_a", n), ca.MX.sym("dq_a", n), ca.MX.sym("q_guess", mech.model.nq)
    q_c, residual, converged = funcs.closure(Q_a, Q_g)
    r = at(q_c, V_a)
    inputs_finite = ca.if_else(ca.fabs(ca.sum1(Q_a) + ca.sum1(V_a) + ca.sum1(Q_g)) <= _DBL_MAX, 1, 0)
    state = ca.Function("state", [Q_a, V_a, Q_g],
                        [q_c, *r[:6], residual, ca.vertcat(inputs_finite, converged, r[6])],
                        ["q_a", "dq_a", "q_guess"], ["q"] + names + ["residual", "checks"])

    tau = ca.SX.sym("tau_a", n)
    bias = funcs.inverse_dynamics(q, dq_a, ca.DM.zeros(n))
    ddq, pivot = _ldl_solve(H, tau - bias)
    fd = ca.Function("forward_dynamics", [q, dq_a, tau], [ca.cse(ddq), ca.cse(pivot)],
                     ["q", "dq_a", "tau_a"], ["ddq_a", "pivot"])
    return {"state": state, "at": at, "inverse_dynamics": funcs.inverse_dynamics,
            "forward_dynamics": fd}


def load_queries(mech, *, cache=None) -> CompiledQueries:
    """The :class:`CompiledQueries` of ``mech``: the cached library, built on
    a cache miss; CasADi's VM with a :class:`RuntimeWarning` if no compiler
    works."""
    prefix = f"{c_prefix(mech)}_queries"
    lib = build.load_library(mech, lambda: query_functions(mech), prefix, f"{prefix}_lib",
                             names=QUERY_NAMES, cache=cache, what="model queries")
    return CompiledQueries(mech, lib.functions, lib.backend, lib.library)


def _shaped(x, n: int):
    """``x`` as a float array of shape (n,), or None (the caller then runs
    :func:`prr_dyn.model.state.as_vector` for the error)."""
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (n,) else None


class CompiledQueries:
    """The compiled model queries of one mechanism (``backend`` "compiled"
    or "vm"), each query one call of the library. Not thread-safe (one set
    of buffers per mechanism, like ``mech.data`` on the Pinocchio path)."""

    def __init__(self, mech, functions: dict, backend: str, library):
        self.mechanism, self.backend, self.library = mech, backend, library
        self.functions = functions
        self.fast = {k: FastFunction(f) for k, f in functions.items()}
        f = self.fast["state"]
        self._state_in, self._state_out = f.inputs, f.views
        self._state_eval = f.eval
        self._zeros = np.zeros(mech.n)

    def _validate(self, q_a, v_a, q_guess):
        """The Pinocchio path's input checks, in its order (raise its errors)."""
        mech = self.mechanism
        as_vector(q_a, mech.n, "q_a")
        if v_a is not None:
            as_vector(v_a, mech.n, "v_a")
        if q_guess is not None:
            as_vector(q_guess, mech.model.nq, "q_guess")

    def state(self, q_a, v_a=None, q_guess=None) -> State:
        """The :class:`~prr_dyn.model.state.State` at (q_a, v_a), as
        ``State(mech, q_a, v_a, q_guess)`` gives it, from one library call."""
        mech = self.mechanism
        n = mech.n
        qa = _shaped(q_a, n)
        va = self._zeros if v_a is None else _shaped(v_a, n)
        qg = mech.neutral if q_guess is None else _shaped(q_guess, mech.model.nq)
        if qa is None or va is None or qg is None:
            self._validate(q_a, v_a, q_guess)
        i_qa, i_va, i_qg = self._state_in
        i_qa[:] = qa
        i_va[:] = va
        i_qg[:] = qg
        self._state_eval()
        q, v, T, Tdot, H, C, G, residual, checks = self._state_out
        inputs_finite, converged, outputs_finite, bound = checks.tolist()
        if inputs_finite != 1.0:
            self._validate(q_a, v_a, q_guess)      # raises on NaN/inf; else an overflowing sum
        if converged == 1.0:
            q = q.copy()
        else:                                      # Newton missed: the reference solve decides
            q = closure.solve(mech, mech.data, qa, None if q_guess is None else qg)
            v, T, Tdot, H, C, G, checks = self.fast["at"](q, va)
            outputs_finite, bound = checks.tolist()
        s = object.__new__(State)
        d = s.__dict__
        if not bound >= math.log(closure.SINGULARITY_THRESHOLD) + _MARGIN:   # else exact check
            d["K"] = K = constraint_jacobian(mech, q)
            d["singularity"] = closure.check_regular(mech, K, qa)
        d["mechanism"], d["backend"] = mech, self.backend
        d["q_a"], d["v_a"], d["q"], d["v"] = qa.copy(), va.copy(), q, v.copy()
        d["T"], d["Tdot"] = T.copy(), Tdot.copy()
        d["H"], d["C"], d["G"] = H.copy(), C.copy(), G.copy()
        if outputs_finite != 1.0:
            s._check_finite()
        return s

    def inverse_dynamics(self, state: State, qdd_a) -> np.ndarray:
        """τ_a (2.7) at ``state``: one call of the library."""
        qdd_a = as_vector(qdd_a, self.mechanism.n, "qdd_a")
        return self.fast["inverse_dynamics"](state.q, state.v_a, qdd_a).copy()

    def bias_force(self, state: State) -> np.ndarray:
        """C q̇_a + G: the inverse dynamics at q̈_a = 0."""
        return self.fast["inverse_dynamics"](state.q, state.v_a, self._zeros).copy()

    def forward_dynamics(self, state: State, tau_a) -> np.ndarray:
        """q̈_a = H⁻¹(τ_a − C q̇_a − G) (2.7) by LDLᵀ, with the errors of
        :func:`prr_dyn.model.state.forward_dynamics`."""
        tau_a = as_vector(tau_a, self.mechanism.n, "tau_a")
        ddq, pivot = self.fast["forward_dynamics"](state.q, state.v_a, tau_a)
        if not pivot[0] > 0:
            raise SingularConfiguration(f"H is not positive definite at q_a={state.q_a}")
        if not np.all(np.isfinite(ddq)):
            raise InputValueError(f"forward dynamics overflows at q_a={state.q_a} for tau_a={tau_a}")
        return ddq.copy()

