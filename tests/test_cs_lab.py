"""The C-S controller with the declared friction fed forward, on the
laboratory plant (prr_dyn.thesis.ch6_lab, docs/departures.md §6)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from prr_dyn.control import base, registry
from prr_dyn.control.convex.robustness import judge
from prr_dyn.simulation import plants
from prr_dyn.simulation.simulator import Simulator
from prr_dyn.thesis import experiments

#: samples of the compiled-against-Python run: 0.2 s, the whole 0.19 s step
#: (its acceleration pulses and the stop, where v̂ crosses the Coulomb switch)
SAMPLES = 200


@pytest.fixture(scope="module")
def lab(prr):
    """The lab plant, variation 0, with the sliders' friction at its
    datasheet magnitudes (factor 1: 40 N Coulomb, 52 N break-away, 50 N s/m
    added), on which the feed-forward's effect was measured; the
    identified plant has about half of it (docs/plant.md, "Identification")."""
    st = experiments.setup("ch6-step", mech=prr)
    st.plant = plants.lab_plant(st, 0, friction_scale=1.0, viscous_scale=1.0)
    return st, Simulator(prr, st.plant, dt=st.dt), plants.lab_friction(prr, 1.0, st.dt, 1.0)


def _make(st, sim, **options):
    model = base.ControllerModel(st.mech, st.plant.armature, resources=sim.res)
    ctx = base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, st.experiment,
                                 st.reference)
    return registry.make("cs", ctx, with_summary=False, **options)




def test_cs_friction_feedforward_acts(lab):
    """The cs law with the friction blocks on the lab plant (delay,
    calibration errors, Coulomb/Stribeck friction): the feed-forward acts,
    the commanded force differs from the plain law's by more than 10 N (the
    lab's 40-52 N Coulomb/break-away friction while moving)."""
    st, sim, fr = lab
    ref = st.reference.head(SAMPLES)
    a = sim.run(_make(st, sim, friction_feedforward=fr), ref, progress=False, compiled=False)
    plain = sim.run(_make(st, sim), ref, progress=False, compiled=False)
    assert np.abs(plain.tau_cmd - a.tau_cmd).max() > 10.0


def test_feedforward_removes_the_coulomb_error_after_the_step(lab):
    """On the lab plant with the delay, the drive lag and the calibration
    errors off (the elements the feed-forward cannot act on: measured in
    scripts/cs_lab.py), ST without the feed-forward is far above the 5 µm
    band: the combination's feedback alone must overcome the 40 N Coulomb
    and 52 N break-away friction, and the slider sticks where the feedback
    force falls below it (measured 96.7 µm). Feeding the declared friction
    forward cancels it while the slider moves, so the step ends inside the
    band (measured 2.4 µm): ST with ≤ band, without > 10 × with."""
    st, _, fr = lab
    sim = Simulator(st.mech, dataclasses.replace(st.plant, delay=0, drive_lag=0.0, geometry=None),
                    dt=st.dt)
    st_v = {}
    for name, ff in (("off", False), ("on", fr)):
        ctrl = _make(st, sim, friction_feedforward=ff)
        res = sim.run(ctrl, st.reference, progress=False, compiled=False)
        st_v[name] = judge(res.pose, st.reference, ctrl.design.problem)["ST"]["value"]
    prob = ctrl.design.problem
    assert st_v["on"] <= prob.band
    assert st_v["off"] > 10.0 * st_v["on"]
