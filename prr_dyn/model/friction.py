"""Drive friction of the actuated joints: viscous, Coulomb and Stribeck.

The thesis's laboratory drives have friction its model leaves out (ch. 5
names estimating it as future work). Per actuated joint i, with velocity
v = q̇_a,i (m/s | rad/s), the friction force opposing the motion is

    f(v) = b v + s(v) [F_c + (F_s − F_c) e(v)],
    s(v) = tanh(v / ε),        e(v) = exp(−(v / v_s)²),

b the viscous coefficient (N s/m | N m s/rad), F_c the Coulomb and F_s the
static (break-away) friction (N | N m), v_s the Stribeck velocity and ε the
smoothing velocity (m/s | rad/s). ``tanh(v/ε)`` replaces sign(v) so that the
plant's right-hand side stays smooth for the Runge-Kutta integrator; v_s
and ε are *declared* (they enter nonlinearly), b, F_c and F_s are
*linear*:

    f(v) = [v,  s(1 − e),  s e] · [b, F_c, F_s]ᵀ          (the friction basis)

which is how friction enters the regressor, Y θ with θ ∋ (b, F_c, F_s), and
so the adaptive law and least-squares identification estimate it.

Every function here takes numpy arrays or CasADi symbols alike.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["DriveFriction", "friction_basis", "friction_force", "BASIS_NAMES"]

#: Names of the three linear friction coefficients, in basis order.
BASIS_NAMES = ("viscous", "coulomb", "static")


def _ops(v):
    # CasADi only for CasADi input: the model layer never imports it (prr_dyn.model.backend)
    if type(v).__module__.split(".")[0] == "casadi":
        import casadi
        return casadi
    return np


def friction_basis(v, stribeck_velocity, smoothing):
    """The friction basis Φ(v) = [v, s(1 − e), s e] per joint, shape (n, 3)
    for numpy input (a list of three (n, 1) columns horizontally stacked for
    CasADi): f = Φ(v) [b, F_c, F_s]ᵀ row by row. ``v`` (n,) velocities,
    ``stribeck_velocity`` v_s and ``smoothing`` ε (n,) or scalars, > 0."""
    xp = _ops(v)
    s = xp.tanh(v / smoothing)
    e = xp.exp(-(v / stribeck_velocity) ** 2)
    if xp is not np:
        return xp.horzcat(v, s * (1 - e), s * e)
    return np.stack([v, s * (1 - e), s * e], axis=-1)


def friction_force(v, viscous, coulomb, static, stribeck_velocity, smoothing):
    """f(v) = b v + tanh(v/ε) [F_c + (F_s − F_c) exp(−(v/v_s)²)] per joint
    (N | N m), the force the drive loses to friction at velocity ``v``."""
    xp = _ops(v)
    s = xp.tanh(v / smoothing)
    e = xp.exp(-(v / stribeck_velocity) ** 2)
    return viscous * v + s * (coulomb + (static - coulomb) * e)


def _vector(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, float)
    a = np.full(n, float(a)) if a.ndim == 0 else a
    if a.shape != (n,):
        raise InputValueError(f"friction {name}: expected {n} values (one per actuated joint), "
                              f"got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputValueError(f"friction {name} holds NaN or inf: {a}")
    return a


@dataclass(frozen=True)
class DriveFriction:
    """Friction of the n actuated drives, (n,) arrays in SI units:
    ``viscous`` b (N s/m | N m s/rad), ``coulomb`` F_c and ``static`` F_s
    (N | N m), ``stribeck_velocity`` v_s and ``smoothing`` ε (m/s | rad/s).
    b, F_c, F_s ≥ 0 and v_s, ε > 0, else :class:`~prr_dyn.errors.InputValueError`
    naming the coefficient and joint."""
    viscous: np.ndarray
    coulomb: np.ndarray
    static: np.ndarray
    stribeck_velocity: np.ndarray
    smoothing: np.ndarray

    #: Default Stribeck velocity (m/s | rad/s) where none is declared.
    DEFAULT_STRIBECK_VELOCITY = 0.01
    #: Default smoothing velocity ε (m/s | rad/s): far below the velocities
    #: of any trajectory, and far above the integrator's resolution.
    DEFAULT_SMOOTHING = 1e-3

    @classmethod
    def make(cls, n: int, viscous=0.0, coulomb=0.0, static=None, stribeck_velocity=None,
             smoothing=None, joints=None) -> DriveFriction:
        """Broadcast scalars to n joints and check signs; ``static`` defaults
        to ``coulomb`` (no Stribeck dip), v_s and ε to the class defaults.
        ``joints`` (names) only make the error messages name the joint."""
        b = _vector(viscous, n, "viscous")
        fc = _vector(coulomb, n, "coulomb")
        fs = fc.copy() if static is None else _vector(static, n, "static")
        vs = _vector(cls.DEFAULT_STRIBECK_VELOCITY if stribeck_velocity is None
                     else stribeck_velocity, n, "stribeck_velocity")
        eps = _vector(cls.DEFAULT_SMOOTHING if smoothing is None else smoothing, n, "smoothing")
        names = list(joints) if joints is not None else [f"joint {i}" for i in range(n)]
        for label, a, strict in (("viscous", b, False), ("coulomb", fc, False),
                                 ("static", fs, False), ("stribeck_velocity", vs, True),
                                 ("smoothing", eps, True)):
            bad = np.flatnonzero(a <= 0 if strict else a < 0)
            if bad.size:
                i = int(bad[0])
                need = "> 0" if strict else ">= 0"
                raise InputValueError(f"friction {label} of {names[i]} is {a[i]:g}; it must be {need}")
        return cls(b, fc, fs, vs, eps)

    @classmethod
    def none(cls, n: int) -> DriveFriction:
        """No friction (b = F_c = F_s = 0)."""
        return cls.make(n)

    @property
    def n(self) -> int:
        return self.viscous.size

    @property
    def coefficients(self) -> np.ndarray:
        """The linear coefficients per joint, (n, 3): [b, F_c, F_s]."""
        return np.stack([self.viscous, self.coulomb, self.static], axis=-1)

    def force(self, v):
        """:func:`friction_force` at velocities ``v`` (n,)."""
        return friction_force(v, self.viscous, self.coulomb, self.static,
                              self.stribeck_velocity, self.smoothing)

    def basis(self, v):
        """:func:`friction_basis` at velocities ``v`` (n,) with this v_s, ε."""
        return friction_basis(v, self.stribeck_velocity, self.smoothing)
