"""Why the collection's true_talos_2_legs needs ``allow_outside_limits``.

Each leg's ankle loop joins the shin crank (``leg_<side>_shin_joint``, its
anchor 0.2 m from the crank axis) to a point of the foot 0.08 m from the
centre of the ankle ball, which the ankle pitch ``leg_<side>_5_joint``
carries. The loop closes iff that crank tip lies 0.08 m from the ball
centre. This scans the crank over a full turn and the ankle over its URDF
limits (1° and 300 steps) and prints where the loop can close, against the
crank's published limits [0, 2.618] rad (those of the knee
``leg_<side>_4_joint``: same lower, upper, effort and velocity).

Usage: python scripts/talos_shin_limits.py     (~20 s on 2 cores)
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

import prr_dyn

ROOT = Path(__file__).resolve().parent.parent / "tests" / "data" / "example_parallel_robots"


def main() -> None:
    folder = ROOT / "true_talos_2_legs"
    mech = prr_dyn.load(folder / "robot.urdf", folder / "robot.prr_dyn.yaml")
    model, data = mech.model, mech.model.createData()
    for side, loop in (("left", "closedloop2_A__closedloop2_B"), ("right", "closedloop1_A__closedloop1_B")):
        lf = next(lf for lf in mech.loop_frames if lf.name == loop)
        ball = model.frames[lf.pred_frame].parentJoint
        shin, ankle = (model.getJointId(f"leg_{side}_{j}") for j in ("shin_joint", "5_joint"))
        i_s, i_a = model.idx_qs[shin], model.idx_qs[ankle]
        q = mech.neutral.copy()
        pin.framesForwardKinematics(model, data, q)
        rod = np.linalg.norm(data.oMf[lf.pred_frame].translation - data.oMi[ball].translation)
        crank = np.linspace(-np.pi, np.pi, 361)
        ankles = np.linspace(model.lowerPositionLimit[i_a], model.upperPositionLimit[i_a], 300)
        miss = np.empty((len(crank), len(ankles)))
        for k, s in enumerate(crank):
            for m, a in enumerate(ankles):
                q[i_s], q[i_a] = s, a
                pin.framesForwardKinematics(model, data, q)
                miss[k, m] = np.linalg.norm(data.oMf[lf.succ_frame].translation
                                            - data.oMi[ball].translation) - rod
        closes = (miss.min(1) <= 0) & (miss.max(1) >= 0)
        lo, hi = model.lowerPositionLimit[i_s], model.upperPositionLimit[i_s]
        within = (crank >= lo) & (crank <= hi)
        print(f"{side}: rod {rod:.4f} m; with the ankle in [{ankles[0]:.3g}, {ankles[-1]:.3g}] rad the "
              f"loop closes for crank angles in [{crank[closes].min():.3f}, {crank[closes].max():.3f}] rad; "
              f"over the published crank limits [{lo:.3f}, {hi:.3f}] rad the tip misses by at least "
              f"{np.abs(miss[within]).min(1).min():.4f} m; assembled crank angle {mech.neutral[i_s]:.4f} rad")


if __name__ == "__main__":
    main()
