"""Numerical property checks of the model in actuated coordinates.

Used by ``prr-dyn check`` and by the test suite (one implementation for
both). Every residual is relative to the scale of the matrices it compares
(Frobenius norms), so it is dimensionless and independent of units:

============================  ===============================================
name                          residual
============================  ===============================================
symmetry_H                    ‖H − Hᵀ‖ / ‖H‖
min_eig_H                     λ_min(H) (kg or kg·m²; must be > 0)
skew                          ‖S + Sᵀ‖ / (‖Ḣ‖ + 2‖C‖), S = Ḣ − 2C, Ḣ by
                              Richardson-extrapolated central differences of
                              H along the constrained motion
skew_fd_order                 log₂ of the ratio of the plain central-difference
                              skew residuals at h, h/2 (h = 1e-2, 5e-3, 2.5e-3 s,
                              halved until asymptotic, :func:`order_residuals`),
                              at least :data:`MIN_FD_ORDER` at every sample
                              (:func:`fd_order_holds`); None if every
                              difference is exact (H constant along the
                              motion, e.g. a Cartesian robot)
Tdot                          ‖Ṫ_fd − Ṫ‖ / ‖Ṫ‖ (Richardson)
Mdot                          ‖Ṁ_fd − (C_tree + C_treeᵀ)‖ / ‖Ṁ‖ (Richardson)
forward_dynamics              ‖q̈ − q̈_pin‖ / ‖q̈_pin‖, q̈ = H⁻¹(τ − Cq̇ − G),
                              q̈_pin from ``pin.constraintDynamics`` on the tree
closure                       max |Φ(q)| (m, rad)
velocity_constraint           ‖K v‖ / (‖K‖ ‖v‖)
============================  ===============================================

The analytic Ḣ = ṪᵀMT + Tᵀ(C_tree + C_treeᵀ)T + TᵀMṪ makes Ḣ − 2C skew by
construction whatever Ṫ is, so it proves nothing; the evidence here is the
finite difference of H itself, with the closure solved at every point.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from prr_dyn.errors import (
    ClosureError,
    InputValueError,
    NonFiniteResultError,
    PrrDynError,
    SingularConfiguration,
    UnreachablePose,
)
from prr_dyn.model.state import State, forward_dynamics

#: Motion of the fastest joint (rad, or m per characteristic length L) over
#: one step of the Richardson-extrapolated central differences, h = δ/ω_max.
#: Truncation ~δ⁴ and round-off ≈ ε_closure/δ, each ~1e-12 times the
#: mechanism's constants (measured by ``prr-dyn check --samples 200``: worst
#: skew residual 6.1e-10 on the P-R-R, 2.8e-12 on the five-bar; the residual
#: falls 16× per halving of h down to the round-off floor).
RICHARDSON_DISPLACEMENT = 1e-3

#: Halvings of the Richardson step allowed where the residual at the first
#: step exceeds a tenth of its threshold and halving lowers it (truncation
#: ~h⁴ dominates near a singularity, where T curves fast: 16× per halving,
#: measured on the WL16-like leg of the collection). A wrong C or Ṫ gives an
#: O(1) residual at every step, so refining cannot hide one.
STEP_HALVINGS = 3

#: Steps (s) of the plain central differences whose observed order is reported.
ORDER_STEPS = (1e-2, 5e-3, 2.5e-3)

#: The order is measured where the difference is asymptotic: while the
#: central differences D at the two largest steps differ by more than this
#: fraction of ‖D(h/2)‖, every step is halved (at most ORDER_HALVINGS
#: times, the largest then 1.25e-3 s). The test looks at H alone, never at
#: C, so it cannot excuse a wrong C (whose residual stays O(1) at every
#: step, order ≈ 0). For a motion of frequency ω, ‖D(h) − D(h/2)‖/‖Ḣ‖ ≈
#: ¾ (ωh)²/6 and the h⁴ term relative to the h² term is ρ ≈ (ωh)²/20 ≈
#: 0.4 × that change, which shifts the observed order by ≈ 0.7ρ
#: (fd_order_holds): at 0.1, by ≈ 0.03, a tenth of the margin of
#: MIN_FD_ORDER.
ASYMPTOTIC_CHANGE = 0.1
ORDER_HALVINGS = 3

#: Samples of a closed chain whose homogenized inverse condition number
#: (passive K_p or task Jacobian) is below this fraction of its value at the
#: neutral configuration are rejected: the checks' finite-difference steps
#: (up to 1e-2 s × 0.2 m/s = 2 mm) must stay inside the workspace.
SAMPLE_REGULARITY = 0.25

#: Absolute floor of the passive homogenized inverse condition number μ of
#: a sample: the round-off of the closure solves, amplified by 1/μ, sets a
#: floor under the Richardson Ṫ and skew estimates that no step removes
#: (measured 1.8e-8 at μ = 8.6e-5 on the collection's Delta-like linkage,
#: ≤ 2.2e-9 at μ ≥ 6.8e-4); at 3e-4 it stays under half the 1e-8 thresholds.
MIN_SAMPLE_SINGULARITY = 3e-4

#: Smallest observed order of the plain central-difference skew residual
#: accepted at a sample (:func:`fd_order_holds`): an h-independent defect
#: gives 0, a first-order one 1; 1.7 leaves 0.3 below the asymptotic 2 for
#: higher-order terms of a correct derivative that oppose the h² term at
#: the largest step (an h⁴ term of relative size ρ there lowers the order
#: by −½ log₂((1 − ρ)/(1 − ρ/16)), 0.3 at ρ ≈ 0.35; ASYMPTOTIC_RESIDUAL
#: keeps ρ near 0.04).
MIN_FD_ORDER = 1.7

#: Thresholds and why they are that size.
THRESHOLDS = {
    # TᵀMT in float64: a few ulps per entry after O(nv²) products.
    "max_symmetry_residual_H": 1e-13,
    # H must be positive definite (kg or kg·m²).
    "min_eig_H": 0.0,
    # Richardson truncation and round-off, measured ≤ 6.1e-10 (RICHARDSON_DISPLACEMENT);
    # 1e-8 leaves three decades of margin while a wrong C gives O(1).
    "max_skew_residual": 1e-8,
    # a lower bound only, at every sample: fd_order_holds says why.
    "skew_fd_order": MIN_FD_ORDER,
    # Same Richardson error budget as the skew check, on T and on M.
    "max_Tdot_residual": 1e-8,
    "max_Mdot_residual": 1e-8,
    # Two independent O(nv³) factorizations of a matrix with condition
    # number ≲ 1e4, proximal regularization mu = 1e-12: ~1e-12; margin 1e3.
    "max_forward_dynamics_residual": 1e-9,
    # Newton stops at CLOSURE_TOLERANCE (1e-14 m per metre of mechanism), or
    # stagnates at the round-off floor (closure.roundoff_floor: ≤ 7e-14 for the
    # 10 joints of a loop's chains, measured ≤ 1.8e-14 on the collection).
    "max_closure_residual": 1e-13,
    # K T = 0 to round-off of the least-squares solve for T.
    "max_velocity_constraint_residual": 1e-12,
}


def _rel(a: np.ndarray, b: np.ndarray, scale: float | None = None) -> float:
    d = np.linalg.norm(a - b)
    s = np.linalg.norm(b) if scale is None else scale
    return float(d / s) if s > 0 else float(d)


def sample_states(mech, n: int, seed: int = 0, q_scale: float = 1.0):
    """``n`` random consistent states around the neutral configuration.

    q_a = neutral + U(−Δ, Δ) with Δ = 0.1·L (prismatic; L the
    characteristic length) or 0.2 rad (revolute), times ``q_scale``; v_a in
    a random direction, scaled so that the fastest tree joint turns at
    U(0.5, 2) rad/s (or moves at that many characteristic lengths per
    second), so finite-difference stencils in seconds mean the same motion
    on every mechanism. A draw
    whose closure fails, or whose passive or task homogenized inverse
    condition number is below :data:`SAMPLE_REGULARITY` times its neutral
    value, or the passive one below :data:`MIN_SAMPLE_SINGULARITY` (closed chains only: near a singularity,
    where a finite-difference step of the checks may leave the workspace),
    is rejected and counted, and so is one where the closure fails at the
    widest finite-difference stencil point (±1e-2 s), or whose matrices are
    not finite. Returns (states, rejected), ``rejected`` a
    :class:`collections.Counter` of the rejected draws by reason
    (:func:`rejection_reason`).
    """
    from prr_dyn.model.kinematics import task_singularity

    rng = np.random.default_rng(seed)
    revolute = mech.revolute_v[mech.idx_a]
    dq = np.where(revolute, 0.2, 0.1 * mech.characteristic_length) * q_scale
    dv = np.where(revolute, 1.0, mech.characteristic_length)
    q_a0 = mech.neutral[mech.idx_qa]
    states, rejected = [], Counter()
    if mech.loops:
        s0 = mech.state(q_a0)
        min_passive = max(SAMPLE_REGULARITY * s0.singularity, MIN_SAMPLE_SINGULARITY)
        min_task = SAMPLE_REGULARITY * task_singularity(s0)
    while len(states) < n:
        q_a = q_a0 + rng.uniform(-1, 1, mech.n) * dq
        direction = rng.normal(size=mech.n) * dv
        target = rng.uniform(0.5, 2.0)
        try:
            state = mech.state(q_a)
            state = mech.state(q_a, direction * target / max(tree_rate(state, direction), 1e-12),
                               q_guess=state.q)
            if mech.loops and (state.singularity < min_passive or task_singularity(state) < min_task):
                raise SingularConfiguration("near-singular sample")
        except PrrDynError as exc:
            rejected[rejection_reason(exc)] += 1
            _give_up(mech, n, rejected, exc)
            continue
        try:
            for t in (-max(ORDER_STEPS), max(ORDER_STEPS)):   # the widest stencil must close
                along(state, t)
        except PrrDynError as exc:
            rejected[f"stencil {rejection_reason(exc)}"] += 1
            _give_up(mech, n, rejected, exc)
            continue
        states.append(state)
    return states, rejected


#: Reason of a rejected sample, by the class of the error that rejected it
#: (the first class in this order that the error is an instance of).
REJECTION_REASONS = ((ClosureError, "closure failed"), (SingularConfiguration, "near-singular"),
                     (UnreachablePose, "outside limits"), (NonFiniteResultError, "non-finite"),
                     (InputValueError, "non-finite"))


def rejection_reason(exc: PrrDynError) -> str:
    """Why a sampled state was rejected (:data:`REJECTION_REASONS`; the
    error's class name for any other typed error). An :class:`InputValueError`
    here is :class:`~prr_dyn.model.state.State`'s check that H, C and G are
    finite: the sampler's own inputs are finite by construction."""
    for cls, reason in REJECTION_REASONS:
        if isinstance(exc, cls):
            return reason
    return type(exc).__name__


def _give_up(mech, n: int, rejected: Counter, exc: PrrDynError) -> None:
    """Raise the last error, with the counts, once more than 10 n + 100
    draws were rejected (no region around the neutral configuration that
    the checks can use)."""
    total = sum(rejected.values())
    if total > 10 * n + 100:
        raise type(exc)(f"{mech.name}: {total} sampled states rejected before {n} consistent ones "
                        f"were found ({format_reasons(rejected)}); last: {exc}") from exc


def format_reasons(rejected) -> str:
    """"near-singular 9, closure failed 4" (largest count first), or "none"."""
    return ", ".join(f"{k} {v}" for k, v in sorted(rejected.items(), key=lambda kv: (-kv[1], kv[0]))) \
        or "none"


def along(state: State, t: float) -> State:
    """The state reached from ``state`` along q_a(t) = q_a + t q̇_a (constant
    actuated velocity; any actuated path is a constrained motion), with the
    closure solved (warm start at ``state.q``)."""
    return state.mechanism.state(state.q_a + t * state.v_a, state.v_a, q_guess=state.q)


def central_difference(f, h: float) -> np.ndarray:
    return (f(h) - f(-h)) / (2 * h)


def richardson(f, h: float) -> np.ndarray:
    """(4 D(h/2) − D(h)) / 3: fourth-order derivative estimate at t = 0."""
    return (4 * central_difference(f, h / 2) - central_difference(f, h)) / 3


def tree_rate(state: State, v_a=None) -> float:
    """Fastest tree-joint rate (rad/s, or characteristic lengths per second
    for prismatic joints) for actuated velocity v_a (default the state's)."""
    mech = state.mechanism
    v = state.v if v_a is None else state.T @ v_a
    return float((np.abs(v) / np.where(mech.revolute_v, 1.0, mech.characteristic_length)).max())


def richardson_step(state: State) -> float:
    """h (s) such that the fastest tree joint moves RICHARDSON_DISPLACEMENT."""
    return RICHARDSON_DISPLACEMENT / max(tree_rate(state), 1e-3)


def skew_residual(Hdot: np.ndarray, C: np.ndarray) -> float:
    S = Hdot - 2 * C
    scale = np.linalg.norm(Hdot) + 2 * np.linalg.norm(C)
    return float(np.linalg.norm(S + S.T) / scale) if scale > 0 else 0.0


def observed_order(residuals) -> float | None:
    """Mean log₂ ratio of successive residuals (steps halving), over the
    pairs where both are nonzero; None if there is none (the difference is
    exact: no truncation error to measure)."""
    pairs = [(a, b) for a, b in zip(residuals[:-1], residuals[1:], strict=True) if a > 0 and b > 0]
    return float(np.mean([np.log2(a / b) for a, b in pairs])) if pairs else None


def order_residuals(H_of, C: np.ndarray) -> tuple[tuple, list]:
    """(steps, plain skew residuals) of the central differences of ``H_of``
    at :data:`ORDER_STEPS`, every step halved while the differences at the
    two largest differ by more than :data:`ASYMPTOTIC_CHANGE` relative (at
    most :data:`ORDER_HALVINGS` times; a halving reuses two differences)."""
    steps = tuple(ORDER_STEPS)
    D = [central_difference(H_of, h) for h in steps]
    for _ in range(ORDER_HALVINGS):
        if not np.linalg.norm(D[0] - D[1]) > ASYMPTOTIC_CHANGE * np.linalg.norm(D[1]):
            break
        steps = steps[1:] + (steps[-1] / 2,)
        D = D[1:] + [central_difference(H_of, steps[-1])]
    return steps, [skew_residual(d, C) for d in D]


def fd_order_holds(order: float | None, bound: float = MIN_FD_ORDER) -> bool:
    """Whether a sample's observed order of the plain central-difference skew
    residual (:func:`observed_order` over :data:`ORDER_STEPS`) is that of a
    correct Ḣ: ``order`` ≥ ``bound``; None (every difference exact: no
    truncation error to measure) holds, ``max_skew_residual`` decides.

    Why a lower bound only. For H smooth along the path, the central
    difference D(h) = (H(h) − H(−h))/2h has the error E(h) = D(h) − Ḣ =
    a₂h² + a₄h⁴ + … (even powers only: the odd terms of the Taylor series
    cancel; a₂ = H⁽³⁾/6, a₄ = H⁽⁵⁾/120, all symmetric). S + Sᵀ with
    S = D − 2C is 2(D − (C + Cᵀ)) = 2(E + Δ), Δ = Ḣ − (C + Cᵀ) the model's
    defect, zero for a correct C. The mean of the log₂ ratios over the
    halvings telescopes to the order between the largest and the smallest
    step, h₀ and h₀/4:

        order = 2 + ½ log₂(‖a₂ + a₄h₀² + …‖ / ‖a₂ + a₄h₀²/16 + …‖)   (Δ = 0),

    exactly 2 in the limit h₀ → 0, above 2 where the higher-order terms add
    to the h² term at h₀ (the largest step is not yet asymptotic), below 2
    where they oppose it. The faults the check exists for lower the order:
    a wrong C, a wrong sign of Ḣ, an inconsistent Ṫ leave Δ ≠ 0, so the
    residual tends to ‖Δ‖ and the order to 0 once ‖E(h₀/4)‖ < ‖Δ‖; an H(t)
    that is not smooth at t = 0 (a closure that jumps branch between −h
    and h, an error term t|t|) leaves an odd error c·h, order 1. None of
    them raises the order above 2 except a Δ that happens to cancel
    E(h₀/4); such a Δ is as large as the truncation error E(h₀/4) of a
    plain difference, and ``max_skew_residual`` (Richardson: its error is
    O(h⁴) + Δ) fails it whatever the order once it exceeds 1e-8.
    An order above 2 is therefore super-convergence of a correct
    derivative, not a failure. The former upper bound 2.3 failed the
    WL16-like leg of the collection (seed 7), where ‖Ḣ‖/‖H‖ ≈ 200 s⁻¹ so
    that ωh ≈ 2 at h₀ = 1e-2 s (relative residual 1.9 there): the orders of
    the two halvings were 2.76 and 2.14, then 2.03, 2.01, 2.00 over the
    next three halvings, with a Richardson skew residual of 3.0e-10 (the
    steps are now halved into the asymptotic range, :func:`order_residuals`,
    which gives 2.02 there).
    """
    return order is None or order >= bound


def check_state(state: State, rng: np.random.Generator) -> dict:
    """All residuals of the module docstring at one state."""
    mech, model = state.mechanism, state.mechanism.model
    def H_of(t):
        return along(state, t).H
    h = richardson_step(state)
    skew = skew_residual(richardson(H_of, h), state.C)
    for _ in range(STEP_HALVINGS):
        if skew <= 0.1 * THRESHOLDS["max_skew_residual"]:
            break
        finer = skew_residual(richardson(H_of, h / 2), state.C)
        if finer >= skew:
            break
        h, skew = h / 2, finer
    out = {"symmetry_H": _rel(state.H, state.H.T),
           "min_eig_H": float(np.linalg.eigvalsh(0.5 * (state.H + state.H.T))[0]),
           "skew": skew}
    steps, plain = order_residuals(H_of, state.C)
    out["skew_fd_steps"] = steps
    out["skew_fd_plain"] = plain
    out["skew_fd_order"] = observed_order(plain)
    Tdot_fd = richardson(lambda t: along(state, t).T, h)
    out["Tdot"] = _rel(Tdot_fd, state.Tdot) if np.linalg.norm(state.Tdot) > 0 else float(np.linalg.norm(Tdot_fd))
    data = model.createData()

    def M_of(t):
        M = pin.crba(model, data, pin.integrate(model, state.q, t * state.v))
        return np.triu(M) + np.triu(M, 1).T
    Mdot_fd = richardson(M_of, h)
    Mdot = state.C_tree + state.C_tree.T
    out["Mdot"] = _rel(Mdot_fd, Mdot) if np.linalg.norm(Mdot) > 0 else float(np.linalg.norm(Mdot_fd))
    tau_a = state.H @ rng.normal(size=mech.n)
    qdd = forward_dynamics(state, tau_a)
    out["forward_dynamics"] = _rel(qdd, constraint_dynamics(state, tau_a))
    from prr_dyn.model import closure
    out["closure"] = float(np.abs(closure.residual(mech, data, state.q)).max()) if mech.loops else 0.0
    Kv, scale = state.K @ state.v, np.linalg.norm(state.K) * np.linalg.norm(state.v)
    out["velocity_constraint"] = float(np.linalg.norm(Kv) / scale) if scale > 0 else 0.0
    return out


def constraint_dynamics(state: State, tau_a: np.ndarray) -> np.ndarray:
    """Reference q̈_a from ``pin.constraintDynamics`` on the tree with the
    legacy rigid constraints (proximal mu = 1e-12: mu = 0 gives NaN on the
    rank-deficient out-of-plane rows of planar loops).

    A tree with a massless subtree (tree mass matrix M singular while H is
    positive definite) is a valid mechanism, but Pinocchio's constraint
    Cholesky factors M and returns NaN: the reference is then
    :func:`kkt_dynamics`."""
    a = _pinocchio_constraint_dynamics(state, tau_a)
    return a if np.all(np.isfinite(a)) else kkt_dynamics(state, tau_a)


def kkt_dynamics(state: State, tau_a: np.ndarray) -> np.ndarray:
    """q̈_a from the dense KKT system of the tree with its closures,
    [[M, Kᵀ], [K, 0]] [q̈; −λ] = [τ − b(q, q̇); −K̇ q̇], b the tree's bias
    forces (``rnea`` at q̈ = 0), by least squares (the identically zero
    out-of-plane rows of K make the matrix singular but the system
    consistent; q̈ is unique when H is positive definite)."""
    mech, model = state.mechanism, state.mechanism.model
    tau = np.zeros(model.nv)
    tau[mech.idx_a] = tau_a
    b = pin.rnea(model, model.createData(), state.q, state.v, np.zeros(model.nv))
    K, m = state.K, state.K.shape[0]
    A = np.block([[state.M, K.T], [K, np.zeros((m, m))]])
    rhs = np.concatenate([tau - b, -state.Kdot @ state.v])
    return np.linalg.lstsq(A, rhs, rcond=None)[0][mech.idx_a]


def _pinocchio_constraint_dynamics(state: State, tau_a: np.ndarray) -> np.ndarray:
    mech, model = state.mechanism, state.mechanism.model
    tau = np.zeros(model.nv)
    tau[mech.idx_a] = tau_a
    data = model.createData()
    if not mech.loops:
        return pin.aba(model, data, state.q, state.v, tau)[mech.idx_a]
    cdatas = pin.StdVec_RigidConstraintData()
    for cm in mech.rigid_constraint_models:
        cdatas.append(cm.createData())
    pin.initConstraintDynamics(model, data, mech.rigid_constraint_models, cdatas)
    prox = pin.ProximalSettings(1e-14, 1e-12, 50)
    a = pin.constraintDynamics(model, data, state.q, state.v, tau, mech.rigid_constraint_models,
                               cdatas, prox)
    return a[mech.idx_a]


@dataclass
class Report:
    """Aggregated property-check results (see :data:`THRESHOLDS`)."""
    mechanism: str
    samples: int
    rejected_samples: int
    values: dict = field(default_factory=dict)
    #: rejected draws by reason (:func:`rejection_reason`); they sum to ``rejected_samples``
    rejected_reasons: dict = field(default_factory=dict)
    thresholds: dict = field(default_factory=lambda: dict(THRESHOLDS))

    def verdicts(self) -> dict:
        out = {}
        for key, bound in self.thresholds.items():
            v = self.values[key]
            if key == "min_eig_H":
                out[key] = v > bound
            elif key == "skew_fd_order":      # every sample, not only the median
                if v is None:                 # exact differences: max_skew_residual decides
                    out[key] = True
                    continue
                lo, _ = self.values["skew_fd_order_range"]
                out[key] = fd_order_holds(lo, bound)
            else:
                out[key] = v <= bound
        return out

    @property
    def passed(self) -> bool:
        return all(self.verdicts().values())

    def as_dict(self) -> dict:
        d = {"mechanism": self.mechanism, "samples": self.samples,
             "rejected_samples": self.rejected_samples,
             "rejected_reasons": dict(self.rejected_reasons)}
        d.update(self.values)
        d["thresholds"] = {k: list(v) if isinstance(v, tuple) else v for k, v in self.thresholds.items()}
        d["checks"] = self.verdicts()
        d["passed"] = self.passed
        return d


def check_arguments(samples, seed) -> None:
    """:class:`InputValueError` unless ``samples`` ≥ 1 and ``seed`` ≥ 0 are whole numbers."""
    if not (isinstance(samples, (int, np.integer)) and samples >= 1):
        raise InputValueError(f"samples must be a whole number >= 1, got {samples!r}")
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise InputValueError(f"seed must be a whole number >= 0, got {seed!r}")


def run(mech, samples: int = 50, seed: int = 0) -> Report:
    """Sample consistent states and aggregate the worst residuals."""
    check_arguments(samples, seed)
    states, rejected = sample_states(mech, samples, seed)
    rng = np.random.default_rng(seed + 1)
    rows = [check_state(s, rng) for s in states]
    def worst(k):
        return float(np.max([r[k] for r in rows]))               # np.max propagates NaN
    orders = np.array([r["skew_fd_order"] for r in rows if r["skew_fd_order"] is not None])
    values = {"min_eig_H": float(np.min([r["min_eig_H"] for r in rows])),
              "max_symmetry_residual_H": worst("symmetry_H"),
              "max_skew_residual": worst("skew"),
              "skew_fd_order": float(np.median(orders)) if orders.size else None,
              "skew_fd_order_range": [float(orders.min()), float(orders.max())] if orders.size else None,
              "max_Tdot_residual": worst("Tdot"),
              "max_Mdot_residual": worst("Mdot"),
              "max_forward_dynamics_residual": worst("forward_dynamics"),
              "max_closure_residual": worst("closure"),
              "max_velocity_constraint_residual": worst("velocity_constraint")}
    bad = [k for k, v in values.items() if v is not None and not np.all(np.isfinite(v))]
    if bad:
        raise NonFiniteResultError(f"{mech.name}: the property checks {bad} gave NaN or inf "
                                   "(data out of floating-point range)")
    return Report(mech.name, len(states), sum(rejected.values()), values, rejected_reasons=dict(rejected))
