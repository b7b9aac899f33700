"""Tracking metrics as the thesis reports them (Tables 4.2-5.6), units in the names.

Errors are reference minus *true* plant value (not the encoder reading):
joint errors e = q_d − q_a, pose errors x_d − x(q) with x from the forward
kinematics of the true closed configuration. Over the whole run:

* ``max_abs_error_<c>_mm`` / ``rms_error_<c>_mm`` for a position task
  coordinate c (x, y, z); ``max_abs_error_phi_deg`` / ``rms_error_phi_deg``
  for the planar angle (``<c>_deg`` per rotation-vector component if there
  are several angles, :mod:`prr_dyn.model.kinematics`);
* ``max_position_error_mm``: max over t of the Euclidean distance of the
  desired and the actual task-frame positions (all position coordinates);
* ``max_orientation_error_deg`` (spatial tasks with rx, ry and rz): max
  over t of the angle of the relative rotation of the desired and the
  actual orientations, ‖log₃(exp(r_d) exp(r)ᵀ)‖
  (:func:`prr_dyn.model.kinematics.orientation_error`); for a planar task
  it is the planar angle's ``max_abs_error_phi_deg``;
* ``max_abs_error_q<i>_mm`` / ``rms_error_q<i>_mm`` per actuated joint
  (``_deg`` for a revolute one), and the lists ``max_abs_error_q_mm``,
  ``rms_error_q_mm`` (one per joint);
* ``peak_force_N`` (max |τ| applied, all joints; N m for revolute drives),
  ``peak_force_per_joint_N``, ``saturated_fraction`` (share of samples with
  any joint at its limit);
* ``max_closure_residual`` (m: max |Φ(q)| over the run, the loop-closure
  drift) and ``max_velocity_constraint_residual`` (m/s: max |K T q̇_a|);
* ``final_abs_error_q_mm``: |e| at the last sample (the end of the dwell).
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError
from prr_dyn.model.kinematics import orientation_error, spatial_orientation

__all__ = ["compute", "task_metric_names", "joint_metric_names", "time_in_band"]


def _is_prismatic(mech):
    return list(~mech.revolute_v[mech.idx_a])


def task_metric_names(mech) -> list:
    """(coordinate key, unit, scale) per task coordinate."""
    coords = mech.task_coordinates
    n_ang = sum(c.startswith("r") for c in coords)
    out = []
    for c in coords:
        if c.startswith("r"):
            out.append(("phi" if n_ang == 1 else c, "deg", 180 / np.pi))
        else:
            out.append((c, "mm", 1e3))
    return out


def joint_metric_names(mech) -> list:
    return [(f"q{i + 1}", "mm" if p else "deg", 1e3 if p else 180 / np.pi)
            for i, p in enumerate(_is_prismatic(mech))]


def compute(mech, result, reference, force_limit=None) -> dict:
    """The metrics of a :class:`~prr_dyn.simulation.simulator.SimResult` against its
    :class:`~prr_dyn.simulation.trajectory.Reference` (a dict of floats and lists)."""
    out = {}
    ex = reference.x - result.pose
    for k, (c, unit, s) in enumerate(task_metric_names(mech)):
        e = ex[:, k]
        if unit == "deg":
            e = (e + np.pi) % (2 * np.pi) - np.pi
        out[f"max_abs_error_{c}_{unit}"] = float(np.abs(e).max() * s)
        out[f"rms_error_{c}_{unit}"] = float(np.sqrt(np.mean(e ** 2)) * s)
    pos = [k for k, (c, unit, _) in enumerate(task_metric_names(mech)) if unit == "mm"]
    if pos:
        out["max_position_error_mm"] = float(np.linalg.norm(ex[:, pos], axis=1).max() * 1e3)
    if spatial_orientation(mech) and {"rx", "ry", "rz"} <= set(mech.task_coordinates):
        rows = [mech.task_coordinates.index(c) for c in ("rx", "ry", "rz")]
        ang = [orientation_error(xd[rows], x[rows]) for xd, x in zip(reference.x, result.pose)]
        out["max_orientation_error_deg"] = float(np.max(ang) * 180 / np.pi)
    eq = reference.q - result.q
    mx, rms, fin = [], [], []
    for i, (c, unit, s) in enumerate(joint_metric_names(mech)):
        out[f"max_abs_error_{c}_{unit}"] = float(np.abs(eq[:, i]).max() * s)
        out[f"rms_error_{c}_{unit}"] = float(np.sqrt(np.mean(eq[:, i] ** 2)) * s)
        mx.append(out[f"max_abs_error_{c}_{unit}"])
        rms.append(out[f"rms_error_{c}_{unit}"])
        fin.append(float(abs(eq[-1, i]) * s))
    unit = joint_metric_names(mech)[0][1]
    out[f"max_abs_error_q_{unit}"] = mx
    out[f"rms_error_q_{unit}"] = rms
    out[f"final_abs_error_q_{unit}"] = fin
    tau = result.tau[:-1] if result.tau.shape[0] > 1 else result.tau
    out["peak_force_N"] = float(np.abs(tau).max())
    out["peak_force_per_joint_N"] = np.abs(tau).max(axis=0).tolist()
    if force_limit is not None:
        lim = np.asarray(force_limit, float)
        out["saturated_fraction"] = float(np.mean(np.any(np.abs(result.tau_cmd[:-1]) >= lim, axis=1))) \
            if tau.shape[0] else 0.0
    out["max_closure_residual"] = float(np.max(result.closure_residual))
    out["max_velocity_constraint_residual"] = float(np.max(result.velocity_residual))
    return out


def time_in_band(t, values, target, band: float) -> np.ndarray:
    """Per column of ``values`` (N, p) sampled at ``t`` (N,) (s): the time
    from which on |values − target| ≤ band · |target| at every later
    sample (s; ``band`` relative, e.g. 0.05; ``target`` (p,)): t[0] if it
    never leaves the band, inf if it is outside at the last sample, NaN
    where the target is 0 (no relative band)."""
    t, x = np.asarray(t, float), np.asarray(values, float)
    target = np.asarray(target, float)
    if x.ndim != 2 or x.shape != (t.size, target.size):
        raise InputValueError(f"time_in_band: values must be ({t.size}, {target.size}), got {x.shape}")
    out = np.full(target.size, np.nan)
    for i in np.flatnonzero(target != 0):
        outside = np.flatnonzero(np.abs(x[:, i] - target[i]) > band * abs(target[i]))
        out[i] = t[0] if outside.size == 0 else (np.inf if outside[-1] == t.size - 1
                                                  else t[outside[-1] + 1])
    return out
