#!/usr/bin/env python3
"""Write ``urdf/delta.urdf``: a rotary Delta robot with parallelogram forearms (see urdf/README.md).

    python scripts/make_delta_urdf.py > urdf/delta.urdf     # from GEOMETRY below
    python scripts/make_delta_urdf.py --design               # the search that chose it (~10 s)
    python scripts/make_delta_urdf.py --report               # κ⁻¹ over WORKSPACE through prr_dyn

Geometry (Clavel's Delta). Three motors on the base at radius R_A, legs at
γ_i = 0°, 120°, 240° about z; motor i turns the upper arm (length L_A)
about the horizontal axis u_i tangent to the circle. Each forearm is a
parallelogram: two rods of length L_F joining the elbow edge (width W,
along u_i) to the platform edge (same width, at radius R_P from the
platform centre). At the neutral configuration (all joints 0) the upper
arms point outwards THETA0 below the horizontal and the platform centre
is on the axis at depth Z0 (solved from the geometry, so the neutral pose
closes exactly).

Modelling. A rod with ball joints at both ends spins idly about its own
axis; each rod here has a universal joint at the elbow (two revolutes:
``u1_ij`` about u_i, ``u2_ij`` about the rod-frame z axis, a light cross
between them) and a ball joint at the platform, which constrains the same
distance without the spin. Rod ``1a`` carries the platform in the tree
through a spherical joint of three revolutes (``s1_1a`` about z,
``s2_1a`` about x, ``s3_1a`` about y of the rod frame); the other five
rods end in spherical cut joints (point closures). Since the parallelograms
keep the platform's orientation, the relative rotation of rod 1a and
platform is R_z(−β) R_y(−θ) (β the out-of-plane swing, θ the in-plane
angle), so ``s2_1a`` ≡ 0 and the gimbal singularity (s2 = ±90°) is never
approached. 18 tree joints, 5 loops (15 rows), mobility 3 = the motors:
the platform translates (x, y, z).

Design (``--design``): THETA0, L_A, L_F (R_A, R_P, W fixed) maximise the
worst inverse condition number of the task Jacobian over WORKSPACE (a
cylinder about the neutral point; all columns are revolute, so the
homogenization of :func:`prr_dyn.model.kinematics.task_singularity`
divides every column by the same L and does not change it), subject to
reachability, the elbow angle between upper arm and forearm within
ELBOW_RANGE (away from the serial singularity) and the universal joints'
out-of-plane swing ≤ SWING_MAX.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import urdf_writer as w  # noqa: E402

# -- fixed sizes (m) -----------------------------------------------------------
R_A = 0.20            # motor axes' distance from the centre
R_P = 0.05            # platform edge midpoints' distance from the platform centre
W = 0.10              # parallelogram width (rod spacing along u_i)
GAMMA = np.radians([0.0, 120.0, 240.0])
#: chosen by --design (rad, m, m); see urdf/README.md
GEOMETRY = {"theta0": np.radians(20.0), "L_A": 0.45, "L_F": 0.70}

# -- workspace (m) ---------------------------------------------------------------
WORKSPACE_RADIUS = 0.20        # horizontal radius about the neutral point
WORKSPACE_HEIGHT = 0.10        # z within ±0.05 m of the neutral depth
ELBOW_RANGE = np.radians([30.0, 150.0])
SWING_MAX = np.radians(35.0)

# -- parts (SI) -------------------------------------------------------------------
ARM = dict(m=1.2, r_out=0.025, r_in=0.021)                   # aluminium tube + elbow block, L_A long
ROD = dict(m=0.12, r_out=0.008, r_in=0.006)                  # carbon-fibre tube, L_F long
CROSS = dict(m=0.02, size=0.02)                              # universal-joint cross (cube)
SPHERE_LINK = dict(m=0.01, size=0.015)                       # spherical-joint intermediates
PLATFORM = dict(m=0.6, radius=0.08, thickness=0.012)         # aluminium disk with tool flange
GEAR_RATIO = 20.0                # planetary gearbox
MOTOR_INERTIA = 1.0e-4           # kg m², a 750 W servo rotor + gearbox input
MOTOR_DAMPING = 2.0e-5           # N m s/rad (viscous, motor side)
TORQUE_LIMIT = 60.0              # N m at the arm (peak 3 N m × 20)
MOTOR_VELOCITY = 15.0            # rad/s at the arm (3000 rpm / 20 ≈ 15.7)
MOTOR_RANGE = (-1.2, 1.2)        # rad about neutral
PASSIVE_LIMIT = 1.2              # rad, universal/spherical joint ranges


def legs(g):
    """Per leg: motor axis point A_i, axis u_i, radial r_i (world, m)."""
    r = np.column_stack([np.cos(GAMMA), np.sin(GAMMA), np.zeros(3)])
    u = np.column_stack([-np.sin(GAMMA), np.cos(GAMMA), np.zeros(3)])
    return R_A * r, u, r


def arm_direction(theta, r):
    """Upper-arm unit vector at arm angle θ below the horizontal (rotation about u_i)."""
    return np.cos(theta)[..., None] * r + np.sin(theta)[..., None] * np.array([0, 0, -1.0])


def neutral_depth(g) -> float:
    """Z0 < 0: platform centre height at neutral from |P_i − E_i| = L_F."""
    radial = R_A - R_P + g["L_A"] * np.cos(g["theta0"])
    return -(g["L_A"] * np.sin(g["theta0"]) + np.sqrt(g["L_F"] ** 2 - radial ** 2))


def workspace_points(g, n_r=5, n_phi=12, n_z=5):
    """A polar grid of the WORKSPACE cylinder (world, m), centre first."""
    z0 = neutral_depth(g)
    pts = [[0.0, 0.0, z0 + dz] for dz in np.linspace(-WORKSPACE_HEIGHT / 2, WORKSPACE_HEIGHT / 2, n_z)]
    for rho in np.linspace(WORKSPACE_RADIUS / (n_r - 1), WORKSPACE_RADIUS, n_r - 1):
        for phi in np.linspace(0, 2 * np.pi, n_phi, endpoint=False):
            for dz in np.linspace(-WORKSPACE_HEIGHT / 2, WORKSPACE_HEIGHT / 2, n_z):
                pts.append([rho * np.cos(phi), rho * np.sin(phi), z0 + dz])
    return np.array(pts)


def inverse_kinematics(g, c):
    """Arm angles θ_i (rad below horizontal, N×3) for platform centres c
    (N×3), on the neutral branch (elbows out); NaN where unreachable."""
    A, u, r = legs(g)
    La, Lf = g["L_A"], g["L_F"]
    P = c[:, None, :] + R_P * r                                       # N×3×3 edge midpoints
    rel = P - A
    px = np.sum(rel * r, axis=2)                                      # radial
    pz = rel[..., 2]
    py = np.sum(rel * u, axis=2)
    # px cos θ − pz sin θ = K with K = (|rel|² + L_A² − L_F²) / (2 L_A)
    K = (px ** 2 + py ** 2 + pz ** 2 + La ** 2 - Lf ** 2) / (2 * La)
    rho, psi = np.hypot(px, pz), np.arctan2(-pz, px)
    with np.errstate(invalid="ignore"):
        return psi - np.arccos(K / rho)        # θ = ψ − acos(K/ρ): the elbow-out branch


def analyse(g, c):
    """Per point: κ⁻¹ of J_x, arm angles θ (rad), elbow angle and swing (rad)."""
    A, u, r = legs(g)
    theta = inverse_kinematics(g, c)
    a = arm_direction(theta, r)                                       # N×3×3
    E = A + g["L_A"] * a
    P = c[:, None, :] + R_P * r
    d = P - E
    # d_i·ċ = d_i·(u_i × L_A a_i) θ̇_i  →  J_x = D⁻¹ diag(b)
    b = np.sum(d * np.cross(u, g["L_A"] * a), axis=2)
    J = np.linalg.solve(d, b[..., None] * np.eye(3))
    s = np.linalg.svd(J, compute_uv=False)
    dn = d / np.linalg.norm(d, axis=2, keepdims=True)
    elbow = np.arccos(np.clip(np.sum(a * dn, axis=2), -1, 1))
    swing = np.abs(np.arcsin(np.clip(np.sum(dn * u, axis=2), -1, 1)))
    return s[:, -1] / s[:, 0], theta, elbow, swing


def feasible(g, c):
    """(constraints hold, worst κ⁻¹) over the points ``c``."""
    if not np.all(np.isfinite(inverse_kinematics(g, c))):
        return False, 0.0                                             # a point out of reach
    kinv, theta, elbow, swing = analyse(g, c)
    ok = (np.all(np.isfinite(kinv))
          and elbow.min() >= ELBOW_RANGE[0] and elbow.max() <= ELBOW_RANGE[1] and swing.max() <= SWING_MAX
          and np.abs(theta - g["theta0"]).max() <= 0.8 * MOTOR_RANGE[1])
    return bool(ok), float(np.nanmin(kinv)) if np.any(np.isfinite(kinv)) else 0.0


def design():
    """Grid search over THETA0 (−10°..60°), L_A (0.25..0.45 m), L_F (0.6..1.0 m)."""
    best = None
    for t0 in np.radians(np.arange(-10, 61, 2.5)):
        for La in np.arange(0.25, 0.451, 0.025):
            for Lf in np.arange(0.60, 1.001, 0.05):
                g = {"theta0": t0, "L_A": La, "L_F": Lf}
                if (R_A - R_P + La * np.cos(t0)) >= Lf:
                    continue
                ok, kinv = feasible(g, workspace_points(g, 3, 8, 3))
                if ok and (best is None or kinv > best[0]):
                    best = (kinv, g)
    kinv, g = best
    full = feasible(g, workspace_points(g))
    print(f"best: theta0 = {np.degrees(g['theta0']):.1f} deg, L_A = {g['L_A']:.3f} m, L_F = {g['L_F']:.3f} m, "
          f"Z0 = {neutral_depth(g):.4f} m; worst kappa^-1 {kinv:.3f} (coarse grid), {full[1]:.3f} "
          f"(report grid; constraints {'hold' if full[0] else 'VIOLATED'})")
    return g


def make(g) -> str:
    A, u, r = legs(g)
    La, Lf = g["L_A"], g["L_F"]
    z0 = neutral_depth(g)
    C = np.array([0.0, 0.0, z0])
    kinv = analyse(g, C[None])[0][0]
    out = ['<?xml version="1.0"?>\n',
           "<!-- Rotary Delta robot with parallelogram forearms. Generated by\n"
           "     scripts/make_delta_urdf.py; geometry and its choice in urdf/README.md. z up, gravity -z.\n"
           f"     Motors at radius {R_A} m, upper arms {La} m, forearm rods {Lf} m, parallelogram width {W} m,\n"
           f"     platform edges at radius {R_P} m. Neutral (all joints 0): arms {np.degrees(g['theta0']):.2f} deg "
           f"below horizontal,\n     platform centre at z = {z0:.6f} m; kappa^-1 of the task Jacobian there "
           f"{kinv:.4f}. -->\n",
           '<robot name="delta">\n', w.link("base")]
    arm_I = w.tube_x(ARM["m"], ARM["r_out"], ARM["r_in"], La)
    rod_I = w.tube_x(ROD["m"], ROD["r_out"], ROD["r_in"], Lf)
    cross = w.box(CROSS["m"], *(3 * [CROSS["size"]]))
    small = w.box(SPHERE_LINK["m"], *(3 * [SPHERE_LINK["size"]]))
    passive = (-PASSIVE_LIMIT, PASSIVE_LIMIT, 0.0, 20.0)
    platform_R = platform_p = None
    for i in range(3):
        k = i + 1
        a0 = arm_direction(np.array(g["theta0"]), r[i])
        R_arm = np.column_stack([a0, u[i], np.cross(a0, u[i])])        # x along the arm, y = u_i
        out.append(w.joint(f"motor_{k}", "revolute", "base", f"arm_{k}", A[i], R_arm, (0, 1, 0),
                           (*MOTOR_RANGE, TORQUE_LIMIT, MOTOR_VELOCITY)))
        out.append(w.link(f"arm_{k}", ARM["m"], arm_I, (La / 2, 0, 0)))
        E = A[i] + La * a0
        P = C + R_P * r[i]
        for side, sign in (("a", 1.0), ("b", -1.0)):
            name = f"{k}{side}"
            e, p = E + sign * W / 2 * u[i], P + sign * W / 2 * u[i]
            d = (p - e) / np.linalg.norm(p - e)
            R_rod = np.column_stack([d, u[i], np.cross(d, u[i])])      # x along the rod, y = u_i
            out.append(w.joint(f"u1_{name}", "revolute", f"arm_{k}", f"cross_{name}", R_arm.T @ (e - A[i]),
                               R_arm.T @ R_rod, (0, 1, 0), passive))
            out.append(w.link(f"cross_{name}", CROSS["m"], cross))
            out.append(w.joint(f"u2_{name}", "revolute", f"cross_{name}", f"rod_{name}", axis=(0, 0, 1),
                               limit=passive))
            out.append(w.link(f"rod_{name}", ROD["m"], rod_I, (Lf / 2, 0, 0)))
            if name == "1a":
                platform_R, platform_p = R_rod, p
                out.append(w.joint("s1_1a", "revolute", "rod_1a", "sphere_a_1a", (Lf, 0, 0), axis=(0, 0, 1),
                                   limit=passive))
                out.append(w.link("sphere_a_1a", SPHERE_LINK["m"], small))
                out.append(w.joint("s2_1a", "revolute", "sphere_a_1a", "sphere_b_1a", axis=(1, 0, 0),
                                   limit=passive))
                out.append(w.link("sphere_b_1a", SPHERE_LINK["m"], small))
                out.append(w.joint("s3_1a", "revolute", "sphere_b_1a", "platform", axis=(0, 1, 0),
                                   limit=passive))
                plate = w.disk_z(PLATFORM["m"], PLATFORM["radius"], PLATFORM["thickness"])
                out.append(w.link("platform", PLATFORM["m"], plate, R_rod.T @ (C - p), R_rod.T))
                out.append(w.joint("platform_center_joint", "fixed", "platform", "platform_center",
                                   R_rod.T @ (C - p), R_rod.T))
                out.append(w.link("platform_center"))
    loops = []
    for i in range(3):
        P = C + R_P * r[i]
        for side, sign in (("a", 1.0), ("b", -1.0)):
            name = f"{i + 1}{side}"
            if name != "1a":
                p = P + sign * W / 2 * u[i]
                loops.append(w.ball_loop(f"ball_{name}", f"rod_{name}", (Lf, 0, 0), "platform",
                                         platform_R.T @ (p - platform_p)))
    out += loops
    for k in range(1, 4):
        out.append(w.transmission(f"motor_{k}", f"servo_{k}", GEAR_RATIO, MOTOR_INERTIA, MOTOR_DAMPING))
    out.append(w.task("platform_center", "x y z"))
    out.append("</robot>\n")
    return "".join(out)


def report(path: Path) -> None:
    """κ⁻¹ of the shipped URDF over the WORKSPACE grid through prr_dyn."""
    import prr_dyn
    from prr_dyn.model.kinematics import task_pose, task_singularity

    mech = prr_dyn.load(path)
    c = workspace_points(GEOMETRY)
    kinv_design, theta, elbow, swing = analyse(GEOMETRY, c)
    s2 = mech.model.idx_qs[mech.model.getJointId("s2_1a")]
    mus, s2_max, pose_err, guess = [], 0.0, 0.0, None
    for ck, th in zip(c, theta, strict=True):
        st = mech.state(th - GEOMETRY["theta0"], q_guess=guess)
        mus.append(task_singularity(st))
        s2_max = max(s2_max, abs(st.q[s2]))
        pose_err = max(pose_err, np.abs(task_pose(st) - ck).max())
    mus = np.array(mus)
    k = int(np.argmin(mus))
    print(f"{len(c)} points (cylinder radius {WORKSPACE_RADIUS} m, height {WORKSPACE_HEIGHT} m about "
          f"z = {neutral_depth(GEOMETRY):.4f} m): kappa^-1 min {mus.min():.4f} at {np.round(c[k], 4)} "
          f"(design formula {kinv_design.min():.4f}), at neutral {task_singularity(mech.state(np.zeros(3))):.4f}; "
          f"arm angle travel {np.degrees(np.abs(theta - GEOMETRY['theta0']).max()):.1f} deg; elbow angle "
          f"{np.degrees(elbow.min()):.1f}..{np.degrees(elbow.max()):.1f} deg; "
          f"swing <= {np.degrees(swing.max()):.1f} deg; "
          f"max |s2_1a| {s2_max:.1e} rad; task position vs design point {pose_err:.1e} m")


def main(argv=None) -> int:
    return w.generator_main(argv, __doc__, "delta.urdf", make, design, report, GEOMETRY)


if __name__ == "__main__":
    sys.exit(main())
