"""The cache keys of derived functions: everything a function depends on is in its key."""
from __future__ import annotations

import numpy as np

import prr_dyn
from prr_dyn.cache import model_hash
from prr_dyn.symbolic.resources import resources


def test_the_task_is_part_of_the_model_key():
    """The same URDF and loops with another task (x, y instead of x, y, rz)
    derive other task functions: another key, and each mechanism's compiled
    task Jacobian has its own number of rows (a shared key once gave the
    second mechanism the first one's 2 × 3 Jacobian)."""
    planar = prr_dyn.load("prr", task_coordinates=("x", "y"))
    full = prr_dyn.load("prr")
    assert model_hash(planar) != model_hash(full)
    assert model_hash(full) == model_hash(prr_dyn.load("prr"))          # and it is stable
    for mech, rows in ((planar, 2), (full, 3)):
        Jx = np.asarray(resources(mech).step.task(mech.neutral, np.zeros(mech.n))[1])
        assert Jx.shape == (rows, mech.n)
