"""The thesis's ch. 6 design inputs on the P-R-R presets: the
:class:`~prr_dyn.control.convex.inputs.CSDesignInputs` of the ``ch6-step``
design (ch. 6.4), made from the P-R-R's analytic kinematics and the
thesis's numbers:

* ρ = q(x_far) − q(x_start) by the inverse kinematics (4.4) of the design
  step's end points (the path's first vertex and the vertex farthest from
  it; on ``ch6-step`` the whole 30 mm y step);
* the parameter box of :class:`~prr_dyn.control.convex.mismatch.ParameterBox`
  (the thesis masses θ = (m_platform, m_link, m_bracket) between the ch. 5
  initial estimate and the values with the ch. 5 payload, the drive inertia
  between half and twice the datasheet value);
* the workspace of (6.84): the square [0, 70] mm × [0, 70] mm at
  φ ∈ [40°, 50°] (:func:`~prr_dyn.control.convex.mismatch.workspace_poses`)
  closed through (4.4);
* the payload: ch. 5's 0.846 kg at the platform centre;
* the bounds: PPA 0.05 % of the step, the ST band 5 µm scaled by the step
  relative to 30 mm (exactly 5 µm on ``ch6-step``), 0.03 s after the end of
  the motion (:func:`~prr_dyn.control.convex.inputs.default_bounds`).

SI units (m, rad, kg, s).
"""
from __future__ import annotations

import numpy as np

from prr_dyn.control.convex import inputs, mismatch, sync_error
from prr_dyn.model import closure
from prr_dyn.thesis import experiments, prr

__all__ = ["thesis_inputs", "joint_travel"]


def joint_travel(geom: prr.PRRGeometry, start_pose, end_pose) -> np.ndarray:
    """ρ (m) (6.11) between two poses (x, y, φ) (m, m, rad) by (4.4)."""
    return sync_error.joint_travel(lambda pose: prr.inverse_kinematics(geom, pose), start_pose, end_pose)


def thesis_inputs(mech, experiment, reference=None, *, ppa_bound=None, band=None,
                  settle_after=None) -> inputs.CSDesignInputs:
    """The ch. 6 design inputs of a P-R-R preset (module docstring);
    ``reference`` is not needed (the poses are the experiment's vertices).
    The bounds given (%, m, s) win over the thesis's."""
    geom = prr.geometry(mech)
    V = np.asarray(experiment.vertices, float)
    d = np.linalg.norm(V[:, :2] - V[0, :2], axis=1)
    far = int(np.argmax(d))
    rho = joint_travel(geom, V[0], V[far])
    translation = float(np.linalg.norm(V[far, :2] - V[0, :2]))
    ppa, bnd, st, scaling = inputs.default_bounds(translation, ppa_bound=ppa_bound, band=band,
                                                  settle_after=settle_after)
    poses = tuple(mismatch.workspace_poses())
    confs = tuple(closure.solve(mech, mech.data, prr.inverse_kinematics(geom, p), mech.neutral)
                  for p in poses)
    scaling.update(R="1/M* (6.85) over the thesis's parameter box and workspace square",
                   design_step=f"vertex 0 -> vertex {far} of {experiment.name!r}",
                   workspace="the thesis's square [0, 70] mm x [0, 70] mm at phi in [40, 50] deg, "
                             f"{len(poses)} poses")
    return inputs.CSDesignInputs(rho, translation, (0, 1), mismatch.ParameterBox(), confs, poses,
                                 experiments.payload_pi(mech), ppa, bnd, st, None, scaling,
                                 "thesis P-R-R preset (ch. 6.4)")
