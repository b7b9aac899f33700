"""The A-S estimator does not drift (control/adaptive.py, docs/identification.md,
"Why the estimates drifted"): on ch5-quad with drive friction in θ, default
encoders and the damped plant, the earlier estimator (first-order
prediction filter, measured tracking regressor, unscaled P̄) drives m_link
far off; the default keeps every mass within ±20 % of the plant's over the
whole run, the projection inactive on them, and finds the drive damping.
With the friction terms the plant has (its declared viscous damping), every
estimate stays within ±20 % over the whole of ch5-quad and the projection
never acts."""
from __future__ import annotations

import numpy as np
import pytest

from prr_dyn.control import base, registry
from prr_dyn.errors import InputValueError
from prr_dyn.identification.friction import friction_set
from prr_dyn.identification.parameters import thesis_set
from prr_dyn.model.friction import DriveFriction
from prr_dyn.simulation.simulator import Simulator
from prr_dyn.thesis import experiments
from prr_dyn.thesis.experiments import THETA0

#: the estimator before the fix, as options of today's controller
OLD = {"filter_order": 1, "adaptation": "measured", "scale": 1.0}

_CACHE = {}
#: samples of the drift test: 1.2 s of ch5-quad, three edges and their dwells
SAMPLES = 1200


def _setup(prr):
    if "st" not in _CACHE:
        st = experiments.setup("ch5-quad", mech=prr)
        _CACHE["st"] = (st, Simulator(prr, st.plant, dt=st.dt))
    return _CACHE["st"]


def _context(st, sim):
    model = base.ControllerModel(st.mech, st.plant.armature, resources=sim.res)
    return base.ControllerContext(st.mech, model, st.dt, st.plant.force_limit, st.experiment,
                                  st.reference)


def _make(st, sim, masses="scaled", **options):
    """A-S with (b, F_c, F_s) per slider, the thesis's masses (``masses``:
    their rotational inertia, :func:`~prr_dyn.identification.parameters.mass_set`)."""
    # friction from 0 (not from the declared damping): b̂ has to be found
    theta0 = np.concatenate([THETA0, np.zeros(9)])
    return registry.make("as", _context(st, sim), parameter_set=thesis_set(st.mech, masses),
                         friction="per_joint", theta0=theta0, **options)


def _deviation(prr, **options):
    """(θ̂ history, θ of the plant) of a ch5-quad run in the Python loop."""
    key = tuple(sorted(options.items()))
    if key not in _CACHE:
        st, sim = _setup(prr)
        ctrl = _make(st, sim, **options)
        sim.run(ctrl, st.reference.head(SAMPLES), progress=False, compiled=False)
        true = ctrl.theta_true(st.plant.pi, DriveFriction.make(3, viscous=st.plant.damping))
        _CACHE[key] = (ctrl.history["theta_hat"], true)
    return _CACHE[key]


def test_old_estimator_drifts_new_one_stays_in_band(prr):
    """The first 1.2 s. Old: m_link far above the plant's 0.363 kg (measured
    +371 % at 1.2 s, +460 % at the end, still rising): asserted > +100 %, a
    margin of 3.7× on a deterministic run (seeded encoders). New: each mass
    within ±20 % of the plant's at every sample (the issue's band; measured
    −11.9 % … +3.3 %: m_link keeps most of its initial −11.9 % because
    ch5-quad hardly excites it), never at the projection's 0 kg, and the
    three dampings within 10 % of 8.29 N s/m at 1.2 s (measured −3.9 …
    −2.3 %; they start at 0, not at the declared value, and rise through the
    first second)."""
    old, true = _deviation(prr, **OLD)
    new, _ = _deviation(prr)
    def pct(h):
        return 100 * (h[:, :3] - true[:3]) / true[:3]
    print(f"old: final {pct(old)[-1].round(1)} %; new: range {pct(new).min(0).round(1)} … "
          f"{pct(new).max(0).round(1)} %, dampings {new[-1, [3, 6, 9]].round(3)} N s/m")
    assert pct(old)[-1, 1] > 100
    assert np.abs(pct(new)).max() <= 20
    assert new[:, :3].min() > 0
    b = new[-1, [3, 6, 9]]
    assert np.all(np.abs(b - true[[3, 6, 9]]) <= 0.10 * true[[3, 6, 9]])


def _declared(prr):
    """The thesis's masses at their centres of mass (rotational inertia
    known) and the friction terms the mechanism declares (viscous damping
    per slider), θ̂(0) the thesis's masses and the declared damping."""
    pset = thesis_set(prr, "known") + friction_set(prr, terms="declared")
    return {"parameter_set": pset, "theta0": np.concatenate([THETA0, pset.nominal[3:]])}


def test_declared_friction_stays_in_band_projection_never_active(prr):
    """The whole of ch5-quad (1.8 s, the damped plant, default encoders)
    with θ = (masses, b per slider): every estimate within ±20 % of the
    plant's at every sample (the issue's band; measured: m_link −11.9 %,
    its start, the largest; the dampings within 1.4 %), and the projection
    never acts (its bounds are the masses' and dampings' 0, far from the
    plant's values). With all three friction terms per slider the plant's
    Coulomb and break-away forces are 0, on the bound, and the projection
    acts on them (287 of 1768 samples: ``scripts/study_convergence.py
    --only c``): what the declared terms avoid."""
    st, sim = _setup(prr)
    opts = _declared(prr)
    ctrl = registry.make("as", _context(st, sim), **opts)
    sim.run(ctrl, st.reference, progress=False, compiled=False)
    h = ctrl.history
    true = ctrl.theta_true(st.plant.pi, st.plant.friction)
    assert list(h["names"]) == ["m_platform", "m_link", "m_bracket",
                                "b_slider_1", "b_slider_2", "b_slider_3"]
    pct = 100 * (h["theta_hat"] - true) / true
    print(f"max |error| per parameter {np.abs(pct).max(0).round(2)} %, "
          f"projection active on {np.count_nonzero(h['projection_active'])} samples")
    assert np.abs(pct).max() <= 20
    assert np.count_nonzero(h["projection_active"]) == 0


def test_declared_friction_option_is_the_declared_set(prr):
    """``friction="declared"`` appends the same parameters, with the same
    θ̂(0), as building the set by hand (:func:`_declared`): b per slider
    only on the P-R-R, whose URDF declares viscous damping alone."""
    st, sim = _setup(prr)
    by_hand = registry.make("as", _context(st, sim), **_declared(prr))
    option = registry.make("as", _context(st, sim), parameter_set=thesis_set(prr, "known"),
                           theta0=THETA0, friction="declared")
    assert list(option.pset.names) == list(by_hand.pset.names)
    np.testing.assert_array_equal(option.estimator.theta, by_hand.estimator.theta)
    with pytest.raises(InputValueError, match="friction must be one of"):
        registry.make("as", _context(st, sim), friction="declard")


def test_estimator_options_bad_input(prr):
    st, sim = _setup(prr)
    with pytest.raises(InputValueError, match="filter order"):
        _make(st, sim, filter_order=3)
    with pytest.raises(InputValueError, match="adaptation must be"):
        _make(st, sim, adaptation="reference")
    with pytest.raises(InputValueError, match="scale must be > 0"):
        _make(st, sim, scale=-1.0)
