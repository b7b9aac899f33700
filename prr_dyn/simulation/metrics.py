"""Tracking metrics as the thesis reports them (Tables 4.2-5.6), units in the names.

Errors are reference minus *true* plant value (not the encoder reading):
joint errors e = q_d − q_a, pose errors x_d − x(q) with x from the forward
kinematics of the true closed configuration. Every name ends in its unit,
chosen by the kind of the quantity: mm for a translation (a position task
coordinate, a prismatic joint), deg for a rotation (an angle task
coordinate, a revolute joint), N for the force of a prismatic drive, Nm
(N·m) for the torque of a revolute drive. The simulation is SI (m, rad, N,
N·m); only these names are converted. Over the whole run:

* ``max_abs_error_<c>_<unit>`` / ``rms_error_<c>_<unit>`` per task
  coordinate c, named as the model's ``<task coordinates>`` name it (x, y,
  z in mm; rx, ry, rz in deg, one per rotation-vector component,
  :mod:`prr_dyn.model.kinematics`);
* ``max_abs_measured_error_<c>_<unit>`` per task coordinate c: the pose
  error as joint encoders measure it, x_d − x̂ with x̂ the forward
  kinematics of the actuated joints' positions on the *nominal* geometry
  (a machine whose sensors measure only its active joints, as the
  thesis's P-R-R, §4.2, sees no calibration error in its pose errors), to
  first order J_x(x_d)(q_d − q_a) with J_x = J_p⁻¹ of the reference
  (:func:`measured_pose_errors`; the second-order term is |e_q|/L of it,
  under 2 % for the P-R-R's errors below 2 mm on links of ~0.1 m);
* ``max_position_error_mm``: max over t of the Euclidean distance of the
  desired and the actual task-frame positions (all position coordinates);
* ``max_orientation_error_deg`` (spatial tasks with rx, ry and rz): max
  over t of the angle of the relative rotation of the desired and the
  actual orientations, ‖log₃(exp(r_d) exp(r)ᵀ)‖
  (:func:`prr_dyn.model.kinematics.orientation_error`);
* ``max_abs_error_q<i>_<unit>`` / ``rms_error_q<i>_<unit>`` per actuated
  joint i (mm for a prismatic joint, deg for a revolute one); the lists
  ``max_abs_error_q_<unit>``, ``rms_error_q_<unit>``,
  ``final_abs_error_q_<unit>`` (|e| at the last sample, the end of the
  dwell) over the joints of that unit, in joint order, and
  ``max_joint_error_<unit>``, the largest entry of ``max_abs_error_q_<unit>``
  (a mechanism with both joint kinds has both sets);
* ``peak_force_q<i>_N`` (prismatic drive) or ``peak_torque_q<i>_Nm``
  (revolute drive): max |τ_i| applied; ``peak_force_N`` / ``peak_torque_Nm``:
  the largest over the drives of that kind; ``saturated_fraction`` (share of
  samples with any joint at its limit);
* ``max_closure_residual`` (m: max |Φ(q)| over the run, the loop-closure
  drift) and ``max_velocity_constraint_residual`` (m/s: max |K T q̇_a|).
"""
from __future__ import annotations

import numpy as np

from prr_dyn.errors import InputValueError
from prr_dyn.model.kinematics import orientation_error, spatial_orientation

__all__ = ["compute", "task_metric_names", "joint_metric_names", "drive_metric_names",
           "time_in_band", "measured_pose_errors"]

MM, DEG = 1e3, 180 / np.pi


def _is_prismatic(mech):
    return list(~mech.revolute_v[mech.idx_a])


def task_metric_names(mech) -> list:
    """(coordinate, unit, scale) per task coordinate of ``mech``.

    Parameters
    ----------
    mech : Mechanism
        Its ``task_coordinates`` (the model's ``<task coordinates>``) name
        the coordinates.

    Returns
    -------
    list of (str, str, float)
        The coordinate's name as the model gives it (e.g. ``"rz"``), the unit
        of its metrics (``"mm"`` for x, y, z; ``"deg"`` for rx, ry, rz) and
        the factor from SI (m, rad) to that unit.
    """
    return [(c, "deg", DEG) if c.startswith("r") else (c, "mm", MM)
            for c in mech.task_coordinates]


def joint_metric_names(mech) -> list:
    """(name, unit, scale) per actuated joint of ``mech``.

    Returns
    -------
    list of (str, str, float)
        ``"q<i>"`` (i from 1), the unit of its errors (``"mm"`` for a
        prismatic joint, ``"deg"`` for a revolute one) and the factor from SI
        (m, rad) to that unit.
    """
    return [(f"q{i + 1}", "mm" if p else "deg", MM if p else DEG)
            for i, p in enumerate(_is_prismatic(mech))]


def drive_metric_names(mech) -> list:
    """(quantity, unit) per drive (actuated joint) of ``mech``.

    Returns
    -------
    list of (str, str)
        ``("force", "N")`` for a prismatic drive, ``("torque", "Nm")`` (N·m)
        for a revolute one; the simulation's τ is in these SI units already.
    """
    return [("force", "N") if p else ("torque", "Nm") for p in _is_prismatic(mech)]


def measured_pose_errors(reference, q):
    """Pose errors as the actuated joints' encoders measure them, to first order.

    Parameters
    ----------
    reference : Reference
        Its ``q`` (N, n) and ``Jp`` (N, n, m), q̇ = J_p ẋ (4.7) on the
        nominal geometry.
    q : ndarray, shape (N, n)
        The actuated joints' positions (m | rad).

    Returns
    -------
    ndarray, shape (N, m), or None
        J_x (q_d − q_a) per sample (m | rad), J_x = J_p⁺ (the inverse of a
        square J_p), cached on the reference; None if the reference has no
        finite J_p of that shape.
    """
    Jp = getattr(reference, "Jp", None)
    q = np.asarray(q, float)
    if Jp is None or np.ndim(Jp) != 3 or Jp.shape[:2] != q.shape or not np.all(np.isfinite(Jp)):
        return None
    Jx = reference.__dict__.get("_measured_Jx")
    if Jx is None:
        Jx = np.linalg.pinv(Jp)
        reference.__dict__["_measured_Jx"] = Jx
    return np.einsum("kij,kj->ki", Jx, reference.q - q)


def compute(mech, result, reference, force_limit=None) -> dict:
    """The metrics of a :class:`~prr_dyn.simulation.simulator.SimResult` against its
    :class:`~prr_dyn.reference.trajectory.Reference` (a dict of floats and lists)."""
    out = {}
    ex = reference.x - result.pose
    for k, (c, unit, s) in enumerate(task_metric_names(mech)):
        e = ex[:, k]
        if unit == "deg":
            e = (e + np.pi) % (2 * np.pi) - np.pi
        out[f"max_abs_error_{c}_{unit}"] = float(np.abs(e).max() * s)
        out[f"rms_error_{c}_{unit}"] = float(np.sqrt(np.mean(e ** 2)) * s)
    em = measured_pose_errors(reference, result.q)
    if em is not None:
        for k, (c, unit, s) in enumerate(task_metric_names(mech)):
            out[f"max_abs_measured_error_{c}_{unit}"] = float(np.abs(em[:, k]).max() * s)
    pos = [k for k, (c, unit, _) in enumerate(task_metric_names(mech)) if unit == "mm"]
    if pos:
        out["max_position_error_mm"] = float(np.linalg.norm(ex[:, pos], axis=1).max() * MM)
    if spatial_orientation(mech) and {"rx", "ry", "rz"} <= set(mech.task_coordinates):
        rows = [mech.task_coordinates.index(c) for c in ("rx", "ry", "rz")]
        ang = [orientation_error(xd[rows], x[rows]) for xd, x in zip(reference.x, result.pose, strict=True)]
        out["max_orientation_error_deg"] = float(np.max(ang) * DEG)
    eq = reference.q - result.q
    by_unit: dict = {}
    for i, (c, unit, s) in enumerate(joint_metric_names(mech)):
        out[f"max_abs_error_{c}_{unit}"] = float(np.abs(eq[:, i]).max() * s)
        out[f"rms_error_{c}_{unit}"] = float(np.sqrt(np.mean(eq[:, i] ** 2)) * s)
        lists = by_unit.setdefault(unit, ([], [], []))
        lists[0].append(out[f"max_abs_error_{c}_{unit}"])
        lists[1].append(out[f"rms_error_{c}_{unit}"])
        lists[2].append(float(abs(eq[-1, i]) * s))
    for unit, (mx, rms, fin) in by_unit.items():
        out[f"max_abs_error_q_{unit}"] = mx
        out[f"rms_error_q_{unit}"] = rms
        out[f"final_abs_error_q_{unit}"] = fin
        out[f"max_joint_error_{unit}"] = max(mx)
    tau = result.tau[:-1] if result.tau.shape[0] > 1 else result.tau
    peak = np.abs(tau).max(axis=0)
    drives = drive_metric_names(mech)
    for kind in dict.fromkeys(drives):
        out["peak_{}_{}".format(*kind)] = float(max(x for x, d in zip(peak, drives, strict=True) if d == kind))
    for i, (what, unit) in enumerate(drives):
        out[f"peak_{what}_q{i + 1}_{unit}"] = float(peak[i])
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
