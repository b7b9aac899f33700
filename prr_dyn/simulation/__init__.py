"""Simulation: the closed-chain plant (``simulator``), task-space
trajectories (``trajectory``), metrics with units in their names
(``metrics``) and ``prr-dyn run`` (``runner``)."""
