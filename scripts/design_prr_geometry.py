#!/usr/bin/env python3
"""Choose the geometry of the P-R-R planar parallel manipulator (Ren 2006).

Standalone design script (numpy + scipy only, no project imports).  The
thesis gives the guide angles (120, 270, 30 deg), the 400 mm stroke and the
platform plate (150 x 30 x 4 mm) but not the link length, the guide origins
A_i or the platform joint positions c_i.  This script searches for a layout
with l = 0.14 m that holds every path of the thesis's experiments

    the square [0, 70 mm] x [0, 70 mm] at every phi in [40 deg, 50 deg]

(it contains the ch. 4 line and quadrangle, the ch. 5 line and the ch. 6
line) on the assembly branch of the home pose, within the joint limits,
away from singularities and with the best worst-case homogenized inverse
condition number of the Jacobian.

Conventions (SI: metres, radians)
---------------------------------
* Fixed frame at the base centre, z up, motion in the x-y plane.  Task pose
  X = (x, y, phi) of the platform centre P.  R(phi) the planar rotation.
* Guide i: origin A_i (joint value q_i = 0), unit direction
  a_i = (cos alpha_i, sin alpha_i); slider joint B_i = A_i + q_i a_i.
* Link i: length l from B_i to C_i, unit vector b_i = (C_i - B_i) / l,
  C_i = P + R(phi) c_i, r_i = C_i - P = R(phi) c_i (actual, not normalized).
* 2-D cross product  u x v := u_x v_y - u_y v_x.
* Inverse kinematics (4.4):  M_i = (C_i - A_i).a_i,  S_i = (C_i - A_i) x a_i,
  q_i = M_i + s_i sqrt(l^2 - S_i^2).  Since C_i - A_i = q_i a_i + l b_i one
  has S_i = l (b_i x a_i), l^2 - S_i^2 = l^2 (a_i.b_i)^2 and
  q_i = M_i - l (a_i.b_i); hence the branch sign is s_i = -sign(a_i.b_i),
  fixed by the home configuration.  The branch can only change where
  l^2 - S_i^2 = 0 (a_i.b_i = 0), so keeping l^2 - S_i^2 > 0 with margin on the
  (connected) region keeps the home branch.
* Jacobian (4.7) with the actual r_i (THESIS_NOTES item 5):
  q_dot = J_p (x_dot, y_dot, phi_dot),
  row i = [b_ix, b_iy, r_ix b_iy - r_iy b_ix] / (a_i.b_i).
* Homogenized inverse condition number:
  kappa^-1 = sigma_min / sigma_max of J_p diag(1, 1, L),
  L = max_i ||c_i|| (the platform joint radius).
* Home: q = 0 at P_home = (x0, y0, phi0); the design variables are the c_i
  (inside the 150 x 30 mm plate rectangle) and the link angles beta_i at home
  (angle of B_i -> C_i); then A_i = C_i(home) - l (cos beta_i, sin beta_i).

Criteria checked on the region (all hard constraints of the search)
-------------------------------------------------------------------
* |a_i.b_i| >= AB_MIN (equivalently l^2 - S_i^2 >= (AB_MIN l)^2): no branch
  (inverse-kinematic) singularity and the home branch is kept.
* |q_i| <= Q_LIM (400 mm stroke, home at mid stroke).
* "The link does not fold onto the platform": (i) the link points outward,
  (B_i - C_i).r_i / (l ||r_i||) >= OUT_MIN (angle between link C->B and the
  platform radius through C_i at most arccos(OUT_MIN)); (ii) the slider joint
  B_i stays outside the plate footprint by at least FOOT_MIN (half the 30 mm
  link width), measured in the platform frame.
* The three link centre lines stay at least SEP_MIN = 30 mm (the link width)
  apart, so the links (all in one layer) do not collide.
* kappa^-1 >= KINV_MIN; the search maximises the worst case over the grid.

The guide rails are allowed to pass under the platform (they sit lower);
whether two rails' stroke segments cross in plan view is reported only.

Run:  /work/venv/bin/python scripts/design_prr_geometry.py [--json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from scipy.optimize import differential_evolution, minimize

# ----------------------------------------------------------------------------
# fixed data (thesis + brief)
# ----------------------------------------------------------------------------
ALPHA_DEG = np.array([120.0, 270.0, 30.0])
ALPHA = np.deg2rad(ALPHA_DEG)
A_DIR = np.stack([np.cos(ALPHA), np.sin(ALPHA)], axis=-1)  # (3, 2) unit a_i
L_LINK = 0.14                       # link joint-to-joint length [m]
Q_LIM = 0.2                         # joint limits q_i in [-Q_LIM, Q_LIM] [m]
PLATE_HX, PLATE_HY = 0.075, 0.015   # half sizes of the 150 x 30 mm plate [m]

# region holding every experiment path
X_RANGE = (0.0, 0.070)
Y_RANGE = (0.0, 0.070)
PHI_RANGE = (np.deg2rad(40.0), np.deg2rad(50.0))

# home pose (centre of the region, phi0 = 45 deg)
P_HOME = np.array([0.035, 0.035])
PHI0 = np.deg2rad(45.0)

# constraint levels
AB_MIN = 0.30      # min |a_i.b_i|  (angle link/guide <= 72.5 deg)
OUT_MIN = 0.0      # min (B-C).r/(l|r|): link C->B within 90 deg of the radius
FOOT_MIN = 0.015   # min distance of B_i outside the plate footprint [m]
SEP_MIN = 0.030    # min distance between link centre lines [m]
KINV_MIN = 0.20    # required worst-case kappa^-1
C_MIN = 0.010      # min ||c_i|| so that "outward" is defined [m]

SEEDS = (1, 2, 3, 4)  # deterministic restarts of the global search

EXPERIMENT_PATHS = {
    "ch4_line": [(0.005, 0.0, 45.0), (0.040, 0.010, 45.04)],
    "ch4_ch5_quadrangle": [(0.005, 0.0, 44.3), (0.040, 0.010, 44.3),
                           (0.060, 0.070, 44.3), (0.030, 0.050, 44.3),
                           (0.005, 0.0, 44.3)],
    "ch5_line": [(0.0, 0.0, 44.33), (0.005, 0.003, 45.03)],
    "ch6_line": [(0.0, 0.0, 45.0), (0.0, 0.030, 45.0)],
}


# ----------------------------------------------------------------------------
# kinematics (batched: geometry batch G, poses N, legs 3)
# ----------------------------------------------------------------------------
def cross2(u, v):
    """2-D cross product u x v = u_x v_y - u_y v_x (last axis of size 2)."""
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def rot(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def unpack(x):
    """x (..., 9) = (c1x, c1y, c2x, c2y, c3x, c3y, beta1, beta2, beta3)."""
    x = np.asarray(x, dtype=float)
    c = x[..., :6].reshape(x.shape[:-1] + (3, 2))
    beta = x[..., 6:9]
    return c, beta


def derive(c, beta):
    """Guide origins A_i and branch signs s_i from c_i and home link angles."""
    C_home = P_HOME + np.einsum("ij,...kj->...ki", rot(PHI0), c)
    b_home = np.stack([np.cos(beta), np.sin(beta)], -1)
    A = C_home - L_LINK * b_home
    ab_home = np.sum(A_DIR * b_home, -1)
    s = -np.sign(ab_home)
    s = np.where(s == 0, 1.0, s)
    return A, s


def kinematics(c, A, s, poses):
    """IK and Jacobian. c, A: (G,3,2); s: (G,3); poses: (N,3).

    Returns dict of arrays with shape (G, N, 3[, ...]).
    """
    poses = np.asarray(poses, dtype=float)
    R = rot(poses[:, 2])                                   # (N,2,2)
    r = np.einsum("nij,gkj->gnki", R, c)                   # (G,N,3,2)
    C = poses[None, :, None, :2] + r
    d = C - A[:, None]
    M = np.sum(d * A_DIR, -1)                              # (G,N,3)
    S = cross2(d, A_DIR)
    disc = L_LINK ** 2 - S ** 2
    root = np.sqrt(np.maximum(disc, 0.0))
    q = M + s[:, None, :] * root
    B = A[:, None] + q[..., None] * A_DIR
    b = (C - B) / L_LINK
    ab = np.sum(A_DIR * b, -1)
    # signed |a.b| measure, negative where the leg does not assemble
    ab_meas = np.sign(disc) * np.sqrt(np.abs(disc)) / L_LINK
    rb = cross2(r, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        J = np.concatenate([b, rb[..., None]], -1) / ab[..., None]
    return dict(q=q, disc=disc, B=B, C=C, b=b, r=r, ab=ab, ab_meas=ab_meas,
                J=J, R=R)


def ik_single(c, A, s, pose):
    """Plain (unbatched) IK for one pose, used by the finite-difference test."""
    k = kinematics(c[None], A[None], s[None], np.atleast_2d(pose))
    return k["q"][0, 0]


def kinv_of(J, Lh):
    """sigma_min/sigma_max of J diag(1,1,Lh). J (G,N,3,3), Lh (G,)."""
    Jh = J * np.stack([np.ones_like(Lh), np.ones_like(Lh), Lh], -1)[:, None, None, :]
    bad = ~np.all(np.isfinite(Jh), axis=(-1, -2))
    Jh = np.where(bad[..., None, None], 0.0, Jh)
    ev = np.linalg.eigvalsh(np.swapaxes(Jh, -1, -2) @ Jh)
    ev = np.clip(ev, 0.0, None)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.sqrt(ev[..., 0] / ev[..., 2])
    return np.where(bad | ~np.isfinite(k), 0.0, k)


def seg_point_dist(p, a, b):
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-300), 0, 1)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def seg_seg_dist(p1, p2, q1, q2):
    """Distance between 2-D segments p1p2 and q1q2 (vectorized)."""
    d1 = cross2(p2 - p1, q1 - p1)
    d2 = cross2(p2 - p1, q2 - p1)
    d3 = cross2(q2 - q1, p1 - q1)
    d4 = cross2(q2 - q1, p2 - q1)
    inter = (d1 * d2 < 0) & (d3 * d4 < 0)
    dist = np.minimum.reduce([seg_point_dist(p1, q1, q2), seg_point_dist(p2, q1, q2),
                              seg_point_dist(q1, p1, p2), seg_point_dist(q2, p1, p2)])
    return np.where(inter, 0.0, dist)


def footprint_dist(pB):
    """Signed distance of points (platform frame) outside the plate rectangle."""
    dx = np.abs(pB[..., 0]) - PLATE_HX
    dy = np.abs(pB[..., 1]) - PLATE_HY
    outside = np.hypot(np.maximum(dx, 0), np.maximum(dy, 0))
    return np.where((dx <= 0) & (dy <= 0), np.maximum(dx, dy), outside)


def metrics(x, poses):
    """All region quantities for a batch of design vectors x (G, 9)."""
    x = np.atleast_2d(x)
    c, beta = unpack(x)
    A, s = derive(c, beta)
    k = kinematics(c, A, s, poses)
    Lh = np.max(np.linalg.norm(c, axis=-1), -1)                 # (G,)
    kinv = kinv_of(k["J"], Lh)                                  # (G,N)
    rn = np.linalg.norm(k["r"], axis=-1)
    out = np.sum((k["B"] - k["C"]) * k["r"], -1) / (L_LINK * np.maximum(rn, 1e-12))
    pB = np.einsum("nji,gnkj->gnki", k["R"], k["B"] - poses[None, :, None, :2])
    foot = footprint_dist(pB)
    seps = [seg_seg_dist(k["B"][..., i, :], k["C"][..., i, :],
                         k["B"][..., j, :], k["C"][..., j, :])
            for i, j in ((0, 1), (0, 2), (1, 2))]
    sep = np.stack(seps, -1)
    return dict(c=c, beta=beta, A=A, s=s, Lh=Lh, kinv=kinv, out=out, foot=foot,
                sep=sep, cnorm=np.linalg.norm(c, axis=-1), **k)


def objective_batch(x, poses):
    """-(worst kappa^-1) + penalties, for x of shape (G, 9)."""
    m = metrics(x, poses)
    G = x.shape[0]
    red = lambda a: a.reshape(G, -1)
    viol = (
        np.maximum(0, AB_MIN - red(m["ab_meas"]).min(1)) / AB_MIN
        + np.maximum(0, red(np.abs(m["q"])).max(1) - Q_LIM) / Q_LIM
        + np.maximum(0, OUT_MIN - red(m["out"]).min(1))
        + np.maximum(0, FOOT_MIN - red(m["foot"]).min(1)) / FOOT_MIN
        + np.maximum(0, SEP_MIN - red(m["sep"]).min(1)) / SEP_MIN
        + np.maximum(0, C_MIN - m["cnorm"].min(1)) / C_MIN
    )
    worst = red(m["kinv"]).min(1)
    return -worst + 10.0 * viol


# ----------------------------------------------------------------------------
# grids
# ----------------------------------------------------------------------------
def region_grid(nx, ny, nphi):
    xs = np.linspace(*X_RANGE, nx)
    ys = np.linspace(*Y_RANGE, ny)
    ps = np.linspace(*PHI_RANGE, nphi)
    X, Y, F = np.meshgrid(xs, ys, ps, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), F.ravel()], -1)


def path_poses(n_per_seg=50):
    pts = []
    for verts in EXPERIMENT_PATHS.values():
        v = np.array([(x, y, np.deg2rad(p)) for x, y, p in verts])
        for a, b in zip(v[:-1], v[1:]):
            t = np.linspace(0, 1, n_per_seg)[:, None]
            pts.append(a + t * (b - a))
    return np.concatenate(pts)


# ----------------------------------------------------------------------------
# search
# ----------------------------------------------------------------------------
BOUNDS = ([(-PLATE_HX, PLATE_HX), (-PLATE_HY, PLATE_HY)] * 3
          + [(-np.pi, np.pi)] * 3)


def search(verbose=False):
    coarse = region_grid(7, 7, 3)
    medium = region_grid(15, 15, 5)
    f_coarse = lambda X: objective_batch(X.T, coarse)
    f_med = lambda x: float(objective_batch(np.atleast_2d(x), medium)[0])
    best = None
    for seed in SEEDS:
        res = differential_evolution(
            f_coarse, BOUNDS, seed=seed, popsize=20, maxiter=400, tol=1e-8,
            mutation=(0.5, 1.0), recombination=0.9, polish=False,
            vectorized=True, updating="deferred", init="sobol")
        # local refinement of the worst case on the 15 x 15 x 5 grid
        x = np.clip(res.x, [b[0] for b in BOUNDS], [b[1] for b in BOUNDS])
        loc = minimize(f_med, x, method="Nelder-Mead",
                       options=dict(xatol=1e-7, fatol=1e-9, maxiter=4000,
                                    maxfev=6000, adaptive=True))
        xl = np.clip(loc.x, [b[0] for b in BOUNDS], [b[1] for b in BOUNDS])
        fl = f_med(xl)
        if verbose:
            print(f"  seed {seed}: coarse {-res.fun:.4f}  medium {-fl:.4f}",
                  file=sys.stderr)
        if best is None or fl < best[1]:
            best = (xl, fl, seed)
    return best


# ----------------------------------------------------------------------------
# verification and report
# ----------------------------------------------------------------------------
def jacobian_fd_check(c, A, s, n=25, seed=0, h=1e-7):
    rng = np.random.default_rng(seed)
    lo = np.array([X_RANGE[0], Y_RANGE[0], PHI_RANGE[0]])
    hi = np.array([X_RANGE[1], Y_RANGE[1], PHI_RANGE[1]])
    poses = lo + (hi - lo) * rng.random((n, 3))
    worst = 0.0
    for p in poses:
        J = kinematics(c[None], A[None], s[None], p[None])["J"][0, 0]
        Jfd = np.empty((3, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = h
            Jfd[:, j] = (ik_single(c, A, s, p + e) - ik_single(c, A, s, p - e)) / (2 * h)
        err = np.max(np.abs(J - Jfd)) / max(1.0, np.max(np.abs(J)))
        worst = max(worst, err)
    assert worst < 1e-6, f"Jacobian does not match finite differences: {worst}"
    return worst


def summarize(m, poses, g=0):
    kinv = m["kinv"][g]
    iw = int(np.argmin(kinv))
    return dict(
        n_poses=int(len(poses)),
        kinv_min=float(kinv.min()),
        kinv_median=float(np.median(kinv)),
        kinv_max=float(kinv.max()),
        kinv_worst_pose=[float(poses[iw, 0]), float(poses[iw, 1]), float(poses[iw, 2])],
        q_abs_max=float(np.abs(m["q"][g]).max()),
        q_min_per_joint=m["q"][g].min(0).tolist(),
        q_max_per_joint=m["q"][g].max(0).tolist(),
        disc_min=float(m["disc"][g].min()),
        disc_min_per_joint=m["disc"][g].min(0).tolist(),
        ab_abs_min=float(np.abs(m["ab"][g]).min()),
        ab_abs_min_per_joint=np.abs(m["ab"][g]).min(0).tolist(),
        branch_sign_kept=bool(np.all(np.sign(m["ab"][g]) == -m["s"][g])),
        closure_residual_max=float(np.abs(np.linalg.norm(
            m["C"][g] - m["B"][g], axis=-1) - L_LINK).max()),
        outward_min=float(m["out"][g].min()),
        outward_max_angle_deg=float(np.degrees(np.arccos(np.clip(m["out"][g].min(), -1, 1)))),
        footprint_clearance_min=float(m["foot"][g].min()),
        link_separation_min=float(m["sep"][g].min()),
    )


def reachable_scan(x):
    """Connected reachable set around home (all constraints except kappa)."""
    c, beta = unpack(x)
    out = {}
    # planar scan at phi0, +-0.3 m around home, 5 mm step
    xs = P_HOME[0] + np.arange(-0.3, 0.3 + 1e-9, 0.005)
    ys = P_HOME[1] + np.arange(-0.3, 0.3 + 1e-9, 0.005)
    for phi_deg in (40.0, 45.0, 50.0):
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        poses = np.stack([X.ravel(), Y.ravel(), np.full(X.size, np.deg2rad(phi_deg))], -1)
        m = metrics(x[None], poses)
        ok = ((m["ab_meas"][0].min(-1) >= AB_MIN)
              & (np.abs(m["q"][0]).max(-1) <= Q_LIM)
              & (m["out"][0].min(-1) >= OUT_MIN)
              & (m["foot"][0].min(-1) >= FOOT_MIN)
              & (m["sep"][0].min(-1) >= SEP_MIN)).reshape(X.shape)
        kin = m["kinv"][0].reshape(X.shape)
        # connected component containing the home (x, y)
        i0 = int(np.argmin(np.abs(xs - P_HOME[0])))
        j0 = int(np.argmin(np.abs(ys - P_HOME[1])))
        comp = np.zeros_like(ok)
        if ok[i0, j0]:
            stack = [(i0, j0)]
            comp[i0, j0] = True
            while stack:
                i, j = stack.pop()
                for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                    a, b = i + di, j + dj
                    if 0 <= a < ok.shape[0] and 0 <= b < ok.shape[1] and ok[a, b] and not comp[a, b]:
                        comp[a, b] = True
                        stack.append((a, b))
        # largest square centred at home fully inside the component
        half = 0
        while True:
            h = half + 1
            if i0 - h < 0 or j0 - h < 0 or i0 + h >= ok.shape[0] or j0 + h >= ok.shape[1]:
                break
            if not comp[i0 - h:i0 + h + 1, j0 - h:j0 + h + 1].all():
                break
            half = h
        kc = kin[comp]
        out[f"phi_{phi_deg:g}deg"] = dict(
            x_range=[float(X[comp].min()), float(X[comp].max())] if comp.any() else None,
            y_range=[float(Y[comp].min()), float(Y[comp].max())] if comp.any() else None,
            area_m2=float(comp.sum() * 0.005 ** 2),
            centred_square_half_side=float(half * 0.005),
            kinv_min=float(kc.min()) if kc.size else None,
            kinv_median=float(np.median(kc)) if kc.size else None,
            frac_kinv_ge_0p2=float(np.mean(kc >= 0.2)) if kc.size else None,
        )
    # orientation range at the home position (and at the region corners)
    phis = PHI0 + np.deg2rad(np.arange(-90.0, 90.0 + 1e-9, 0.5))
    res = {}
    for name, (px, py) in {"home": tuple(P_HOME), "(0,0)": (0.0, 0.0),
                           "(0.07,0.07)": (0.07, 0.07)}.items():
        poses = np.stack([np.full(phis.size, px), np.full(phis.size, py), phis], -1)
        m = metrics(x[None], poses)
        ok = ((m["ab_meas"][0].min(-1) >= AB_MIN)
              & (np.abs(m["q"][0]).max(-1) <= Q_LIM)
              & (m["out"][0].min(-1) >= OUT_MIN)
              & (m["foot"][0].min(-1) >= FOOT_MIN)
              & (m["sep"][0].min(-1) >= SEP_MIN))
        k0 = int(np.argmin(np.abs(phis - PHI0)))
        lo = hi = k0
        if ok[k0]:
            while lo - 1 >= 0 and ok[lo - 1]:
                lo -= 1
            while hi + 1 < ok.size and ok[hi + 1]:
                hi += 1
            res[name] = [float(np.degrees(phis[lo])), float(np.degrees(phis[hi]))]
        else:
            res[name] = None
    out["phi_range_deg_connected_to_45"] = res
    return out


def rails_cross(A):
    """Do the stroke segments A_i + [-Q_LIM, Q_LIM] a_i cross in plan view?"""
    res = {}
    for i, j in ((0, 1), (0, 2), (1, 2)):
        d = seg_seg_dist(A[i] - Q_LIM * A_DIR[i], A[i] + Q_LIM * A_DIR[i],
                         A[j] - Q_LIM * A_DIR[j], A[j] + Q_LIM * A_DIR[j])
        res[f"{i + 1}-{j + 1}"] = bool(d == 0.0)
    return res


def build_report(x, seed, t_search):
    c, beta = unpack(x)
    A, s = derive(c, beta)
    t0 = time.perf_counter()
    home = np.array([[P_HOME[0], P_HOME[1], PHI0]])
    mh = metrics(x[None], home)
    q_home = mh["q"][0, 0]
    assert np.max(np.abs(q_home)) < 1e-12, q_home
    fd_err = jacobian_fd_check(c, A, s)
    med = region_grid(15, 15, 5)
    fine = region_grid(71, 71, 21)
    paths = path_poses()
    m_med, m_fine, m_path = metrics(x[None], med), metrics(x[None], fine), metrics(x[None], paths)
    s_med, s_fine, s_path = summarize(m_med, med), summarize(m_fine, fine), summarize(m_path, paths)
    checks = {}
    for name, sm in (("grid_15x15x5", s_med), ("grid_71x71x21", s_fine), ("paths", s_path)):
        checks[name] = dict(
            assembles_on_home_branch=sm["branch_sign_kept"] and sm["disc_min"] > 0,
            ab_ok=sm["ab_abs_min"] >= AB_MIN - 1e-9,
            q_ok=sm["q_abs_max"] <= Q_LIM,
            outward_ok=sm["outward_min"] >= OUT_MIN - 1e-9,
            footprint_ok=sm["footprint_clearance_min"] >= FOOT_MIN - 1e-9,
            separation_ok=sm["link_separation_min"] >= SEP_MIN - 1e-9,
            kinv_ok=sm["kinv_min"] >= KINV_MIN,
        )
    all_ok = all(all(v.values()) for v in checks.values())
    reach = reachable_scan(x)
    Lh = float(np.max(np.linalg.norm(c, axis=-1)))
    b_home = np.stack([np.cos(beta), np.sin(beta)], -1)
    # polar description of the platform joints
    rep = dict(
        conventions=dict(
            units="SI (m, rad)",
            cross="u x v = u_x v_y - u_y v_x",
            S_i="(C_i - A_i) x a_i",
            ik="q_i = M_i + s_i sqrt(l^2 - S_i^2), s_i = -sign(a_i.b_i) at home",
            jacobian="row i = [b_ix, b_iy, r_ix b_iy - r_iy b_ix] / (a_i.b_i), r_i = C_i - P",
            kinv="sigma_min/sigma_max of J_p diag(1, 1, L), L = max_i ||c_i||",
            beta_i="angle of B_i -> C_i at home, in the fixed frame",
        ),
        guide_angles_deg=ALPHA_DEG.tolist(),
        guide_dirs=A_DIR.tolist(),
        l=L_LINK,
        joint_limits=[-Q_LIM, Q_LIM],
        P_home=[float(P_HOME[0]), float(P_HOME[1])],
        phi0=float(PHI0),
        phi0_deg=float(np.degrees(PHI0)),
        c_platform=c.tolist(),
        c_polar=dict(radius=np.linalg.norm(c, axis=-1).tolist(),
                     angle=np.arctan2(c[:, 1], c[:, 0]).tolist()),
        beta_home=beta.tolist(),
        beta_home_deg=np.degrees(beta).tolist(),
        link_vs_guide_angle_home_deg=np.degrees(
            np.arccos(np.clip(np.sum(A_DIR * b_home, -1), -1, 1))).tolist(),
        branch_sign=s.tolist(),
        A=A.tolist(),
        A_norm=np.linalg.norm(A, axis=-1).tolist(),
        B_home=(A).tolist(),
        C_home=mh["C"][0, 0].tolist(),
        homogenizing_length_L=Lh,
        J_home=mh["J"][0, 0].tolist(),
        kinv_home=float(mh["kinv"][0, 0]),
        constraint_levels=dict(AB_MIN=AB_MIN, disc_min_required=(AB_MIN * L_LINK) ** 2,
                               OUT_MIN=OUT_MIN, FOOT_MIN=FOOT_MIN, SEP_MIN=SEP_MIN,
                               KINV_MIN=KINV_MIN, Q_LIM=Q_LIM),
        region=dict(x=list(X_RANGE), y=list(Y_RANGE), phi=list(PHI_RANGE),
                    phi_deg=[float(np.degrees(p)) for p in PHI_RANGE]),
        search=dict(method="scipy differential_evolution (7x7x3 grid, popsize 20, "
                    "maxiter 400, sobol init) + Nelder-Mead on the 15x15x5 grid",
                    seeds=list(SEEDS), best_seed=int(seed),
                    objective="maximise worst-case kappa^-1 subject to the constraints",
                    time_s=t_search),
        region_15x15x5=s_med,
        region_71x71x21=s_fine,
        paths=s_path,
        jacobian_fd_max_rel_error=fd_err,
        checks=checks,
        all_checks_pass=bool(all_ok),
        reachable=reach,
        rails_stroke_segments_cross_in_plan=rails_cross(A),
        verify_time_s=time.perf_counter() - t0,
    )
    return rep


def print_summary(rep):
    f6 = lambda v: "(" + ", ".join(f"{a:+.6f}" for a in v) + ")"
    print("P-R-R geometry (SI units: m, rad)")
    print(f"  guides alpha = {rep['guide_angles_deg']} deg, l = {rep['l']} m, "
          f"q in [{rep['joint_limits'][0]}, {rep['joint_limits'][1]}] m")
    print(f"  P_home = {f6(rep['P_home'])}, phi0 = {rep['phi0']:.6f} rad "
          f"({rep['phi0_deg']:.4f} deg)")
    for i in range(3):
        print(f"  leg {i + 1}: c = {f6(rep['c_platform'][i])}  "
              f"(r = {rep['c_polar']['radius'][i]:.6f}, ang = {rep['c_polar']['angle'][i]:+.6f})  "
              f"beta = {rep['beta_home'][i]:+.6f} rad ({rep['beta_home_deg'][i]:+.4f} deg)  "
              f"A = {f6(rep['A'][i])}  s = {rep['branch_sign'][i]:+.0f}")
    print(f"  homogenizing length L = max||c_i|| = {rep['homogenizing_length_L']:.6f} m; "
          f"kappa^-1 at home = {rep['kinv_home']:.4f}")
    for key in ("region_15x15x5", "region_71x71x21", "paths"):
        s = rep[key]
        wp = s["kinv_worst_pose"]
        print(f"  {key} ({s['n_poses']} poses): kappa^-1 min {s['kinv_min']:.4f} at "
              f"({wp[0]:.4f}, {wp[1]:.4f}, {np.degrees(wp[2]):.2f} deg), median "
              f"{s['kinv_median']:.4f}, max {s['kinv_max']:.4f}")
        print(f"      max|q| {s['q_abs_max']:.6f} m; min l^2-S^2 {s['disc_min']:.6e} m^2; "
              f"min|a.b| {s['ab_abs_min']:.4f}; outward min {s['outward_min']:.4f} "
              f"({s['outward_max_angle_deg']:.1f} deg); B clearance {s['footprint_clearance_min']:.4f} m; "
              f"link sep {s['link_separation_min']:.4f} m; branch kept {s['branch_sign_kept']}")
    print(f"  Jacobian vs finite differences: max rel error {rep['jacobian_fd_max_rel_error']:.2e}")
    print(f"  checks: {'ALL PASS' if rep['all_checks_pass'] else 'FAIL'} {rep['checks']}")
    print("  reachable set (all constraints but kappa), connected to home:")
    for k, v in rep["reachable"].items():
        print(f"    {k}: {v}")
    print(f"  rail stroke segments cross in plan view: {rep['rails_stroke_segments_cross_in_plan']}")
    print(f"  search {rep['search']['time_s']:.1f} s (best seed {rep['search']['best_seed']}), "
          f"verification {rep['verify_time_s']:.1f} s")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    ap.add_argument("--verbose", action="store_true", help="progress on stderr")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    x, _, seed = search(verbose=args.verbose)
    t_search = time.perf_counter() - t0
    rep = build_report(x, seed, t_search)
    rep["total_time_s"] = time.perf_counter() - t0
    if args.json:
        json.dump(rep, sys.stdout, indent=2)
        print()
    else:
        print_summary(rep)
        print(f"  total {rep['total_time_s']:.1f} s")
    return 0 if rep["all_checks_pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
