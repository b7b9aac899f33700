"""A-S against adaptive control: the coupling term's force and the plant effects that separate them.

The thesis's adaptive controller is its A-S controller with Γ = 0 (§5.4.1:
"an adaptive controller with the same control law of the A-S controller
except with Γ = 0"). With the errors of :mod:`prr_dyn.control.synchronized`,
e* = e + Γ ε (3.6) and the law (3.10) τ = Ĥ dū/dt + Ĉ ū + Ĝ − K_r r̄ − K_e e*,
r̄ = ė + Λ e*, the feedback is

    −K_r ė − (K_r Λ + K_e) e − (K_r Λ + K_e) Γ ε,

and its last term is the **coupling force** f_c = −(K_r Λ + K_e) Γ ε (N),
the only feedback the synchronization error ε (3.5) adds
(:func:`coupling_force`; the coupling also enters the feedforward through
dū/dt = q̈^d − Λ ė*̂, as −Ĥ Λ Γ times the estimate of ε̇, which this force
leaves out). Its share of the control force over a run
(:func:`coupling_share`): rms_k ‖f_c,k‖ / rms_k ‖τ_k‖ and
max_k ‖f_c,k‖ / max_k ‖τ_k‖ (τ the commanded force).

**Effects one at a time** (:data:`EFFECTS`): the ``lab`` plant with one of its
parts switched off (friction beyond the declared, computation delay, drive
lag, calibration errors, carried-mass draw), the rest as identified, so that
a paired comparison of A-S and adaptive on each says which parts make the
two laws differ.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from prr_dyn.errors import InputValueError

__all__ = ["coupling_force", "coupling_share", "EFFECTS", "effect_off"]


def coupling_force(ctrl, eps) -> np.ndarray:
    """f_c = −(K_r Λ + K_e) Γ ε per sample (N | N m).

    Parameters
    ----------
    ctrl : Synchronized
        A synchronized-law controller (``sync``, ``as``, ``adaptive``): its
        ``lam`` Λ (1/s), ``gamma`` Γ (s) (n values each), ``kr`` K_r
        (N s/m) and ``ke`` K_e (N/m) (n × n).
    eps : array_like, shape (N, n)
        The synchronization error ε of every sample (m/s | rad/s), as the
        compiled law logs it (``eps``).

    Returns
    -------
    ndarray, shape (N, n)
    """
    eps = np.asarray(eps, float)
    n = np.size(ctrl.lam)
    if eps.ndim != 2 or eps.shape[1] != n:
        raise InputValueError(f"coupling_force: eps must be (N, {n}), got {eps.shape}")
    K = np.asarray(ctrl.kr) @ np.diag(ctrl.lam) + np.asarray(ctrl.ke)
    return -(eps * np.asarray(ctrl.gamma)) @ K.T


def coupling_share(ctrl, eps, tau) -> dict:
    """The coupling force's share of the commanded force ``tau`` (N, n)
    over a run: ``rms`` (rms ‖f_c‖ / rms ‖τ‖) and ``peak`` (max ‖f_c‖ /
    max ‖τ‖), fractions; a run without force is an
    :class:`~prr_dyn.errors.InputValueError`."""
    fc = np.linalg.norm(coupling_force(ctrl, eps), axis=1)
    t = np.linalg.norm(np.asarray(tau, float), axis=1)
    if t.shape != fc.shape:
        raise InputValueError(f"coupling_share: tau has {t.size} samples, eps {fc.size}")
    if not np.any(t > 0):
        raise InputValueError("coupling_share: the run commands no force")
    return {"rms": float(np.sqrt(np.mean(fc ** 2) / np.mean(t ** 2))), "peak": float(fc.max() / t.max())}


def _no_friction(setup, plant):
    from prr_dyn.simulation.plants import lab_friction
    return replace(plant, friction=lab_friction(setup.mech, 0.0, setup.dt, 0.0))


#: effect → (what is switched off, function(setup, lab plant) → plant without it).
EFFECTS = {
    "friction": ("the added drive friction (Coulomb, break-away, viscous); the declared viscous damping stays",
                 _no_friction),
    "delay": ("the computation delay", lambda setup, plant: replace(plant, delay=0)),
    "drive_lag": ("the drives' current-loop lag", lambda setup, plant: replace(plant, drive_lag=0.0)),
    "geometry": ("the geometric calibration errors", lambda setup, plant: replace(plant, geometry=None)),
    "payload": ("the ±2 % carried-mass draw", lambda setup, plant: replace(plant, pi=setup.plant.pi)),
}


def effect_off(setup, plant, effect: str):
    """``plant`` (a ``lab`` plant of ``setup``) with ``effect`` of :data:`EFFECTS` switched off."""
    if effect not in EFFECTS:
        raise InputValueError(f"unknown effect {effect!r} (known: {', '.join(EFFECTS)})")
    return EFFECTS[effect][1](setup, plant)
