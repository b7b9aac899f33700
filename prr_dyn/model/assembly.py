"""Assembly: a configuration that closes every loop, near a start, within
the joints' limits.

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
around it (seeded, so a load is reproducible).

The search stays within the URDF position limits of the 1-DoF joints
(:class:`Box`; continuous joints and balls have none): each start is
projected into the limits, a coordinate at a bound that a step would push
out is held for that step, and every trial point is projected. If no
start assembles within the limits, the same starts are solved without
them: an assembly found so is refused with
:class:`~prr_dyn.errors.OutsideLimitsError`, naming the joints outside
their limits, their values and limits and the loops whose closure rows
depend on them, unless ``allow_outside_limits``, when it is kept and the
load report lists those joints. A loop that provably cannot close
(:mod:`prr_dyn.model.reach`, prismatic travel unbounded) is refused
before any start; one that cannot close within the prismatic joints'
travel skips the search within the limits. If no start assembles at
all, :class:`~prr_dyn.errors.AssemblyError` names the loop with the
largest residual of the best start.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from prr_dyn.errors import AssemblyError, ModelFileError, OutsideLimitsError
from prr_dyn.model import closure, reach

#: Assembled means max |Φ| ≤ this (m, rad): the closure Newton's tolerance
#: (1e-14 per metre) with two decades for the round-off of large trees.
ASSEMBLY_RESIDUAL = 1e-12

#: Random starts after the first, and their spread (rad, or L for prismatic).
EXTRA_STARTS, START_SPREAD = 7, 0.5

#: A joint is outside its limits when it passes one by more than this (m,
#: rad): three decades above :data:`ASSEMBLY_RESIDUAL`, so the last
#: polishing step of an assembly found without the limits, which moves a
#: joint by about its residual, does not count, while any misfit a drawing
#: shows (≥ µm, µrad) does.
LIMIT_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Box:
    """The position limits of the bounded 1-DoF joints (nq = nv = 1):
    names, indices in q and in v, lower and upper limits (rad or m, ±inf
    for an unbounded side)."""
    joints: tuple
    iq: np.ndarray
    iv: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def project(self, q: np.ndarray) -> np.ndarray:
        """q with every bounded coordinate clipped into its limits."""
        q = q.copy()
        q[self.iq] = np.clip(q[self.iq], self.lower, self.upper)
        return q

    def blocked(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        """Mask (nv) of the coordinates at a bound that ``dv`` pushes out."""
        out = np.zeros(len(dv), bool)
        x, step = q[self.iq], dv[self.iv]
        out[self.iv] = ((x <= self.lower) & (step < 0)) | ((x >= self.upper) & (step > 0))
        return out

    def outside(self, q: np.ndarray, tol: float = LIMIT_TOLERANCE) -> list[int]:
        """Positions in the box of the joints outside their limits at q."""
        x = q[self.iq]
        return [int(k) for k in np.flatnonzero((x < self.lower - tol) | (x > self.upper + tol))]


def joint_box(model: pin.Model) -> Box:
    """The position limits of a tree's bounded 1-DoF joints.

    Parameters
    ----------
    model : pin.Model

    Returns
    -------
    Box
        The joints with nq = nv = 1 and at least one finite limit
        (Pinocchio's ±max-float "no limit" counts as unbounded).
    """
    rows = []
    for j in range(1, model.njoints):
        if model.nqs[j] == 1 and model.nvs[j] == 1:
            i = model.idx_qs[j]
            lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            lo, hi = (-np.inf if lo <= -1e300 else lo), (np.inf if hi >= 1e300 else hi)
            if np.isfinite(lo) or np.isfinite(hi):
                rows.append((model.names[j], i, model.idx_vs[j], lo, hi))
    cols = list(zip(*rows, strict=True)) if rows else [(), (), (), (), ()]
    return Box(tuple(cols[0]), np.array(cols[1], int), np.array(cols[2], int),
               np.array(cols[3], float), np.array(cols[4], float))


@dataclass(frozen=True)
class Assembly:
    """The result of :func:`assemble`: the assembled configuration ``q``,
    its residual max|Φ| (m, rad), the start it came from (``start`` 0 =
    the given q0 or neutral; ``start_q``, before projection into the
    limits) and that start's residual, and the joints outside their
    limits (``outside``: (joint, value, lower, upper), rad or m; only with
    ``allow_outside_limits``)."""
    q: np.ndarray
    residual: float
    start: int
    start_q: np.ndarray
    start_residual: float
    outside: tuple = ()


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


def levenberg_marquardt(mech, data, q, max_iter: int = 200, rows=None, cols=None, box=None):
    """LM with a backtracking line search from q on the closure rows
    ``rows`` (default all), moving the velocity coordinates ``cols``
    (default all), damping λ·mean(diag JᵀJ) adapted (÷3 on a full step,
    ×10 on a failed search), within the limits of ``box`` (a
    :class:`Box`, default none: coordinates at a bound that the step
    pushes out are held, trial points projected); returns q."""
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
        J0 = mech.row_scale[rows, None] * closure.jacobian(mech, data)[rows]
        Sk = S
        for _ in range(3 if box is not None else 1):       # hold what a bound stops
            J = J0 * Sk[None, :]
            g, A = J.T @ rh, J.T @ J
            delta = -np.linalg.solve(A + lam * (np.trace(A) / len(A) + 1e-300) * np.eye(len(A)), g)
            held = box.blocked(q, Sk * delta) & (Sk != 0) if box is not None else None
            if held is None or not held.any():
                break
            Sk = np.where(held, 0.0, Sk)
        step, accepted = 1.0, False
        for _ in range(20):
            q_try = pin.integrate(model, q, step * Sk * delta)
            q_try = box.project(q_try) if box is not None else q_try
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


def solve_from(mech, data, start, box=None):
    """Assembly from one start (within the limits of ``box``, default
    none): LM over all joints on the point coincidences (the anchor
    positions; orientations of frame closures are far easier once the
    points meet), then on all rows, then :func:`polish`. If that does not
    assemble, the same again after LM moving the ball joints alone: a
    ball's start orientation (identity for a merged or re-typed one) says
    nothing about its assembled one, whereas in a CAD export the 1-DoF
    joints' zero is the CAD pose, so the 1-DoF joints stay near the start.
    Returns (q, Φ(q))."""
    start = box.project(start) if box is not None else start
    q, r = _solve(mech, data, start, box)
    balls = ball_columns(mech)
    if not _closes(r) and balls.any() and not balls.all():
        q, r = _solve(mech, data, levenberg_marquardt(mech, data, start, cols=balls), box)
    return q, r


def _closes(r) -> bool:
    return bool(np.all(np.isfinite(r)) and np.abs(r).max() <= ASSEMBLY_RESIDUAL)


def _solve(mech, data, q, box):
    rows = translation_rows(mech)
    if not rows.all():
        q = levenberg_marquardt(mech, data, q, rows=rows, box=box)
    return polish(mech, data, levenberg_marquardt(mech, data, q, box=box), box=box)


def polish(mech, data, q, max_iter: int = 10, box=None):
    """Minimum-norm Gauss-Newton steps over all joints down to round-off
    (within the limits of ``box``, default none: coordinates at a bound
    that the step pushes out are held)."""
    model = mech.model
    r = closure.residual(mech, data, q)
    for _ in range(max_iter):
        if not np.all(np.isfinite(r)) or np.abs(r).max() <= 0.1 * ASSEMBLY_RESIDUAL:
            break
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        K = closure.jacobian(mech, data)
        dv = -np.linalg.lstsq(K, r, rcond=None)[0]
        if box is not None:
            held = box.blocked(q, dv)
            if held.any():
                dv = -np.linalg.lstsq(np.where(held[None, :], 0.0, K), r, rcond=None)[0]
        q_try = pin.integrate(model, q, dv)
        q_try = box.project(q_try) if box is not None else q_try
        r_try = closure.residual(mech, data, q_try)
        if not np.abs(r_try).max() < np.abs(r).max():
            break
        q, r = q_try, r_try
    return q, r


def _max_residual(r) -> float:
    return float(np.abs(r).max()) if np.all(np.isfinite(r)) else np.inf


def assemble(mech, q0=None, seed: int = 0, *, allow_outside_limits: bool = False) -> Assembly:
    """Assemble ``mech``: a configuration with max|Φ(q)| ≤
    :data:`ASSEMBLY_RESIDUAL` within the joints' position limits (see the
    module docstring).

    Parameters
    ----------
    mech : Mechanism
    q0 : array_like or dict, optional
        The first start (see :func:`configuration`; default neutral); random
        starts around it follow.
    seed : int
        Seed of the random starts.
    allow_outside_limits : bool
        Keep an assembly that only closes with joints outside their limits
        (listed in :attr:`Assembly.outside`) instead of refusing it.

    Returns
    -------
    Assembly

    Raises
    ------
    AssemblyError
        A loop provably cannot close, or no start assembles.
    OutsideLimitsError
        No start assembles within the limits, one does without them (and not
        ``allow_outside_limits``).
    """
    data = mech.model.createData()
    first = configuration(mech, q0, mech.name)
    if not mech.loop_frames:
        return Assembly(first, 0.0, 0, first, 0.0)
    start_residual = _max_residual(closure.residual(mech, data, first))
    impossible = reach.unclosable(mech)
    if impossible:
        raise AssemblyError(f"{mech.name}: {_proof(impossible)}")
    within = reach.unclosable(mech, within_limits=True)
    rng = np.random.default_rng(seed)
    spread = np.where(mech.revolute_v, START_SPREAD, START_SPREAD * mech.characteristic_length)
    starts = [first] + [pin.integrate(mech.model, first, rng.uniform(-1, 1, mech.model.nv) * spread)
                        for _ in range(EXTRA_STARTS)]
    box = joint_box(mech.model)
    starts = [box.project(start) for start in starts]       # also without the limits: joints
    # that no loop moves stay within theirs
    best, outside_limits = None, None
    for bounded in ((True, False) if not within else (False,)):
        for k, start in enumerate(starts):
            q, r = solve_from(mech, data, start, box if bounded else None)
            res = _max_residual(r)
            if _closes(r):
                out = box.outside(q)
                if not out:
                    return Assembly(q, res, k, first, start_residual)
                if allow_outside_limits:
                    return Assembly(q, res, k, first, start_residual, tuple(
                        (box.joints[i], float(q[box.iq[i]]), float(box.lower[i]), float(box.upper[i]))
                        for i in out))
                outside_limits = outside_limits or (q, out)
            elif best is None or res < best[1]:
                best = (r, res)
    if outside_limits is not None:
        raise _outside_limits_error(mech, box, *outside_limits, within, len(starts))
    r, res = best
    worst = mech.loop_of_row[int(np.argmax(np.abs(np.nan_to_num(r, nan=np.inf))))]
    raise AssemblyError(f"{mech.name}: no start assembles the mechanism ({1 + EXTRA_STARTS} "
                        f"starts): loop {worst!r} keeps residual {res:.3g} (m or rad) > "
                        f"{ASSEMBLY_RESIDUAL:g}")


def _proof(polygons) -> str:
    more = f"; so can loops {[p.loop for p in polygons[1:]]} not" if len(polygons) > 1 else ""
    return f"{polygons[0]}{more}"


def unit(model: pin.Model, joint: str) -> str:
    """The unit of a joint's value.

    Parameters
    ----------
    model : pin.Model
    joint : str
        A joint of ``model``.

    Returns
    -------
    str
        'rad' (revolute, continuous, ball) or 'm' (prismatic).
    """
    from prr_dyn.model.mechanism import is_revolute
    return "rad" if is_revolute(model, model.getJointId(joint)) else "m"


def _outside_limits_error(mech, box, q, out, within, starts) -> OutsideLimitsError:
    model = mech.model
    joints = [box.joints[i] for i in out]
    values = [float(q[box.iq[i]]) for i in out]
    limits = [(float(box.lower[i]), float(box.upper[i])) for i in out]
    ids = {model.getJointId(j) for j in joints}
    loops = [lf.name for lf in mech.loop_frames if ids & set(reach.loop_path(model, lf))]
    listed = ", ".join(f"{j!r} = {v:.4g} {unit(model, j)} (limits [{lo:.4g}, {hi:.4g}])"
                       for j, v, (lo, hi) in zip(joints, values, limits, strict=True))
    head = _proof(within) if within else (f"no start assembles the loops within the joints' "
                                          f"limits ({starts} starts)")
    return OutsideLimitsError(
        f"{mech.name}: {head}; without the limits they close with joints outside theirs: "
        f"{listed}; forced by the closure of loops {loops} (their rows depend on these joints). "
        "Check the loop origins and the limits, or load with allow_outside_limits=True "
        "(--allow-outside-limits)", joints, values, limits, loops)
