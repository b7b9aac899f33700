"""prr-dyn's simulator against MuJoCo on the exported MJCF (1 s open loop).

    python scripts/compare_mujoco.py [MODEL ...] [--json]

For each mechanism: the mass-matrix agreement at the keyframe and the
deviations of :func:`prr_dyn.interop.mujoco_check.compare_open_loop` under
the open-loop forces of ``tests/test_mjcf.py``, with the export's
solref/solimp and with MuJoCo's defaults (solref 0.02 s, 1; solimp 0.9,
0.95, 0.001, 0.5, 2). Lengths in m, angles in rad.
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import pinocchio as pin

import prr_dyn
from prr_dyn.interop import mjcf, mujoco_check

MUJOCO_DEFAULTS = {"solref": (0.02, 1.0), "solimp": (0.9, 0.95, 0.001, 0.5, 2.0)}

#: name → (forces, start) of the open-loop input (as in tests/test_mjcf.py)
INPUTS = {
    "prr": (mujoco_check.sine_forces([10, -8, 9], [2.0, 2.5, 3.0], np.pi / 2), None),
    "five_bar": (mujoco_check.sine_forces([5e-3, -4e-3], [1.0, 1.3], np.pi / 2), "hanging"),
    "stewart": (None, "gravity held"),
}


def _hanging(mech):
    """The five-bar's hanging equilibrium (as in tests/conftest.py)."""
    from prr_dyn.model import statics
    guess = statics.continue_to(mech, [[-2.5, -4.0], [-2.48, -3.80]])
    return statics.equilibrium(mech, [-2.48, -3.80], q_guess=guess)


def row(name: str) -> dict:
    mech = prr_dyn.load(name)
    forces, start = INPUTS[name]
    q_a0 = q_guess = None
    if start == "hanging":
        q_a0, q_guess = _hanging(mech)
    if start == "gravity held":                  # τ = G(q₀) + ±5 N cosines (tests/test_mjcf.py)
        forces = mujoco_check.gravity_held_forces(mech)
    M = mujoco_check.mujoco_mass_matrix(mech)
    Mp = pin.crba(mech.model, mech.model.createData(), mech.neutral)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    out = {"model": name, "mass_matrix_rel_error": float(np.abs(M - Mp).max() / np.abs(Mp).max()),
           "solref": list(mjcf.DEFAULT_SOLREF), "solimp": list(mjcf.DEFAULT_SOLIMP),
           "timestep_s": mjcf.DEFAULT_TIMESTEP}
    for label, opts in (("export", {}), ("mujoco_defaults", MUJOCO_DEFAULTS)):
        r = mujoco_check.compare_open_loop(mech, forces, 1.0, q_a0=q_a0, q_guess=q_guess, **opts)
        out[label] = {k: float(v) for k, v in vars(r).items()}
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("models", nargs="*", default=list(INPUTS))
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    rows = [row(m) for m in a.models]
    if a.json:
        print(json.dumps(rows, indent=2))
        return
    print("| model | M rel. error | settings | loop gap (m) | actuated dev. | passive dev. | travel |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        for label in ("export", "mujoco_defaults"):
            c = r[label]
            print(f"| {r['model']} | {r['mass_matrix_rel_error']:.2g} | {label} | {c['max_loop_gap']:.2g} | "
                  f"{c['max_joint_deviation']:.2g} | {c['max_passive_deviation']:.2g} | {c['max_travel']:.3g} |")


if __name__ == "__main__":
    main()
