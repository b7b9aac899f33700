"""Sample controllers of the convex synchronized (C-S) design, (6.20)-(6.43),
(6.61)-(6.72), and their closed loops as state-space objects.

Feedback linearization (6.21), with the model's Ĥ, Ĉ, Ĝ (6.44),

    τ_a = Ĥ(q)(q̈^d + v) + Ĉ(q, q̇) q̇ + Ĝ(q),

leaves q̈ = q̈^d + v + ς (6.49), ς the perturbation (6.48). With
p = (q, q̇), g = (q^d, q̇^d), r = q̈^d, the augmented plant (6.61)-(6.62) is

    ṗ = A p + B r + B ς + B v,     A = [0 I; 0 0],  B = [0; I]      (6.25)
    z = (p, δ),  δ = v,            y = p − g = (e, ė)

with exogenous input w = (g, r, ς) (4n) and control input u = v (n).

A sample controller is the synchronized PD (6.86)-(6.87) with **negative**
feedback (docs/departures.md §6: the printed (6.29)-(6.34), (6.86)-(6.87) are
positive feedback; Appendix B's loops have poles at +1.33, +1.52, +1.71):

    v = −(K_p + K_d s)(I + σS) e = −K̂ y,   K̂ = [K_p M, K_d M],  M = I + σS   (6.33)

a static gain on y, so the thesis's (6.3) controller is K = −K̂ (6.41). The
closed loop (6.42) w → z is the 3n × 4n system :func:`closed_loop`; its blocks
are the thesis's H̄ (6.43) (z̃ = p, w̃ = (g, r), 2n × 3n) and the robustness
maps (6.69)-(6.72), T* = H̄_δς (6.67) the n × n map ς → δ.

Units (SI): K_p in 1/s², K_d in 1/s (v is an acceleration, m/s²), σ in m.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

from .statespace import DiscreteStateSpace, StateSpace, lft


@dataclass(frozen=True)
class Channels:
    """Index sets of the augmented plant (6.62) for n joints; ``discrete``:
    of the 1 kHz plant of :mod:`.sampled` (w = (r, ς, n), z = (e, ė, δ))."""
    n: int
    discrete: bool = False

    @classmethod
    def of(cls, cl, n: int) -> Channels:
        """The channels of closed loop ``cl`` (by its time domain)."""
        return cls(n, isinstance(cl, DiscreteStateSpace))

    # inputs w = (g, r, ς) (continuous) or (r, ς, n) (discrete), then u
    @property
    def w_varsigma(self):
        return slice(self.n, 2 * self.n) if self.discrete else slice(3 * self.n, 4 * self.n)

    @property
    def w_tilde(self):
        """w̃ = (g, r): the thesis's H̄ inputs (6.35); discrete: r."""
        return slice(0, self.n) if self.discrete else slice(0, 3 * self.n)

    @property
    def w_error(self):
        """The inputs the test signal drives: ς (continuous, g = N r is
        tracked exactly), (r, ς) (discrete)."""
        return slice(0, 2 * self.n) if self.discrete else self.w_varsigma

    @property
    def w_noise(self):
        """The encoder's reading error n (discrete loop only)."""
        if not self.discrete:
            raise InputValueError("the continuous loop has no encoder input")
        return slice(2 * self.n, 3 * self.n)

    # outputs z = (p, δ), then y
    @property
    def z_q(self):
        return slice(0, self.n)

    @property
    def z_p(self):
        return slice(0, 2 * self.n)

    @property
    def z_delta(self):
        return slice(2 * self.n, 3 * self.n)


def augmented_plant(n: int) -> StateSpace:
    """The augmented feedback-linearized plant (6.62): inputs (g, r, ς, v),
    outputs (p, δ, y), states p = (q, q̇)."""
    if int(n) != n or n < 1:
        raise InputValueError(f"n must be a positive integer, got {n!r}")
    n = int(n)
    I, Z = np.eye(n), np.zeros((n, n))
    A = np.block([[Z, I], [Z, Z]])
    B = np.vstack([Z, I])
    Bw = np.hstack([np.zeros((2 * n, 2 * n)), B, B])
    Bu = B
    C = np.vstack([np.eye(2 * n), np.zeros((n, 2 * n)), np.eye(2 * n)])
    D = np.zeros((5 * n, 5 * n))
    D[2 * n:3 * n, 4 * n:] = I                      # δ = v
    D[3 * n:, :2 * n] = -np.eye(2 * n)             # y = p − g
    return StateSpace(A, np.hstack([Bw, Bu]), C, D)


def plant_yu(n: int) -> StateSpace:
    """P_yu = N(s) (6.28), (6.40): v → y, 2n × n."""
    P = augmented_plant(n)
    return P.sub(slice(3 * n, 5 * n), slice(4 * n, 5 * n))


@dataclass(frozen=True)
class SampleController:
    """A synchronized PD sample controller v = −(K_p + K_d s)(I + σS)e (6.87).

    kp (1/s²), kd (1/s): diagonals of K_p, K_d; coupling: I + σS (6.19)."""
    name: str
    kp: np.ndarray
    kd: np.ndarray
    coupling: np.ndarray

    def __post_init__(self):
        M = np.asarray(self.coupling, float)
        n = M.shape[0]
        kp = np.broadcast_to(np.asarray(self.kp, float), (n,)).copy()
        kd = np.broadcast_to(np.asarray(self.kd, float), (n,)).copy()
        if not (np.all(np.isfinite(kp)) and np.all(kp > 0) and np.all(np.isfinite(kd)) and np.all(kd > 0)):
            raise InputValueError(f"sample {self.name!r}: K_p and K_d must be positive definite "
                                  f"diagonals, got kp={self.kp!r}, kd={self.kd!r}")
        object.__setattr__(self, "kp", kp)
        object.__setattr__(self, "kd", kd)
        object.__setattr__(self, "coupling", M)

    @property
    def n(self) -> int:
        return self.coupling.shape[0]

    @property
    def gain(self) -> np.ndarray:
        """K̂ = [K_p (I + σS), K_d (I + σS)] (6.33), n × 2n; v = −K̂ y."""
        return np.hstack([self.kp[:, None] * self.coupling, self.kd[:, None] * self.coupling])

    def controller(self, dt: float | None = None) -> StateSpace:
        """K = −K̂ in the convention u = K y (6.3), (6.41); ``dt`` (s): the
        same static gain as a discrete system of that sample time."""
        return StateSpace.static(-self.gain) if dt is None else DiscreteStateSpace.static(-self.gain, dt)

    def closed_loop(self, plant: StateSpace | None = None) -> StateSpace:
        """The augmented closed loop w → z (6.42), (6.54)-(6.57) with ``plant``
        (default the continuous (6.62); a :func:`.sampled.discrete_plant`
        gives the 1 kHz loop)."""
        dt = plant.dt if isinstance(plant, DiscreteStateSpace) else None
        return closed_loop(self.controller(dt), self.n, plant)



def closed_loop(K: StateSpace, n: int, plant: StateSpace | None = None) -> StateSpace:
    """LFT of the augmented plant (default (6.62)) with u = K y: w → z (3n)."""
    return lft(augmented_plant(n) if plant is None else plant, K, n_y=2 * n, n_u=n)


def thesis_H(cl: StateSpace, n: int) -> StateSpace:
    """The thesis's H̄ (6.43): w̃ = (g, r) → p, 2n × 3n."""
    ch = Channels.of(cl, n)
    return cl.sub(ch.z_p, ch.w_tilde)


def T_star(cl: StateSpace, n: int) -> StateSpace:
    """T* = H̄_δς (6.67), (6.72): ς → δ = v, n × n."""
    ch = Channels.of(cl, n)
    return cl.sub(ch.z_delta, ch.w_varsigma)


def noise_map(cl: StateSpace, n: int) -> StateSpace:
    """n → e (n × n) of a discrete closed loop: the joint error the encoder's
    reading error causes (:mod:`.noise`)."""
    ch = Channels.of(cl, n)
    return cl.sub(ch.z_q, ch.w_noise)


def error_map(cl: StateSpace, n: int) -> StateSpace:
    """ς → e (n × n): the joint error caused by the perturbation. For a
    consistent reference (g = N r) the nominal loop tracks exactly (the
    feedforward q̈^d of (6.21)), so e = (this map) ς for every closed loop of
    the family, including the convex combinations. Discrete loop
    (:mod:`.sampled`): (r, ς) → e, n × 2n."""
    ch = Channels.of(cl, n)
    return cl.sub(ch.z_q, ch.w_error)
