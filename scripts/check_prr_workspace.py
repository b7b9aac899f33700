#!/usr/bin/env python3
"""Check the shipped P-R-R (urdf/prr.urdf) over the region that holds every
path of the thesis's experiments: the square [0, 70 mm]² at φ ∈ [40°, 50°].

    python scripts/check_prr_workspace.py [--n 41] [--json]

Reports the worst homogenized inverse condition number of J_p (4.7)
(κ⁻¹ = σ_min/σ_max of J_p·diag(1, 1, 1/L), L = platform joint radius),
the largest slider travel used (mm), the smallest |a_i·b_i| (distance from
the type-I singularity) and the smallest passive-coordinate regularity of
the constrained model, all measured through prr_dyn on the URDF itself.
"""
from __future__ import annotations

import argparse
import json

import numpy as np

import prr_dyn
from prr_dyn.thesis import prr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=41, help="grid points per axis in x and y (φ: n // 4 + 1)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    mech = prr_dyn.load("prr")
    g = prr.geometry(mech)
    worst = {"kinv": (np.inf, None), "q_abs_mm": (0.0, None), "ab": (np.inf, None), "passive": (np.inf, None)}
    for x in np.linspace(0.0, 0.07, args.n):
        for y in np.linspace(0.0, 0.07, args.n):
            for phi in np.radians(np.linspace(40.0, 50.0, args.n // 4 + 1)):
                pose = [x, y, phi]
                q = prr.inverse_kinematics(g, pose)
                J = prr.jacobian_p(g, pose, q)
                kinv = prr.homogenized_inverse_condition(g, J)
                r = g.c @ np.array([[np.cos(phi), np.sin(phi)], [-np.sin(phi), np.cos(phi)]])
                b = np.array([x, y]) + r - (g.A + q[:, None] * g.a)
                ab = np.abs(np.einsum("ij,ij->i", g.a, b / np.linalg.norm(b, axis=1)[:, None])).min()
                for key, value, better in (("kinv", kinv, min), ("q_abs_mm", np.abs(q).max() * 1e3, max),
                                           ("ab", ab, min)):
                    if better(value, worst[key][0]) == value and value != worst[key][0]:
                        worst[key] = (float(value), [float(x), float(y), float(np.degrees(phi))])
    # the constrained model at the corners of the region
    for x in (0.0, 0.07):
        for y in (0.0, 0.07):
            for phi in np.radians([40.0, 50.0]):
                s = mech.state(prr.inverse_kinematics(g, [x, y, phi]))
                if s.singularity < worst["passive"][0]:
                    worst["passive"] = (float(s.singularity), [x, y, float(np.degrees(phi))])
    out = {"platform_radius_m": g.platform_radius, "link_length_m": g.l.tolist(),
           "worst_kinv": worst["kinv"][0], "worst_kinv_pose_m_m_deg": worst["kinv"][1],
           "max_slider_travel_mm": worst["q_abs_mm"][0], "at_pose_m_m_deg": worst["q_abs_mm"][1],
           "min_abs_a_dot_b": worst["ab"][0], "min_passive_regularity_at_corners": worst["passive"][0],
           "grid": [args.n, args.n, args.n // 4 + 1]}
    print(json.dumps(out, indent=2) if args.json else "\n".join(f"{k}: {v}" for k, v in out.items()))


if __name__ == "__main__":
    main()
