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
* Jacobian (4.7) with the actual r_i (docs/departures.md §5):
  q_dot = J_p (x_dot, y_dot, phi_dot),
  row i = [b_ix, b_iy, r_ix b_iy - r_iy b_ix] / (a_i.b_i).
* Homogenized inverse condition number:
  kappa^-1 = sigma_min / sigma_max of J_p diag(1, 1, 1/L),
  L = max_i ||c_i|| (the platform joint radius).  The rotation column of J_p
  is in m/rad, so it is *divided* by L (phi_dot is measured as the speed
  L*phi_dot of a point at radius L); this is the dimensionally consistent
  reading of "scale the rotation column by a characteristic length".  The
  literal J_p diag(1, 1, L) (units m^2/rad) is printed as a diagnostic only.
* Home: q = 0 at P_home = (x0, y0, phi0) = (35 mm, 35 mm, 45 deg), the centre
  of the region.  Design variables: the c_i (inside the 150 x 30 mm plate
  rectangle, platform frame x along the 150 mm side) and the link angles
  beta_i at home (angle of B_i -> C_i); then
  A_i = C_i(home) - l (cos beta_i, sin beta_i).  (The choice of P_home only
  fixes where q = 0 is: any layout can be written this way.)

Criteria checked on the region (hard constraints of the search)
---------------------------------------------------------------
* |a_i.b_i| >= AB_MIN = 0.3 (equivalently l^2 - S_i^2 >= (0.3 l)^2): no
  branch (inverse-kinematic) singularity, the home branch is kept and the
  rows of J_p stay bounded.
* |q_i| <= Q_LIM = 0.2 m (400 mm stroke, home at mid stroke).
* "The link does not fold onto the platform": (i) the link points outward,
  (B_i - C_i).r_i / (l ||r_i||) >= cos(OUT_MAX_DEG) (the link C_i -> B_i makes
  at most 75 deg with the platform radius through C_i); (ii) the slider joint
  B_i stays at least FOOT_MIN = 15 mm outside the plate footprint (platform
  frame); (iii) ||c_i|| >= 10 mm so that "outward" is defined.
* Links do not collide: each link is modelled as the 15 mm-radius stadium
  around the segment B_iC_i (the 170 x 30 mm body with rounded ends, all
  three in one layer), so the segments must stay SEP_MIN = 30 mm apart.
* kappa^-1 >= KINV_MIN = 0.2; the search maximises the worst case.

Search (deterministic): a Sobol sample (seed 0) of the 9 design variables is
scored by a penalised worst-case objective on a 3x3x3 pose grid; from the
best 128, SLSQP solves the epigraph form "max t s.t. kappa^-1(x, X_k) >= t and
all constraints at every grid pose X_k" on 3x3x3, the best distinct results
again on 7x7x3, the best once more on 15x15x5.  Verification on the 15x15x5
and 71x71x21 grids and densely along every experiment path; the Jacobian is
asserted against central finite differences of the IK.  The landscape is
strongly multimodal (local optima at kappa^-1 ~ 0.31, 0.41, 0.49, 0.53,
0.56, 0.58), hence the multi-start.

The guide rails are allowed to pass under the platform (they sit lower);
whether two rails' stroke segments cross in plan view is reported only.

Run:  /work/venv/bin/python scripts/design_prr_geometry.py [--json] [--workers N]
(about 25 s with 2 workers, 40 s with 1; exit status 1 if a check fails)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

# small matrices only: one BLAS thread per process (the multi-start uses processes)
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402
from scipy.optimize import minimize  # noqa: E402
from scipy.stats import qmc  # noqa: E402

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
OUT_MAX_DEG = 75.0  # max angle between the link (C_i -> B_i) and the radius r_i
OUT_MIN = float(np.cos(np.deg2rad(OUT_MAX_DEG)))
FOOT_MIN = 0.015   # min distance of B_i outside the plate footprint [m]
SEP_MIN = 0.030    # min distance between link centre-line segments B_iC_i [m]
LINK_EXT = 0.0     # extra length added to the segments in the separation check
KINV_MIN = 0.20    # required worst-case kappa^-1
C_MIN = 0.010      # min ||c_i|| so that "outward" is defined [m]

SOBOL_SEED = 0       # seed of the multi-start sample (the only randomness)
N_SAMPLES = 2 ** 14  # Sobol candidates scored by the penalised objective
N_STARTS = 128       # best candidates refined by SLSQP (stage 1)
N_STAGE2 = 6         # best stage-1 results refined on the 7x7x3 grid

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
    cph = np.cos(poses[:, 2])[None, :, None]               # (1,N,1)
    sph = np.sin(poses[:, 2])[None, :, None]
    cx, cy = c[:, None, :, 0], c[:, None, :, 1]            # (G,1,3)
    rx = cph * cx - sph * cy                               # (G,N,3)  r_i = R(phi) c_i
    ry = sph * cx + cph * cy
    Cx = poses[None, :, None, 0] + rx
    Cy = poses[None, :, None, 1] + ry
    ax, ay = A_DIR[:, 0], A_DIR[:, 1]
    dx = Cx - A[:, None, :, 0]
    dy = Cy - A[:, None, :, 1]
    M = dx * ax + dy * ay                                  # (C - A).a
    S = dx * ay - dy * ax                                  # (C - A) x a
    disc = L_LINK ** 2 - S ** 2
    root = np.sqrt(np.maximum(disc, 0.0))
    q = M + s[:, None, :] * root
    Bx = A[:, None, :, 0] + q * ax
    By = A[:, None, :, 1] + q * ay
    bx = (Cx - Bx) / L_LINK
    by = (Cy - By) / L_LINK
    ab = bx * ax + by * ay
    # signed |a.b| measure, negative where the leg does not assemble
    ab_meas = np.sign(disc) * np.sqrt(np.abs(disc)) / L_LINK
    rb = rx * by - ry * bx
    with np.errstate(divide="ignore", invalid="ignore"):
        J = np.stack([bx, by, rb], -1) / ab[..., None]      # (G,N,3 rows,3 cols)
    return dict(q=q, disc=disc, B=np.stack([Bx, By], -1), C=np.stack([Cx, Cy], -1),
                b=np.stack([bx, by], -1), r=np.stack([rx, ry], -1), ab=ab,
                ab_meas=ab_meas, J=J, cph=cph, sph=sph)


def ik_single(c, A, s, pose):
    """Plain (unbatched) IK for one pose, used by the finite-difference test."""
    k = kinematics(c[None], A[None], s[None], np.atleast_2d(pose))
    return k["q"][0, 0]


def homogenize(J, Lh):
    """J diag(1, 1, 1/Lh): rotation column divided by the length Lh (G,)."""
    return J * np.stack([np.ones_like(Lh), np.ones_like(Lh), 1.0 / Lh], -1)[:, None, None, :]


def kinv_exact(J, Lh):
    """sigma_min/sigma_max of J diag(1, 1, 1/Lh) by SVD. J (G,N,3,3), Lh (G,)."""
    Jh = homogenize(J, Lh)
    bad = ~np.all(np.isfinite(Jh), axis=(-1, -2))
    sv = np.linalg.svd(np.where(bad[..., None, None], 1.0, Jh), compute_uv=False)
    return np.where(bad, 0.0, sv[..., -1] / sv[..., 0])


def kinv_fast(J, Lh):
    """Same as kinv_exact from the closed-form eigenvalues of Jh^T Jh (search)."""
    Jh = homogenize(J, Lh)
    bad = ~np.all(np.isfinite(Jh), axis=(-1, -2))
    Jh = np.where(bad[..., None, None], 0.0, Jh)
    c0, c1, c2 = Jh[..., 0], Jh[..., 1], Jh[..., 2]        # columns (G,N,3)
    a00, a11, a22 = np.sum(c0 * c0, -1), np.sum(c1 * c1, -1), np.sum(c2 * c2, -1)
    a01, a02, a12 = np.sum(c0 * c1, -1), np.sum(c0 * c2, -1), np.sum(c1 * c2, -1)
    qm = (a00 + a11 + a22) / 3.0
    p1 = a01 ** 2 + a02 ** 2 + a12 ** 2
    p2 = (a00 - qm) ** 2 + (a11 - qm) ** 2 + (a22 - qm) ** 2 + 2.0 * p1
    p = np.sqrt(p2 / 6.0)
    ps = np.where(p > 0, p, 1.0)
    b00, b11, b22 = (a00 - qm) / ps, (a11 - qm) / ps, (a22 - qm) / ps
    b01, b02, b12 = a01 / ps, a02 / ps, a12 / ps
    detB = (b00 * (b11 * b22 - b12 ** 2) - b01 * (b01 * b22 - b12 * b02)
            + b02 * (b01 * b12 - b11 * b02))
    ang = np.arccos(np.clip(detB / 2.0, -1.0, 1.0)) / 3.0
    emax = qm + 2.0 * p * np.cos(ang)
    emin = np.maximum(qm + 2.0 * p * np.cos(ang + 2.0 * np.pi / 3.0), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.sqrt(emin / emax)
    k = np.where(p > 0, k, 1.0)
    return np.where(bad | ~np.isfinite(k), 0.0, k)


def seg_point_dist2(px, py, ax_, ay_, bx_, by_):
    ux, uy = bx_ - ax_, by_ - ay_
    wx, wy = px - ax_, py - ay_
    t = np.clip((wx * ux + wy * uy) / np.maximum(ux * ux + uy * uy, 1e-300), 0.0, 1.0)
    ex, ey = wx - t * ux, wy - t * uy
    return ex * ex + ey * ey


def seg_seg_dist(p1, p2, q1, q2):
    """Distance between 2-D segments p1p2 and q1q2 (vectorized, last axis 2)."""
    d1 = cross2(p2 - p1, q1 - p1)
    d2 = cross2(p2 - p1, q2 - p1)
    d3 = cross2(q2 - q1, p1 - q1)
    d4 = cross2(q2 - q1, p2 - q1)
    inter = (d1 * d2 < 0) & (d3 * d4 < 0)
    P1, P2, Q1, Q2 = ((v[..., 0], v[..., 1]) for v in (p1, p2, q1, q2))
    d = np.minimum(np.minimum(seg_point_dist2(*P1, *Q1, *Q2), seg_point_dist2(*P2, *Q1, *Q2)),
                   np.minimum(seg_point_dist2(*Q1, *P1, *P2), seg_point_dist2(*Q2, *P1, *P2)))
    return np.where(inter, 0.0, np.sqrt(d))


def footprint_dist(pBx, pBy):
    """Signed distance of points (platform frame) outside the plate rectangle."""
    dx = np.abs(pBx) - PLATE_HX
    dy = np.abs(pBy) - PLATE_HY
    outside = np.hypot(np.maximum(dx, 0), np.maximum(dy, 0))
    return np.where((dx <= 0) & (dy <= 0), np.maximum(dx, dy), outside)


def metrics(x, poses, exact=False):
    """All region quantities for a batch of design vectors x (G, 9)."""
    x = np.atleast_2d(x)
    poses = np.asarray(poses, dtype=float)
    c, beta = unpack(x)
    A, s = derive(c, beta)
    k = kinematics(c, A, s, poses)
    cnorm = np.linalg.norm(c, axis=-1)
    Lh = np.max(cnorm, -1)                                       # (G,)
    kinv = (kinv_exact if exact else kinv_fast)(k["J"], Lh)      # (G,N)
    rx, ry = k["r"][..., 0], k["r"][..., 1]
    rn = np.sqrt(rx * rx + ry * ry)
    ux = k["B"][..., 0] - k["C"][..., 0]
    uy = k["B"][..., 1] - k["C"][..., 1]
    out = (ux * rx + uy * ry) / (L_LINK * np.maximum(rn, 1e-12))
    # B_i in the platform frame: R(phi)^T (B_i - P)
    wx = k["B"][..., 0] - poses[None, :, None, 0]
    wy = k["B"][..., 1] - poses[None, :, None, 1]
    pBx = k["cph"] * wx + k["sph"] * wy
    pBy = -k["sph"] * wx + k["cph"] * wy
    foot = footprint_dist(pBx, pBy)
    # link bodies: stadium of radius SEP_MIN/2 around B_iC_i (LINK_EXT = 0: the
    # 15 mm rounded ends already make it 170 mm long)
    bb = k["b"]
    B = k["B"] - LINK_EXT * bb
    C = k["C"] + LINK_EXT * bb
    sep = np.stack([seg_seg_dist(B[..., i, :], C[..., i, :], B[..., j, :], C[..., j, :])
                    for i, j in ((0, 1), (0, 2), (1, 2))], -1)
    return dict(c=c, beta=beta, A=A, s=s, Lh=Lh, kinv=kinv, out=out, foot=foot,
                sep=sep, cnorm=cnorm, **k)


def objective_batch(x, poses):
    """-(worst kappa^-1) + penalties, for x of shape (G, 9)."""
    m = metrics(x, poses)
    G = x.shape[0]

    def red(a):
        return a.reshape(G, -1)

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
        for a, b in zip(v[:-1], v[1:], strict=True):
            t = np.linspace(0, 1, n_per_seg)[:, None]
            pts.append(a + t * (b - a))
    return np.concatenate(pts)


# ----------------------------------------------------------------------------
# search: multi-start SLSQP on the max-min ("maximise t s.t. kappa_k^-1 >= t")
# ----------------------------------------------------------------------------
BOUNDS = ([(-PLATE_HX, PLATE_HX), (-PLATE_HY, PLATE_HY)] * 3
          + [(-np.pi, np.pi)] * 3)


def constraint_vector(x, poses):
    """Smooth(ish) inequality constraints g(x) >= 0 on a pose grid; the first
    len(poses) entries are kappa^-1 at each pose (the epigraph variable t is
    subtracted by the caller)."""
    m = metrics(x[None], poses)
    return np.concatenate([
        m["kinv"][0].ravel(),
        (m["ab_meas"][0] - AB_MIN).ravel(),
        (m["out"][0] - OUT_MIN).ravel(),
        10.0 * (m["foot"][0] - FOOT_MIN).ravel(),
        10.0 * (m["sep"][0] - SEP_MIN).ravel(),
        (Q_LIM - np.abs(m["q"][0])).ravel(),
        10.0 * (m["cnorm"][0] - C_MIN),
    ])


def slsqp_maximin(x0, poses, maxiter):
    """Maximise t subject to kappa^-1(x, X_k) >= t and all constraints."""
    nk = len(poses)
    k0 = metrics(x0[None], poses)["kinv"].min()
    z0 = np.r_[x0, max(0.0, float(k0))]

    def g(z):
        c = constraint_vector(z[:-1], poses)
        c[:nk] -= z[-1]
        return c

    bnds = list(BOUNDS[:6]) + [(b - np.pi, b + np.pi) for b in x0[6:]] + [(0.0, 1.0)]
    with np.errstate(all="ignore"):
        r = minimize(lambda z: -z[-1], z0, method="SLSQP", bounds=bnds,
                     constraints=[dict(type="ineq", fun=g)],
                     options=dict(maxiter=maxiter, ftol=1e-10))
    x = r.x[:-1].copy()
    x[6:] = np.angle(np.exp(1j * x[6:]))  # wrap beta to (-pi, pi]
    return x


def _stage(args):
    x0, grid_n, maxiter = args
    return slsqp_maximin(np.asarray(x0), region_grid(*grid_n), maxiter)


def _pmap(fun, items, workers):
    if workers <= 1:
        return [fun(it) for it in items]
    import multiprocessing as mp
    with mp.get_context("fork").Pool(workers) as pool:
        return pool.map(fun, items, chunksize=1)


def penalised(x, poses):
    return float(objective_batch(np.atleast_2d(x), poses)[0])


def search(workers=2, verbose=False):
    """Deterministic global search; returns (x, info)."""
    log = (lambda *a: print(*a, file=sys.stderr, flush=True)) if verbose else (lambda *a: None)
    t0 = time.perf_counter()
    lo = np.array([b[0] for b in BOUNDS])
    hi = np.array([b[1] for b in BOUNDS])
    X = lo + (hi - lo) * qmc.Sobol(9, seed=SOBOL_SEED).random(N_SAMPLES)
    small = region_grid(3, 3, 3)
    f = np.concatenate([objective_batch(X[i:i + 1024], small)
                        for i in range(0, len(X), 1024)])
    starts = X[np.argsort(f, kind="stable")[:N_STARTS]]
    log(f"  sampled {N_SAMPLES} candidates in {time.perf_counter() - t0:.1f} s")
    # stage 1: SLSQP on the 3x3x3 grid from every start
    s1 = _pmap(_stage, [(x, (3, 3, 3), 60) for x in starts], workers)
    coarse = region_grid(7, 7, 3)
    v1 = np.array([penalised(x, coarse) for x in s1])
    order = np.argsort(v1, kind="stable")
    log(f"  stage 1 ({len(s1)} starts) done at {time.perf_counter() - t0:.1f} s; "
        f"best worst-case kappa^-1 on 7x7x3: {np.round(-v1[order[:8]], 4).tolist()}")
    # stage 2: the best distinct results on the 7x7x3 grid
    picked = []
    for i in order:
        if len(picked) == N_STAGE2:
            break
        if all(abs(v1[i] - v1[j]) > 1e-4 or np.max(np.abs(s1[i] - s1[j])) > 1e-3 for j in picked):
            picked.append(i)
    s2 = _pmap(_stage, [(s1[i], (7, 7, 3), 150) for i in picked], workers)
    medium = region_grid(15, 15, 5)
    v2 = np.array([penalised(x, medium) for x in s2])
    log(f"  stage 2 done at {time.perf_counter() - t0:.1f} s; worst-case kappa^-1 on "
        f"15x15x5: {np.round(-v2, 4).tolist()}")
    # stage 3: polish the best on the 15x15x5 grid
    ib = int(np.argmin(v2))
    x3 = slsqp_maximin(s2[ib], medium, 100)
    v3 = penalised(x3, medium)
    x_best, v_best = (x3, v3) if v3 <= v2[ib] else (s2[ib], v2[ib])
    log(f"  stage 3 done at {time.perf_counter() - t0:.1f} s; kappa^-1 {-v_best:.6f}")
    info = dict(
        method=(f"Sobol sample (scipy.stats.qmc, seed {SOBOL_SEED:d}, {N_SAMPLES:d} points) scored by the "
                f"penalised objective on a 3x3x3 grid; SLSQP max-min from the best {N_STARTS:d} "
                f"(3x3x3 grid), then the best {N_STAGE2:d} distinct ones on 7x7x3, then the best "
                "on 15x15x5"),
        stage1_best_kinv_7x7x3=(-v1[order[:10]]).tolist(),
        stage2_kinv_15x15x5=(-v2).tolist(),
        final_kinv_15x15x5=-v_best,
        workers=workers,
        time_s=time.perf_counter() - t0,
    )
    return np.asarray(x_best), info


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


def feasible_mask(m, mode):
    """Pose-wise feasibility from metrics (G=1). mode 'design': every design
    criterion except kappa; mode 'kinematic': assembles on the home branch
    (|a_i.b_i| >= 0.05, i.e. away from the branch singularity) within the
    joint limits."""
    ok = np.abs(m["q"][0]).max(-1) <= Q_LIM
    if mode == "kinematic":
        return ok & (m["ab_meas"][0].min(-1) >= 0.05)
    return (ok & (m["ab_meas"][0].min(-1) >= AB_MIN)
            & (m["out"][0].min(-1) >= OUT_MIN)
            & (m["foot"][0].min(-1) >= FOOT_MIN)
            & (m["sep"][0].min(-1) >= SEP_MIN))


def reachable_scan(x, mode):
    """Connected reachable set around home (5 mm / 0.5 deg scan)."""
    out = {}
    step = 0.005
    xs = P_HOME[0] + np.arange(-0.3, 0.3 + 1e-9, step)
    ys = P_HOME[1] + np.arange(-0.3, 0.3 + 1e-9, step)

    def rnd(v):
        return float(np.round(v, 6))

    for phi_deg in (40.0, 45.0, 50.0):
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        poses = np.stack([X.ravel(), Y.ravel(), np.full(X.size, np.deg2rad(phi_deg))], -1)
        m = metrics(x[None], poses, exact=True)
        ok = feasible_mask(m, mode).reshape(X.shape)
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
            x_range=[rnd(X[comp].min()), rnd(X[comp].max())] if comp.any() else None,
            y_range=[rnd(Y[comp].min()), rnd(Y[comp].max())] if comp.any() else None,
            area_m2=rnd(comp.sum() * step ** 2),
            centred_square_half_side=rnd(half * step),
            kinv_min=rnd(kc.min()) if kc.size else None,
            kinv_median=rnd(np.median(kc)) if kc.size else None,
            frac_kinv_ge_0p2=rnd(np.mean(kc >= 0.2)) if kc.size else None,
        )
    # orientation range connected to phi0 at the home position and two corners
    phis = PHI0 + np.deg2rad(np.arange(-90.0, 90.0 + 1e-9, 0.5))
    res = {}
    for name, (px, py) in {"home": tuple(P_HOME), "(0,0)": (0.0, 0.0),
                           "(0.07,0.07)": (0.07, 0.07)}.items():
        poses = np.stack([np.full(phis.size, px), np.full(phis.size, py), phis], -1)
        m = metrics(x[None], poses)
        ok = feasible_mask(m, mode)
        k0 = int(np.argmin(np.abs(phis - PHI0)))
        lo = hi = k0
        if ok[k0]:
            while lo - 1 >= 0 and ok[lo - 1]:
                lo -= 1
            while hi + 1 < ok.size and ok[hi + 1]:
                hi += 1
            res[name] = [rnd(np.degrees(phis[lo])), rnd(np.degrees(phis[hi]))]
        else:
            res[name] = None
    out["phi_range_deg_connected_to_45 (scan limited to 45+-90)"] = res
    return out


def rails_cross(A):
    """Do the stroke segments A_i + [-Q_LIM, Q_LIM] a_i cross in plan view?"""
    res = {}
    for i, j in ((0, 1), (0, 2), (1, 2)):
        d = seg_seg_dist(A[i] - Q_LIM * A_DIR[i], A[i] + Q_LIM * A_DIR[i],
                         A[j] - Q_LIM * A_DIR[j], A[j] + Q_LIM * A_DIR[j])
        res[f"{i + 1}-{j + 1}"] = bool(d == 0.0)
    return res


def kinv_scaled_column(J, scale):
    """sigma_min/sigma_max of J diag(1, 1, scale) (diagnostics only)."""
    Jh = J * np.array([1.0, 1.0, scale])
    sv = np.linalg.svd(Jh, compute_uv=False)
    return sv[..., -1] / sv[..., 0]


def build_report(x, info):
    c, beta = unpack(x)
    A, s = derive(c, beta)
    t0 = time.perf_counter()
    home = np.array([[P_HOME[0], P_HOME[1], PHI0]])
    mh = metrics(x[None], home, exact=True)
    q_home = mh["q"][0, 0]
    assert np.max(np.abs(q_home)) < 1e-12, q_home
    fd_err = jacobian_fd_check(c, A, s)
    med = region_grid(15, 15, 5)
    fine = region_grid(71, 71, 21)
    paths = path_poses()
    m_med = metrics(x[None], med, exact=True)
    m_fine = metrics(x[None], fine, exact=True)
    m_path = metrics(x[None], paths, exact=True)
    # the fast closed-form kappa used by the search agrees with the SVD
    kf = metrics(x[None], med)["kinv"]
    assert np.max(np.abs(kf - m_med["kinv"])) < 1e-8
    s_med, s_fine, s_path = summarize(m_med, med), summarize(m_fine, fine), summarize(m_path, paths)
    checks = {}
    for name, sm in (("grid_15x15x5", s_med), ("grid_71x71x21", s_fine), ("paths", s_path)):
        checks[name] = dict(
            assembles_on_home_branch=sm["branch_sign_kept"] and sm["disc_min"] > 0,
            ab_ok=sm["ab_abs_min"] >= AB_MIN - 1e-6,
            q_ok=sm["q_abs_max"] <= Q_LIM,
            outward_ok=sm["outward_min"] >= OUT_MIN - 1e-6,
            footprint_ok=sm["footprint_clearance_min"] >= FOOT_MIN - 1e-6,
            separation_ok=sm["link_separation_min"] >= SEP_MIN - 1e-6,
            kinv_ok=sm["kinv_min"] >= KINV_MIN,
        )
    c_in_plate = bool(np.all(np.abs(c[:, 0]) <= PLATE_HX + 1e-12)
                      and np.all(np.abs(c[:, 1]) <= PLATE_HY + 1e-12))
    all_ok = all(all(v.values()) for v in checks.values()) and c_in_plate
    reach = dict(design_criteria=reachable_scan(x, "design"),
                 kinematic_only=reachable_scan(x, "kinematic"))
    Lh = float(np.max(np.linalg.norm(c, axis=-1)))
    b_home = np.stack([np.cos(beta), np.sin(beta)], -1)
    Jf = m_fine["J"][0]
    diag = dict(
        note="alternative scalings of the rotation column, for comparison only",
        kinv_min_unscaled_SI=float(kinv_scaled_column(Jf, 1.0).min()),
        kinv_min_times_L_as_literally_briefed=float(kinv_scaled_column(Jf, Lh).min()),
        kinv_min_divided_by_L_used=float(kinv_scaled_column(Jf, 1.0 / Lh).min()),
    )
    pair = {f"{i + 1}-{j + 1}": float(np.linalg.norm(c[i] - c[j]))
            for i, j in ((0, 1), (0, 2), (1, 2))}
    rep = dict(
        conventions=dict(
            units="SI (m, rad)",
            frame="fixed frame at the base centre, z up; pose (x, y, phi) of P",
            cross="u x v = u_x v_y - u_y v_x",
            S_i="(C_i - A_i) x a_i",
            ik="q_i = M_i + s_i sqrt(l^2 - S_i^2), s_i = -sign(a_i.b_i) at home",
            jacobian="row i = [b_ix, b_iy, r_ix b_iy - r_iy b_ix] / (a_i.b_i), r_i = C_i - P",
            kinv=("sigma_min/sigma_max of J_p diag(1, 1, 1/L), L = max_i ||c_i||: the "
                  "rotation column (m/rad) divided by L, i.e. phi_dot measured as the "
                  "speed L*phi_dot of a point at radius L"),
            beta_i="angle of B_i -> C_i at home, in the fixed frame",
            fold_criterion=(f"(B_i - C_i).r_i/(l ||r_i||) >= cos({OUT_MAX_DEG:g} deg) and B_i at least "
                            f"{FOOT_MIN:g} m outside the 150x30 mm plate footprint"),
            link_collision=("link i modelled as the stadium of radius 15 mm around segment "
                            "B_iC_i (170 x 30 mm with rounded ends, one layer): segments >= "
                            f"{SEP_MIN:g} m apart"),
        ),
        guide_angles_deg=ALPHA_DEG.tolist(),
        guide_dirs=A_DIR.tolist(),
        l=L_LINK,
        joint_limits=[-Q_LIM, Q_LIM],
        P_home=[float(P_HOME[0]), float(P_HOME[1])],
        phi0=float(PHI0),
        phi0_deg=float(np.degrees(PHI0)),
        home_pose=[float(P_HOME[0]), float(P_HOME[1]), float(PHI0)],
        c_platform=c.tolist(),
        c=c.tolist(),  # alias of c_platform (platform frame, 3x2)
        c_in_plate_rectangle=c_in_plate,
        c_polar=dict(radius=np.linalg.norm(c, axis=-1).tolist(),
                     angle=np.arctan2(c[:, 1], c[:, 0]).tolist()),
        c_pair_distances=pair,
        beta_home=beta.tolist(),
        beta_home_deg=np.degrees(beta).tolist(),
        link_vs_guide_angle_home_deg=np.degrees(
            np.arccos(np.clip(np.sum(A_DIR * b_home, -1), -1, 1))).tolist(),
        branch_sign=s.tolist(),
        A=A.tolist(),
        A_norm=np.linalg.norm(A, axis=-1).tolist(),
        guide_line_offset_from_P_home=cross2(P_HOME - A, A_DIR).tolist(),
        C_home=mh["C"][0, 0].tolist(),
        homogenizing_length_L=Lh,
        J_home=mh["J"][0, 0].tolist(),
        kinv_home=float(mh["kinv"][0, 0]),
        constraint_levels=dict(AB_MIN=AB_MIN, disc_min_required=(AB_MIN * L_LINK) ** 2,
                               OUT_MAX_DEG=OUT_MAX_DEG, OUT_MIN=OUT_MIN, FOOT_MIN=FOOT_MIN,
                               SEP_MIN=SEP_MIN, LINK_EXT=LINK_EXT, KINV_MIN=KINV_MIN,
                               Q_LIM=Q_LIM, C_MIN=C_MIN),
        region=dict(x=list(X_RANGE), y=list(Y_RANGE), phi=list(PHI_RANGE),
                    phi_deg=[float(np.degrees(p)) for p in PHI_RANGE]),
        search=dict(objective="maximise the worst-case kappa^-1 over the grid subject to "
                    "the constraints", **info),
        region_15x15x5=s_med,
        region_71x71x21=s_fine,
        paths=s_path,
        kinv_scaling_diagnostics=diag,
        jacobian_fd_max_rel_error=fd_err,
        checks=checks,
        all_checks_pass=bool(all_ok),
        reachable=reach,
        rails_stroke_segments_cross_in_plan=rails_cross(A),
        verify_time_s=time.perf_counter() - t0,
    )
    return rep


def print_summary(rep):

    def f6(v):
        return "(" + ", ".join(f"{a:+.6f}" for a in v) + ")"

    print("P-R-R geometry (SI units: m, rad)")
    print(f"  guides alpha = {rep['guide_angles_deg']} deg, l = {rep['l']} m, "
          f"q in [{rep['joint_limits'][0]}, {rep['joint_limits'][1]}] m (home at mid stroke)")
    print(f"  P_home = {f6(rep['P_home'])}, phi0 = {rep['phi0']:.6f} rad "
          f"({rep['phi0_deg']:.4f} deg)")
    for i in range(3):
        print(f"  leg {i + 1}: c = {f6(rep['c_platform'][i])} (|c| = {rep['c_polar']['radius'][i]:.6f}, "
              f"ang {rep['c_polar']['angle'][i]:+.6f})  beta = {rep['beta_home'][i]:+.6f} rad "
              f"({rep['beta_home_deg'][i]:+.4f} deg, {rep['link_vs_guide_angle_home_deg'][i]:.2f} deg "
              f"from a_i)  A = {f6(rep['A'][i])}  s = {rep['branch_sign'][i]:+.0f}")
    print(f"  platform joint spacing: {rep['c_pair_distances']}; c_i inside the plate: "
          f"{rep['c_in_plate_rectangle']}")
    print(f"  homogenizing length L = max||c_i|| = {rep['homogenizing_length_L']:.6f} m "
          f"(kappa^-1 of J_p diag(1,1,1/L)); kappa^-1 at home = {rep['kinv_home']:.4f}")
    for key in ("region_15x15x5", "region_71x71x21", "paths"):
        s = rep[key]
        wp = s["kinv_worst_pose"]
        print(f"  {key} ({s['n_poses']} poses): kappa^-1 min {s['kinv_min']:.4f} at "
              f"({wp[0]:.4f}, {wp[1]:.4f}, {np.degrees(wp[2]):.2f} deg), median "
              f"{s['kinv_median']:.4f}, max {s['kinv_max']:.4f}")
        print(f"      max|q| {s['q_abs_max']:.6f} m; min l^2-S^2 {s['disc_min']:.6e} m^2; "
              f"min|a.b| {s['ab_abs_min']:.4f}; outward min {s['outward_min']:.4f} "
              f"(<= {s['outward_max_angle_deg']:.1f} deg); B clearance {s['footprint_clearance_min']:.4f} m; "
              f"link sep {s['link_separation_min']:.4f} m; branch kept {s['branch_sign_kept']}; "
              f"closure residual {s['closure_residual_max']:.1e} m")
    d = rep["kinv_scaling_diagnostics"]
    print(f"  worst kappa^-1 with other scalings (71x71x21): unscaled SI {d['kinv_min_unscaled_SI']:.4f}, "
          f"diag(1,1,L) {d['kinv_min_times_L_as_literally_briefed']:.4f}, "
          f"diag(1,1,1/L) {d['kinv_min_divided_by_L_used']:.4f} (used)")
    print(f"  Jacobian vs central finite differences of the IK: max rel error "
          f"{rep['jacobian_fd_max_rel_error']:.2e}")
    print(f"  checks: {'ALL PASS' if rep['all_checks_pass'] else 'FAIL'}")
    for k, v in rep["checks"].items():
        print(f"    {k}: {v}")
    print("  reachable set connected to home, 5 mm / 0.5 deg scan of home +- 0.3 m:")
    for mode, rr in rep["reachable"].items():
        print(f"   {mode}:")
        for k, v in rr.items():
            print(f"    {k}: {v}")
    print(f"  rail stroke segments (A_i +- 0.2 a_i) cross in plan view: "
          f"{rep['rails_stroke_segments_cross_in_plan']}")
    print(f"  search {rep['search']['time_s']:.1f} s on {rep['search']['workers']} worker(s), "
          f"verification {rep['verify_time_s']:.1f} s")


def main(argv=None):
    global OUT_MAX_DEG, OUT_MIN, SEP_MIN
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    ap.add_argument("--verbose", action="store_true", help="progress on stderr")
    ap.add_argument("--workers", type=int, default=2, help="processes for the multi-start")
    ap.add_argument("--out-max-deg", type=float, default=OUT_MAX_DEG,
                    help="max angle link/platform radius (fold criterion)")
    ap.add_argument("--sep-min", type=float, default=SEP_MIN,
                    help="min distance between link centre lines [m]")
    args = ap.parse_args(argv)
    OUT_MAX_DEG = args.out_max_deg
    OUT_MIN = float(np.cos(np.deg2rad(OUT_MAX_DEG)))
    SEP_MIN = args.sep_min
    t0 = time.perf_counter()
    x, info = search(workers=args.workers, verbose=args.verbose)
    rep = build_report(x, info)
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
