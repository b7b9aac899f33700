#!/usr/bin/env python3
"""Design the P-R-R's exciting Fourier trajectory and compare it with the
hand-made multi-sine on the same numbers.

    python scripts/design_excitation.py [--iterations 100] [--seed 0] [--write] [--json]

Design (:func:`prr_dyn.identification.excitation_design.design`): around
the centre (35 mm, 35 mm, 45°) of the thesis's workspace square, starting
and ending there at rest, period 1 s, 6 harmonics, 6 periods (6 s, as the
multi-sine), under ch5-quad's limits (v_max 0.2 m/s, a_max 100 m/s²,
ω_max 1 rad/s, α_max 100 rad/s²: the more conservative of ch. 5's two
presets) inside the box [0, 70 mm]² × [40°, 50°] that
scripts/check_prr_workspace.py checks. θ = the thesis's three masses + (b,
F_c, F_s) of each slider. Both trajectories are then sampled at 1 kHz
through the analytic IK (4.4) and their information matrices evaluated
(:func:`prr_dyn.identification.excitation.information`): λ_min (N²),
condition number, Cramér-Rao relative standard deviations at 1 N of force
noise, duration, peak speeds and accelerations against the limits, and
the machine's load (the design time depends on it).

``--write`` stores the design in prr_dyn/thesis/prr_excitation.json (what
:func:`~prr_dyn.identification.excitation.exciting_reference` loads).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import prr_dyn
from prr_dyn import cache
from prr_dyn.errors import PrrDynError
from prr_dyn.identification import excitation as ex
from prr_dyn.identification import excitation_design as exd
from prr_dyn.identification.parameters import thesis_set
from prr_dyn.thesis import experiments
from prr_dyn.thesis.experiments import DEG, MM
from prr_dyn.thesis.reproduce import excitation_reference

START = (35 * MM, 35 * MM, 45 * DEG)
BOX = ((0.0, 0.0, 40 * DEG), (70 * MM, 70 * MM, 50 * DEG))


def describe(mech, ref, pset, limits):
    info = ex.information(mech, ref, pset)
    peaks = ex.reference_peaks(mech, ref)
    within = {k: peaks[k] <= getattr(limits, lim) * (1 + 1e-9)
              for k, lim in (("v", "v_max"), ("a", "a_max"), ("omega", "omega_max"), ("alpha", "alpha_max"))}
    return {"duration_s": float(ref.t[-1]), "lambda_min_N2": info.lambda_min,
            "condition_number": info.condition_number, "peaks": peaks, "within_limits": within,
            "relative_std": dict(zip(info.names, info.relative_std.tolist(), strict=True))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--iterations", type=int, default=100, help="Ipopt iterations (default 100)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--write", action="store_true", help="store the design as the shipped one")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    mech = prr_dyn.load("prr")
    pset = thesis_set(mech)
    limits = ex.Limits.of(experiments.get("ch5-quad"), lower=BOX[0], upper=BOX[1])
    load0 = os.getloadavg()[0]
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        d = exd.design(mech, pset, limits, START, max_iter=args.iterations, seed=args.seed)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        ik = experiments.prr_inverse_kinematics(mech)
        ref = ex.fourier_reference(mech, d.trajectory, ik=ik)
        ex.check_reference(mech, ref, limits, "designed excitation")
    except PrrDynError as exc:
        print(f"design_excitation: {exc}", file=sys.stderr)
        return 2
    out = {"design": {"status": d.status, "iterations": d.iterations, "wall_s": wall, "cpu_s": cpu,
                      "load_average_1min": [load0, os.getloadavg()[0]],
                      "lambda_min_design_grid_N2": d.lambda_min},
           "limits": limits.to_dict(), "noise_N": ex.DEFAULT_TORQUE_NOISE,
           "designed": describe(mech, ref, pset, limits),
           "multi-sine": describe(mech, excitation_reference(mech), pset, limits)}
    pk = out["multi-sine"]["peaks"]
    f = min(1.0, *(getattr(limits, lim) / pk[k] for k, lim in (("v", "v_max"), ("a", "a_max"),
                                                              ("omega", "omega_max"), ("alpha", "alpha_max"))))
    out["multi-sine scaled into the limits"] = dict(describe(mech, excitation_reference(mech, scale=f),
                                                             pset, limits), amplitude_scale=f)
    if args.write:
        fr = ex.declared_friction(mech)
        record = {"command": "python scripts/design_excitation.py --write"
                             + (f" --iterations {args.iterations}" if args.iterations != 100 else "")
                             + (f" --seed {args.seed}" if args.seed else ""),
                  "model": mech.name, "task_coordinates": list(mech.task_coordinates),
                  "model_hash": cache.model_hash(mech),
                  "trajectory": d.trajectory.to_dict(), "parameters": list(d.names),
                  "scale": d.scale.tolist(), "stribeck_velocity": fr.stribeck_velocity.tolist(),
                  "smoothing": fr.smoothing.tolist(), "limits": limits.to_dict(),
                  "measured": {k: v for k, v in out.items() if k not in ("limits",)}}
        ex.SHIPPED.write_text(json.dumps(record, indent=1) + "\n")
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"design: {d.status}, {d.iterations} Ipopt iterations, {wall:.1f} s wall, {cpu:.1f} s CPU, "
          f"load average {load0:.1f} -> {os.getloadavg()[0]:.1f} (2 cores)")
    print(f"limits: v {limits.v_max} m/s, a {limits.a_max} m/s², ω {limits.omega_max} rad/s, "
          f"α {limits.alpha_max} rad/s²; force noise {ex.DEFAULT_TORQUE_NOISE} N")
    for name in ("designed", "multi-sine", "multi-sine scaled into the limits"):
        r = out[name]
        p = r["peaks"]
        extra = f" (amplitudes × {r['amplitude_scale']:.3f})" if "amplitude_scale" in r else ""
        print(f"\n{name}{extra}: {r['duration_s']:.3f} s, λ_min {r['lambda_min_N2']:.4g} N², "
              f"cond {r['condition_number']:.4g}")
        print(f"  peaks: v {p['v']:.4g} m/s, a {p['a']:.4g} m/s², ω {p['omega']:.4g} rad/s, "
              f"α {p['alpha']:.4g} rad/s², min σmin/σmax(J_h) {p['conditioning']:.3g}; within limits: "
              + ", ".join(k for k, v in r["within_limits"].items() if v)
              + ("; EXCEEDS: " + ", ".join(k for k, v in r["within_limits"].items() if not v)
                 if not all(r["within_limits"].values()) else ""))
        print("  relative std (%): " + ", ".join(f"{k} {100 * v:.3g}" for k, v in r["relative_std"].items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
