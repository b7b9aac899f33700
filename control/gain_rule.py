"""The gain rule: a closed-loop bandwidth ω from the mechanism, for a
controller given no gains.

When neither the experiment (its ``controllers:`` entry, or a preset's
tuned gains) nor the caller (``--set``) gives a controller gains, pid, ct,
sync, as and adaptive place their poles by their own bandwidth rule
(each module's docstring) at the ω chosen here from *this* mechanism, the
same way for every controller. With Ĥ₀ the controller model's H + armature
at the reference's first sample (kg | kg·m²), δ the encoders' resolution
(m | rad per count; two noise standard deviations for an unquantized
encoder), g = (1 − α)/Δt the velocity estimator's gain (1/s; α = e^{−2π f_c Δt},
:class:`~prr_dyn.control.base.VelocityEstimator`), f_lim the drives'
force limits (N | N·m) and q̈_d the path's accelerations:

1. **Encoder chatter at rest.** One count δ at encoder j moves the force of
   drive i at once by δ K_c,ij(ω), K_c the controller's *count gain*
   (its P term plus its D terms through the estimator: a reading step δ
   makes v̂ jump by g δ; each module gives K_c). The counts of the
   encoders flip independently, so the chatter force of drive i is
   δ ‖row i of K_c(ω)‖₂. ω_chatter is the largest ω that keeps it within the
   tuning protocol's ripple bound :data:`~prr_dyn.simulation.tuning.RIPPLE_FRACTION`
   (1 %) of the smallest force limit at every drive. (For 0.5-count noise
   the ripple's standard deviation in open loop is ~0.72 of this step;
   the rest covers the closed loop's amplification near crossover.)
2. **Sampling.** The loop's crossover ω_c = c ω stays at or below
   ω_c,max = min(:data:`CROSSOVER_DT` / Δt, π f_c): a sample of delay
   (zero-order hold and backward difference) costs ω_c Δt = 0.6 rad (34°)
   of phase at crossover, and the estimator's low-pass atan(ω_c / 2π f_c)
   ≤ 27° more at 200 Hz; ω_sampling = ω_c,max / c. On a decoupled inertia
   c = c₀, the rule's K_d/(m̂ ω) (3 for pid, 2 for the others); a diagonal
   rule on a coupled inertia moves the loop's modes by up to √μ, μ the
   largest eigenvalue of Ĥ₀⁻¹ K_d(1) / c₀ (the rule's inertia over the
   true one), so c = √(c₀ λ_max(Ĥ₀⁻¹ K_d(1))) = c₀ √μ. (The modes' K_d/H
   grows by μ itself, but the measured limit follows √μ: pid at
   158.5 rad/s on the 3-RPR, μ = 2.7, is stable and within the ripple
   bound, which c₀μ would put at 74 rad/s.)
3. **Force limits.** The peak force along the path, the feed-forward
   max_k |τ_ff,i| (τ_ff = Ĥ q̈_d + Ĉ q̇_d + Ĝ of the controller's model, at
   most :data:`FEEDFORWARD_SAMPLES` samples of the reference, those of the
   largest accelerations included) plus the feedback of the sampled
   path's peak acceleration a_j = max_k |q̈_d,j| (the error a held
   reference leaves: e_j = a_j Δt²/2, ė_j = a_j Δt/2, through |K_p(ω)| and
   |K_d(ω)|, absolute row sums), stays within f_lim,i at every drive:
   ω_force is the largest such ω (no limit when the feed-forward alone
   exceeds f_lim: no ω helps, and :attr:`RuleChoice.note` says so).

ω = min(ω_chatter, ω_sampling, ω_force). Measured on the P-R-R presets,
five-bar-square, stewart-6dof and a 3-RPR by ``scripts/gain_rule_check.py``
(saturated samples, ripple at rest and the error against ``prr-dyn tune``
on the same path); docs/controllers.md, "Gains: where they come from".
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from prr_dyn.errors import InputValueError

if TYPE_CHECKING:
    from .base import ControllerContext, VelocityEstimator

__all__ = ["RuleChoice", "choose", "start_inertia", "encoder_step", "feedforward_peak",
           "RIPPLE_FRACTION", "CROSSOVER_DT", "FEEDFORWARD_SAMPLES"]

#: The tuning protocol's force-ripple bound at rest, as a fraction of the
#: smallest drive force limit (:mod:`prr_dyn.simulation.tuning`, criterion (c));
#: the rule keeps one encoder count's chatter within it.
RIPPLE_FRACTION = 0.01

#: ω_c Δt at the largest crossover the rule accepts (rad): the phase a
#: sample of delay costs there (module docstring, item 2).
CROSSOVER_DT = 0.6
#: Samples of the reference at which the feed-forward force is evaluated
#: (at most; every one of a shorter reference).
FEEDFORWARD_SAMPLES = 400
#: The bandwidths searched (rad/s): bisection on a log scale between these.
_W_MIN, _W_MAX = 1e-3, 1e6


@dataclass(frozen=True)
class RuleChoice:
    """The rule's ω and why (module docstring): ``bandwidth`` ω (rad/s),
    ``chatter_limit``, ``sampling_limit``, ``force_limit`` (rad/s, inf
    where not limiting), ``binding`` (which of "chatter", "sampling",
    "force" set ω), ``count`` δ (m | rad), ``ripple_bound`` (N | N·m),
    ``chatter`` (the chatter force at ω, largest over the drives, N | N·m),
    ``crossover_ratio`` c, ``note`` (a sentence, or ""), ``count_gain``
    K_c(ω) (n × n nested lists, N/m | N·m/rad: the force change at drive i
    per unit step of encoder j)."""
    bandwidth: float
    chatter_limit: float
    sampling_limit: float
    force_limit: float
    binding: str
    count: float
    ripple_bound: float
    chatter: float
    crossover_ratio: float
    note: str = ""
    count_gain: tuple = ()

    def as_dict(self) -> dict:
        """The fields, named with their units (for the run's JSON)."""
        d = asdict(self)
        units = {"bandwidth": "rad_s", "chatter_limit": "rad_s", "sampling_limit": "rad_s",
                 "force_limit": "rad_s", "count": "m_or_rad", "ripple_bound": "N_or_Nm",
                 "chatter": "N_or_Nm", "count_gain": "N_per_m_or_Nm_per_rad"}
        d["count_gain"] = [list(row) for row in self.count_gain]
        return {(f"{k}_{units[k]}" if k in units else k): (None if isinstance(v, float)
                                                           and not np.isfinite(v) else v)
                for k, v in d.items()}


def start_inertia(context: ControllerContext) -> np.ndarray:
    """Ĥ₀ = H + armature (n × n, kg | kg·m²) of the controller's model at
    the reference's first sample (the neutral configuration without one)."""
    mech, ref = context.mech, context.reference
    q_a = ref.q[0] if ref is not None else mech.neutral[mech.idx_qa]
    model = context.model
    if getattr(model, "custom_pi", False):
        H = model.inertia(np.asarray(q_a, float))
    else:
        H, _, _ = model.hcg(np.asarray(q_a, float), np.zeros(mech.n))
    return np.array(H, float)


def encoder_step(context: ControllerContext) -> float:
    """δ (m | rad): the encoders' resolution, else (no quantization) two
    standard deviations of their noise; 0 for exact encoders."""
    enc = context.encoders
    return float(enc.resolution) if enc.resolution > 0 else 2.0 * float(enc.noise_std)


def feedforward_peak(context: ControllerContext) -> tuple[np.ndarray, np.ndarray]:
    """(max_k |τ_ff| (n,), N | N·m; max_k |q̈_d| (n,), m/s² | rad/s²) along the
    reference (module docstring, item 3); zeros without a reference."""
    ref, n = context.reference, context.n
    if ref is None:
        return np.zeros(n), np.zeros(n)
    cached = getattr(context, "_feedforward_peak", None)
    if cached is not None and cached[0] is ref:
        return cached[1], cached[2]
    ddq = np.asarray(ref.ddq, float)
    N = len(ddq)
    if N <= FEEDFORWARD_SAMPLES:
        ks = np.arange(N)
    else:
        top = np.argsort(-np.abs(ddq).max(axis=1))[:FEEDFORWARD_SAMPLES // 2]
        ks = np.union1d(top, np.linspace(0, N - 1, FEEDFORWARD_SAMPLES // 2).astype(int))
    model = context.model
    peak = np.zeros(n)
    for k in ks:
        q, dq, a = (np.asarray(x[k], float) for x in (ref.q, ref.dq, ref.ddq))
        if getattr(model, "custom_pi", False):
            tau = model.slotine_li(q, dq, dq, a) @ model.pi + model.armature * a
        else:
            tau = model.inverse_dynamics(q, dq, a)
        peak = np.maximum(peak, np.abs(tau))
    acc = np.abs(ddq).max(axis=0) if N else np.zeros(n)
    context._feedforward_peak = (ref, peak, acc)         # type: ignore[attr-defined]  # a cache on the context
    return peak, acc


def _largest(ok: Callable[[float], bool], hi: float) -> float | None:
    """The largest ω in [_W_MIN, hi] with ok(ω) (ok true below a threshold
    and false above it), by bisection on log ω; None if ok(_W_MIN) fails."""
    if ok(hi):
        return hi
    lo = _W_MIN
    if not ok(lo):
        return None
    for _ in range(80):
        mid = np.sqrt(lo * hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
        if hi / lo < 1 + 1e-9:
            break
    return lo


def choose(context: ControllerContext, controller: str, *,
           count_gain: Callable[[float], np.ndarray],
           pd_gains: Callable[[float], tuple[np.ndarray, np.ndarray]],
           crossover: float, estimator: VelocityEstimator) -> RuleChoice:
    """The rule's ω for one controller (module docstring).

    Parameters
    ----------
    context : ControllerContext
        Mechanism, controller model, Δt (s), force limits (N | N·m),
        reference, encoders.
    controller : str
        The controller's name (for messages).
    count_gain : callable
        ω (rad/s) → K_c (n × n): the force change at drive i (N | N·m) per
        unit reading step at encoder j (m | rad), at once.
    pd_gains : callable
        ω → (K_p, K_d) (n × n, N/m and N·s/m | N·m/rad and N·m·s/rad): the
        loop's position and velocity gains, in force units.
    crossover : float
        c₀ = K_d/(m̂ ω) of the rule on a decoupled inertia (3 for pid, 2
        for the others; dimensionless).
    estimator : VelocityEstimator
        The controller's estimator of ė (its cut-off f_c, Hz).

    Returns
    -------
    RuleChoice

    Raises
    ------
    InputValueError
        No ω > 0 keeps the chatter within the ripple bound (a count too
        coarse for these drives); the message names the count and the bound.
    """
    dt = float(context.dt)
    lim = np.broadcast_to(np.asarray(context.force_limit, float), (context.n,))
    H0 = start_inertia(context)
    delta = encoder_step(context)
    bound = RIPPLE_FRACTION * float(np.min(lim))

    def chatter(w: float) -> float:
        return float(delta * np.linalg.norm(np.atleast_2d(count_gain(w)), axis=1).max())

    if delta > 0 and np.isfinite(bound):
        w_chatter = _largest(lambda w: chatter(w) <= bound, _W_MAX)
        if w_chatter is None:
            raise InputValueError(
                f"{controller}: no bandwidth keeps the encoder chatter at rest within the ripple "
                f"bound {bound:.4g} (1 % of the smallest force limit): one count of {delta:.3g} "
                f"moves the force by {chatter(_W_MIN):.4g} even at ω → 0; give the gains "
                "(--set bandwidth=..., or the experiment's controllers: entry)")
    else:
        w_chatter = np.inf
    lam_max = float(np.max(np.linalg.eigvals(np.linalg.solve(H0, pd_gains(1.0)[1])).real))
    c = float(np.sqrt(crossover * max(lam_max, crossover)))
    wc_max = min(CROSSOVER_DT / dt, np.pi * estimator.cutoff_hz)
    w_sampling = wc_max / c
    tff, acc = feedforward_peak(context)
    e, de = 0.5 * acc * dt ** 2, 0.5 * acc * dt

    def force_ok(w: float) -> bool:
        Kp, Kd = pd_gains(w)
        return bool(np.all(tff + np.abs(Kp) @ e + np.abs(Kd) @ de <= lim))

    note = ""
    if np.all(tff <= lim):
        found = _largest(force_ok, _W_MAX)
        w_force = np.inf if found is None or found >= _W_MAX else found
    else:
        w_force = np.inf
        i = int(np.argmax(tff - lim))
        note = (f"the path's feed-forward force {tff[i]:.4g} exceeds drive {i + 1}'s limit "
                f"{lim[i]:.4g}: the drives will saturate at any bandwidth")
    limits = {"chatter": w_chatter, "sampling": w_sampling, "force": w_force}
    binding = min(limits, key=lambda k: limits[k])
    w = float(limits[binding])
    Kc = np.atleast_2d(count_gain(w))
    return RuleChoice(w, float(w_chatter), float(w_sampling), float(w_force), binding, delta, bound,
                      chatter(w) if delta > 0 else 0.0, c, note,
                      tuple(tuple(float(x) for x in row) for row in Kc))
