#!/usr/bin/env python3
"""Write ``urdf/stewart.urdf``: a 6-UPS Gough-Stewart platform (see urdf/README.md).

    python scripts/make_stewart_urdf.py > urdf/stewart.urdf     # from GEOMETRY below
    python scripts/make_stewart_urdf.py --design                 # the search that chose it (~10 s)
    python scripts/make_stewart_urdf.py --report                 # κ⁻¹ over WORKSPACE through prr_dyn

Geometry. Base joints B_i on a circle of radius R_B in the plane z = 0,
platform joints p_i on a circle of radius R_P in the platform frame, in
three pairs each: base pairs centred at 0°, 120°, 240° (half-separation
θ_b), platform pairs centred at 60°, 180°, 300° (half-separation θ_p); leg
i joins B_i to the nearest platform joint of the neighbouring pair. At the
neutral configuration (all joints 0) the platform frame is parallel to the
world at height H above the base plane: the neutral pose closes exactly by
construction (each leg frame points from B_i to P_i, the prismatic joint
origin sits at the neutral leg length L0_i, so q_a = leg length − L0_i).

Tree (21 joints): per leg, a universal joint at B_i built from two
revolutes (``u1_i`` about the horizontal leg-frame y axis, fixed in the
base; ``u2_i`` about the leg-frame z axis) with a light cross ``cross_i``
between them, the cylinder ``cylinder_i``, the actuated prismatic
``leg_i`` along the leg and the piston ``rod_i`` whose frame is at P_i.
Leg 1 continues to the platform through a spherical joint built from three
revolutes (``s1_1``, ``s2_1``, ``s3_1`` about the world x, y, z axes at
neutral, light links between them); the gimbal singularity (s2 = ±90°) is
far: |s2| stays below 25° over WORKSPACE (``--report``). Legs 2-6 end in
spherical cut joints (``<loop type="spherical">``, point closures) at P_i.

Design (``--design``): θ_b, θ_p and H maximise the worst homogenized
inverse condition number of the task Jacobian over WORKSPACE, subject to
|Δ leg length| ≤ LEG_TRAVEL_MAX, leg lengths within LEG_LENGTH_RANGE, universal and spherical joint deflections
(leg direction from its neutral one, in the base and in the platform
frame) ≤ JOINT_DEFLECTION_MAX, joint pairs ≥ MIN_PAIR_GAP apart
and leg centre lines ≥ MIN_LEG_GAP apart. The task Jacobian is made
dimensionless as in :func:`prr_dyn.model.kinematics.task_singularity`
(rotation rows times the mechanism's characteristic length L).
"""
from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import urdf_writer as w  # noqa: E402

# -- fixed sizes (m) -----------------------------------------------------------
R_B = 0.50                  # base joint circle radius
R_P = 0.30                  # platform joint circle radius
#: chosen by --design (rad, rad, m); see urdf/README.md
GEOMETRY = {"theta_b": np.radians(7.5), "theta_p": np.radians(15.0), "H": 0.60}

# -- workspace of the design and of the report (m, rad) -----------------------
WORKSPACE_TRANSLATION = 0.05     # |x|, |y|, |z − H| ≤ 0.05 m
WORKSPACE_ROTATION = np.radians(10.0)   # roll, pitch, yaw each within ±10°
LEG_TRAVEL_MAX = 0.18            # m, |leg length − L0| within the ±0.20 m stroke
LEG_LENGTH_RANGE = (0.50, 0.85)  # m: the 0.45 m piston stays 0.05 m clear of B_i and 0.05 m inside the 0.45 m housing
JOINT_DEFLECTION_MAX = np.radians(30.0)
MIN_PAIR_GAP = 0.10              # m between the two joints of a pair
MIN_LEG_GAP = 0.09               # m between leg centre lines (two cylinder radii + 10 mm)

# -- parts (SI) ---------------------------------------------------------------
STROKE = 0.20                    # m, prismatic limits ±STROKE about neutral
PLATFORM = dict(m=20.0, radius=0.35, thickness=0.02)          # aluminium disk, 20 kg
CYLINDER = dict(m=4.0, r_out=0.040, r_in=0.032, length=0.45)  # actuator housing from B_i
ROD = dict(m=1.5, radius=0.020, length=0.45)                  # piston + screw, ending at P_i
CROSS = dict(m=0.20, size=0.05)                               # universal-joint cross (cube)
SPHERE_LINK = dict(m=0.05, size=0.03)                         # spherical-joint intermediates
SCREW_LEAD = 0.010               # m/rev ball screw: reduction 2π/lead rad/m
MOTOR_INERTIA = 4.0e-5           # kg m², a 400 W servo rotor with coupling
MOTOR_DAMPING = 1.0e-5           # N m s/rad (viscous, motor side)
FORCE_LIMIT = 2000.0             # N per leg (peak motor torque 3.2 N m through the screw)
LEG_VELOCITY = 0.5               # m/s (3000 rpm through a 10 mm lead)
PASSIVE_LIMIT = 0.8              # rad, universal/spherical joint ranges (±46°)


def base_points(theta_b):
    a = np.array([0, 120, 120, 240, 240, 360], float) * np.pi / 180 + theta_b * np.array([1, -1, 1, -1, 1, -1])
    return np.column_stack([R_B * np.cos(a), R_B * np.sin(a), np.zeros(6)])


def platform_points(theta_p):
    """p_i in the platform frame (m)."""
    a = np.array([60, 60, 180, 180, 300, 300], float) * np.pi / 180 + theta_p * np.array([-1, 1, -1, 1, -1, 1])
    return np.column_stack([R_P * np.cos(a), R_P * np.sin(a), np.zeros(6)])


def rot_rpy(r, p, y):
    """R = Rz(y) Ry(p) Rx(r), vectorized over leading axes."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.stack([np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
                     np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
                     np.stack([-sp, cp * sr, cp * cr], -1)], -2)


def workspace_poses(levels=3):
    """Poses (N×6: x, y, z offset from H, roll, pitch, yaw) on a levels⁶ grid of WORKSPACE."""
    t = np.linspace(-WORKSPACE_TRANSLATION, WORKSPACE_TRANSLATION, levels)
    r = np.linspace(-WORKSPACE_ROTATION, WORKSPACE_ROTATION, levels)
    return np.array(list(itertools.product(t, t, t, r, r, r)))


def characteristic_length(geometry) -> float:
    """The RMS spread about their centroid of the joint origins and loop
    anchors at neutral, as :class:`prr_dyn.model.mechanism.Mechanism`
    computes it for this tree (u1, u2 at B_i; leg_i at P_i; s1-s3 at P_1;
    the five cut anchors at P_2..P_6)."""
    B = base_points(geometry["theta_b"])
    P = platform_points(geometry["theta_p"]) + [0, 0, geometry["H"]]
    pts = np.vstack([B, B, P, P[[0, 0, 0]], P[1:]])
    return float(np.sqrt(np.mean(np.sum((pts - pts.mean(0)) ** 2, axis=1))))


def analyse(geometry, poses):
    """Per pose: homogenized κ⁻¹ of the task Jacobian, leg length change
    (m), deflection of the universal and spherical joints (angle of the leg
    from its neutral direction in the base and in the platform frame, rad),
    legs (B, P)."""
    B = base_points(geometry["theta_b"])
    p = platform_points(geometry["theta_p"])
    H = geometry["H"]
    L0 = np.linalg.norm(p + [0, 0, H] - B, axis=1)
    R = rot_rpy(poses[:, 3], poses[:, 4], poses[:, 5])                 # N×3×3
    Rp = np.einsum("nij,kj->nki", R, p)                                # N×6×3 (world)
    P = poses[:, None, :3] + [0, 0, H] + Rp
    legs = P - B
    length = np.linalg.norm(legs, axis=2)
    d = legs / length[..., None]
    L = characteristic_length(geometry)
    # leg rates = [d_i, (R p_i) × d_i] (v, ω); J_x is its inverse, so the
    # homogenized J_x = diag(1, L) J_x has the reciprocal singular values of
    # J_inv diag(1, 1/L)
    Jinv = np.concatenate([d, np.cross(Rp, d) / L], axis=2)
    s = np.linalg.svd(Jinv, compute_uv=False)
    kappa_inv = s[:, -1] / s[:, 0]
    d0 = (p + [0, 0, H] - B) / L0[:, None]
    d_plat = np.einsum("nji,nkj->nki", R, d)                          # d in the platform frame
    tilt_base = np.arccos(np.clip(np.sum(d * d0, axis=2), -1, 1))
    tilt_plat = np.arccos(np.clip(np.sum(d_plat * d0, axis=2), -1, 1))
    return kappa_inv, length - L0, tilt_base, tilt_plat, B, P


def _segment_gap(a0, a1, b0, b1, samples=21):
    """Smallest distance between segments a and b (sampled; m)."""
    t = np.linspace(0, 1, samples)
    pa = a0[..., None, :] + t[:, None] * (a1 - a0)[..., None, :]
    pb = b0[..., None, :] + t[:, None] * (b1 - b0)[..., None, :]
    return np.linalg.norm(pa[..., :, None, :] - pb[..., None, :, :], axis=-1).min(axis=(-1, -2))


def feasible(geometry, poses) -> tuple[bool, float]:
    """(constraints hold, worst κ⁻¹) over ``poses``."""
    kinv, dl, tb, tp, B, P = analyse(geometry, poses)
    length = np.linalg.norm(P - B, axis=2)
    if (np.abs(dl).max() > LEG_TRAVEL_MAX or length.min() < LEG_LENGTH_RANGE[0]
            or length.max() > LEG_LENGTH_RANGE[1] or max(tb.max(), tp.max()) > JOINT_DEFLECTION_MAX):
        return False, kinv.min()
    p = platform_points(geometry["theta_p"])
    if min(np.linalg.norm(B[0] - B[5]), np.linalg.norm(B[0] - B[1]), np.linalg.norm(p[0] - p[1])) < MIN_PAIR_GAP:
        return False, kinv.min()
    gap = min(_segment_gap(B[i], P[:, i], B[j], P[:, j]).min()
              for i in range(6) for j in range(i + 1, 6))
    return gap >= MIN_LEG_GAP, kinv.min()


def design():
    """Grid search over θ_b, θ_p (5°..55°) and H (0.40..0.90 m)."""
    corners = workspace_poses(2)
    best = None
    for tb in np.radians(np.arange(5, 56, 2.5)):
        for tp in np.radians(np.arange(5, 56, 2.5)):
            for H in np.arange(0.40, 0.91, 0.05):
                g = {"theta_b": tb, "theta_p": tp, "H": H}
                kinv = analyse(g, corners)[0].min()
                if best is not None and kinv <= best[0]:
                    continue
                ok, _ = feasible(g, corners)
                if ok:
                    best = (kinv, g)
    kinv, g = best
    full = feasible(g, workspace_poses(3))
    print(f"best: theta_b = {np.degrees(g['theta_b']):.1f} deg, theta_p = {np.degrees(g['theta_p']):.1f} deg, "
          f"H = {g['H']:.2f} m; worst kappa^-1 over the 2^6 corners {kinv:.3f}, over the 3^6 grid "
          f"{full[1]:.3f} (constraints {'hold' if full[0] else 'VIOLATED'})")
    return g


def make(geometry) -> str:
    B = base_points(geometry["theta_b"])
    p = platform_points(geometry["theta_p"])
    H = geometry["H"]
    P = p + [0, 0, H]
    C = np.array([0.0, 0.0, H])
    kinv = analyse(geometry, np.zeros((1, 6)))[0][0]
    out = ['<?xml version="1.0"?>\n',
           "<!-- 6-UPS Gough-Stewart platform. Generated by scripts/make_stewart_urdf.py;\n"
           "     geometry and its choice in urdf/README.md. z up, gravity -z.\n"
           f"     Base joints on a {R_B} m circle (pairs at 0/120/240 deg +- "
           f"{np.degrees(geometry['theta_b']):.2f} deg), platform joints on a {R_P} m circle\n"
           f"     (pairs at 60/180/300 deg +- {np.degrees(geometry['theta_p']):.2f} deg); neutral "
           f"(all joints 0): platform at z = {H} m,\n"
           f"     parallel to the base; homogenized kappa^-1 of the task Jacobian there {kinv:.4f}. -->\n",
           '<robot name="stewart">\n', w.link("base")]
    cross = w.box(CROSS["m"], *(3 * [CROSS["size"]]))
    small = w.box(SPHERE_LINK["m"], *(3 * [SPHERE_LINK["size"]]))
    cyl = w.tube_x(CYLINDER["m"], CYLINDER["r_out"], CYLINDER["r_in"], CYLINDER["length"])
    rod = w.cylinder_x(ROD["m"], ROD["radius"], ROD["length"])
    passive = (-PASSIVE_LIMIT, PASSIVE_LIMIT, 0.0, 10.0)
    R1 = None
    for i in range(6):
        k = i + 1
        leg = P[i] - B[i]
        L0 = float(np.linalg.norm(leg))
        R = w.rotation_from_x(leg)          # x along the leg, y horizontal
        R1 = R if i == 0 else R1
        out.append(w.joint(f"u1_{k}", "revolute", "base", f"cross_{k}", B[i], R, (0, 1, 0), passive))
        out.append(w.link(f"cross_{k}", CROSS["m"], cross))
        out.append(w.joint(f"u2_{k}", "revolute", f"cross_{k}", f"cylinder_{k}", axis=(0, 0, 1), limit=passive))
        out.append(w.link(f"cylinder_{k}", CYLINDER["m"], cyl, (CYLINDER["length"] / 2, 0, 0)))
        out.append(w.joint(f"leg_{k}", "prismatic", f"cylinder_{k}", f"rod_{k}", (L0, 0, 0), axis=(1, 0, 0),
                           limit=(-STROKE, STROKE, FORCE_LIMIT, LEG_VELOCITY)))
        out.append(w.link(f"rod_{k}", ROD["m"], rod, (-ROD["length"] / 2, 0, 0)))
    # leg 1's spherical joint: three revolutes about world x, y, z at neutral
    out.append(w.joint("s1_1", "revolute", "rod_1", "sphere_a_1", R=R1.T, axis=(1, 0, 0), limit=passive))
    out.append(w.link("sphere_a_1", SPHERE_LINK["m"], small))
    out.append(w.joint("s2_1", "revolute", "sphere_a_1", "sphere_b_1", axis=(0, 1, 0), limit=passive))
    out.append(w.link("sphere_b_1", SPHERE_LINK["m"], small))
    out.append(w.joint("s3_1", "revolute", "sphere_b_1", "platform", axis=(0, 0, 1), limit=passive))
    # platform frame: at P_1, parallel to the world at neutral
    plate = w.disk_z(PLATFORM["m"], PLATFORM["radius"], PLATFORM["thickness"])
    out.append(w.link("platform", PLATFORM["m"], plate, C - P[0]))
    out.append(w.joint("platform_center_joint", "fixed", "platform", "platform_center", C - P[0]))
    out.append(w.link("platform_center"))
    for i in range(1, 6):
        out.append(w.ball_loop(f"ball_{i + 1}", f"rod_{i + 1}", (0, 0, 0), "platform", P[i] - P[0]))
    reduction = 2 * np.pi / SCREW_LEAD
    for k in range(1, 7):
        out.append(w.transmission(f"leg_{k}", f"motor_{k}", reduction, MOTOR_INERTIA, MOTOR_DAMPING))
    out.append(w.task("platform_center", "x y z rx ry rz"))
    out.append("</robot>\n")
    return "".join(out)


def report(path: Path) -> None:
    """κ⁻¹ of the shipped URDF over the 3⁶ WORKSPACE grid through prr_dyn."""
    import prr_dyn
    from prr_dyn.model.kinematics import task_pose, task_singularity

    mech = prr_dyn.load(path)
    poses = workspace_poses(3)
    _, dl, *_ = analyse(GEOMETRY, poses)
    print(f"characteristic length L = {mech.characteristic_length:.6f} m "
          f"(design formula {characteristic_length(GEOMETRY):.6f} m)")
    mus, s2, pose_err = [], [], 0.0
    s2_index = mech.model.idx_qs[mech.model.getJointId("s2_1")]
    for pose, dq in zip(poses, dl, strict=True):
        st = mech.state(dq)
        mus.append(task_singularity(st))
        s2.append(abs(st.q[s2_index]))
        pose_err = max(pose_err, np.abs(task_pose(st)[:3] - (pose[:3] + [0, 0, GEOMETRY["H"]])).max())
    mus = np.array(mus)
    k = int(np.argmin(mus))
    print(f"{len(poses)} poses (|x|,|y|,|z-H| <= {WORKSPACE_TRANSLATION} m, |roll|,|pitch|,|yaw| <= "
          f"{np.degrees(WORKSPACE_ROTATION):.0f} deg): kappa^-1 min {mus.min():.4f} at pose {np.round(poses[k], 4)}, "
          f"at neutral {task_singularity(mech.state(np.zeros(6))):.4f}; largest |leg travel| "
          f"{np.abs(dl).max() * 1e3:.1f} mm; largest |s2_1| {np.degrees(max(s2)):.1f} deg; "
          f"task position vs design pose {pose_err:.1e} m")


def main(argv=None) -> int:
    return w.generator_main(argv, __doc__, "stewart.urdf", make, design, report, GEOMETRY)


if __name__ == "__main__":
    sys.exit(main())
