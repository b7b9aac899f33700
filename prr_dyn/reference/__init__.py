"""The reference layer: what a controller tracks.

``trajectory``: task-space paths under speed and acceleration limits, mapped
to joint space (:class:`~prr_dyn.reference.trajectory.Reference`, one sample
of which, :class:`~prr_dyn.reference.trajectory.ReferenceSample`, a
controller reads at every step). Below the identification (exciting
trajectories are references), the controllers and the simulator; above the
symbolic layer, whose compiled closure and task functions map a path to
joint space.
"""
