"""Assembly: a configuration that closes every loop, near a start.

CAD exports rarely close at the neutral configuration (all joints 0). At
load, :func:`assemble` solves Φ(q) = 0 over *all* joints (actuated ones
included) by Levenberg-Marquardt on the configuration Lie group (steps
q ← q ⊕ Δv, ``pin.integrate``) with a backtracking line search on ‖Φ‖, in
homogenized units (angular rows of frame closures times the characteristic
length L, revolute steps in metres of arc at L), then polishes with
Gauss-Newton steps to the closure tolerance. Every step is a
minimum-norm step, so from the start q0 the iteration goes to the
assembled configuration nearest q0 to first order; a start that does not
assemble so is retried after moving the ball joints alone
(:func:`solve_from`). Starts: the user's q0 (``load(..., q0=...)`` or the
YAML key ``q0``) or the neutral configuration, then random configurations
around it (seeded, so a load is reproducible). A loop that provably
cannot close (:mod:`prr_dyn.model.reach`) is refused before any start; if
no start assembles, :class:`AssemblyError` names the loop with the largest
residual of the best start.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from prr_dyn.errors import AssemblyError, ModelFileError
from prr_dyn.model import closure, reach

#: Assembled means max |Φ| ≤ this (m, rad): the closure Newton's tolerance
#: (1e-14 per metre) with two decades for the round-off of large trees.
ASSEMBLY_RESIDUAL = 1e-12

#: Random starts after the first, and their spread (rad, or L for prismatic).
EXTRA_STARTS, START_SPREAD = 7, 0.5


def configuration(mech, q0, name: str) -> np.ndarray:
    """A start configuration from a vector of nq values or a mapping
    joint name → value (1-DoF joints) or list of nq values."""
    model = mech.model
    q = pin.neutral(model)
    if q0 is None:
        return q
    if isinstance(q0, dict):
        for joint, value in q0.items():
            if not model.existJointName(joint):
                raise ModelFileError(f"{name}: q0 names unknown joint {joint!r}")
            j = model.getJointId(joint)
            value = np.atleast_1d(np.asarray(value, float))
            if value.shape != (model.nqs[j],) or not np.all(np.isfinite(value)):
                raise ModelFileError(f"{name}: q0[{joint!r}] must be {model.nqs[j]} finite number(s)")
            q[model.idx_qs[j]: model.idx_qs[j] + model.nqs[j]] = value
        return _normalized(model, q)
    from prr_dyn.model.state import as_vector
    return _normalized(model, as_vector(q0, model.nq, "q0"))


def _normalized(model, q):
    q = q.copy()
    pin.normalize(model, q)
    return q


def _scaled_residual(mech, data, q, rows):
    r = closure.residual(mech, data, q)[rows]
    return r, r * mech.row_scale[rows]


def translation_rows(mech) -> np.ndarray:
    """Mask of the closure rows that are point coincidences (m)."""
    return np.array([(k % 6 if lf.kind == "frame" else 0) < 3 for lf in mech.loop_frames
                     for k in range(6 if lf.kind == "frame" else 3)], bool)


def ball_columns(mech) -> np.ndarray:
    """Mask of the velocity coordinates of multi-DoF joints (balls)."""
    model = mech.model
    return np.array([model.nvs[j] > 1 for j in range(1, model.njoints) for _ in range(model.nvs[j])],
                    bool)


def levenberg_marquardt(mech, data, q, max_iter: int = 200, rows=None, cols=None):
    """LM with a backtracking line search from q on the closure rows
    ``rows`` (default all), moving the velocity coordinates ``cols``
    (default all), damping λ·mean(diag JᵀJ) adapted (÷3 on a full step,
    ×10 on a failed search); returns q."""
    model = mech.model
    rows = np.ones(len(mech.loop_of_row), bool) if rows is None else rows
    S = np.where(mech.revolute_v, 1.0 / mech.characteristic_length, 1.0)   # Δv = S δ
    if cols is not None:
        S = np.where(cols, S, 0.0)                                          # held coordinates
    r, rh = _scaled_residual(mech, data, q, rows)
    cost, lam = rh @ rh, 1e-3
    for _ in range(max_iter):
        if np.abs(r).max() <= 0.1 * ASSEMBLY_RESIDUAL or not np.isfinite(cost):
            break
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        J = (mech.row_scale[rows, None] * closure.jacobian(mech, data)[rows]) * S[None, :]
        g, A = J.T @ rh, J.T @ J
        delta = -np.linalg.solve(A + lam * (np.trace(A) / len(A) + 1e-300) * np.eye(len(A)), g)
        step, accepted = 1.0, False
        for _ in range(20):
            q_try = pin.integrate(model, q, step * S * delta)
            r_try, rh_try = _scaled_residual(mech, data, q_try, rows)
            if np.all(np.isfinite(rh_try)) and rh_try @ rh_try < cost:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            lam *= 10.0
            if lam > 1e12:
                break
            continue
        q, r, rh, cost = q_try, r_try, rh_try, rh_try @ rh_try
        lam = max(lam / 3.0, 1e-12) if step == 1.0 else lam
    return q


def solve_from(mech, data, start):
    """Assembly from one start: LM over all joints on the point
    coincidences (the anchor positions; orientations of frame closures are
    far easier once the points meet), then on all rows, then
    :func:`polish`. If that does not assemble, the same again after LM
    moving the ball joints alone: a ball's start orientation (identity for
    a merged or re-typed one) says nothing about its assembled one, whereas
    in a CAD export the 1-DoF joints' zero is the CAD pose, so the 1-DoF
    joints stay near the start. Returns (q, Φ(q))."""
    q, r = _solve(mech, data, start)
    balls = ball_columns(mech)
    if not _closes(r) and balls.any() and not balls.all():
        q, r = _solve(mech, data, levenberg_marquardt(mech, data, start, cols=balls))
    return q, r


def _closes(r) -> bool:
    return bool(np.all(np.isfinite(r)) and np.abs(r).max() <= ASSEMBLY_RESIDUAL)


def _solve(mech, data, q):
    rows = translation_rows(mech)
    if not rows.all():
        q = levenberg_marquardt(mech, data, q, rows=rows)
    return polish(mech, data, levenberg_marquardt(mech, data, q))


def polish(mech, data, q, max_iter: int = 10):
    """Minimum-norm Gauss-Newton steps over all joints down to round-off."""
    model = mech.model
    r = closure.residual(mech, data, q)
    for _ in range(max_iter):
        if not np.all(np.isfinite(r)) or np.abs(r).max() <= 0.1 * ASSEMBLY_RESIDUAL:
            break
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        dv = -np.linalg.lstsq(closure.jacobian(mech, data), r, rcond=None)[0]
        q_try = pin.integrate(model, q, dv)
        r_try = closure.residual(mech, data, q_try)
        if not np.abs(r_try).max() < np.abs(r).max():
            break
        q, r = q_try, r_try
    return q, r


def assemble(mech, q0=None, seed: int = 0):
    """(q, residual, start) with max|Φ(q)| ≤ :data:`ASSEMBLY_RESIDUAL`,
    from ``q0`` (a start, see :func:`configuration`; default neutral) and
    then random starts around it; ``start`` is 0 for the first start."""
    data = mech.model.createData()
    first = configuration(mech, q0, mech.name)
    if not mech.loop_frames:
        return first, 0.0, 0
    impossible = reach.unclosable(mech)
    if impossible:
        more = f"; so can loops {[p.loop for p in impossible[1:]]} not" if len(impossible) > 1 else ""
        raise AssemblyError(f"{mech.name}: {impossible[0]}{more}")
    rng = np.random.default_rng(seed)
    spread = np.where(mech.revolute_v, START_SPREAD, START_SPREAD * mech.characteristic_length)
    best = None
    for k in range(1 + EXTRA_STARTS):
        start = first if k == 0 else pin.integrate(mech.model, first,
                                                   rng.uniform(-1, 1, mech.model.nv) * spread)
        q, r = solve_from(mech, data, start)
        res = float(np.abs(r).max()) if np.all(np.isfinite(r)) else np.inf
        if _closes(r):
            return q, res, k
        if best is None or res < best[1]:
            best = (r, res)
    r, res = best
    worst = mech.loop_of_row[int(np.argmax(np.abs(np.nan_to_num(r, nan=np.inf))))]
    raise AssemblyError(f"{mech.name}: no start assembles the mechanism ({1 + EXTRA_STARTS} "
                        f"starts): loop {worst!r} keeps residual {res:.3g} (m or rad) > "
                        f"{ASSEMBLY_RESIDUAL:g}")
