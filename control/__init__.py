"""prr_dyn.control: controllers that consume prr_dyn model queries.

Installed as ``prr_dyn.control`` (not ``control``, which is python-control's
import name; see docs/architecture.md, "Layout"). The controllers of the thesis (PID,
synchronized, adaptive synchronized, convex synchronized) land here.
"""
