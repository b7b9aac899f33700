"""simulate_batch: many compiled runs in one call, each equal to its single run."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from prr_dyn.errors import InputValueError
from prr_dyn.simulation import loop, runner
from prr_dyn.simulation.batch import ESTIMATE_BAND, simulate_batch
from prr_dyn.simulation.metrics import time_in_band
from prr_dyn.simulation.simulator import PlantConfig, SensorConfig
from prr_dyn.thesis import experiments


@pytest.fixture(scope="module")
def line(prr):
    return experiments.setup("ch5-line", mech=prr)


def test_batch_runs_equal_single_runs(line):
    """Seeds, gains and plants differ per run; each run of the batch is the
    single compiled run of the same inputs, sample for sample (same
    function, same inputs: equal to the last bit), on two threads."""
    heavy = PlantConfig.default(line.mech, pi=experiments.payload_pi(line.mech))
    b = simulate_batch(line, "pid", seeds=[0, 7, 7], plants=[line.plant, line.plant, heavy],
                       controller_options=[{}, {"bandwidth": 150.0}, {}], signals=True, threads=2)
    assert b.runs == 3 and b.metrics["max_abs_error_x_mm"].shape == (3,)
    assert b.metrics["max_abs_error_q_mm"].shape == (3, 3)
    cases = [(0, {}, line.plant), (7, {"bandwidth": 150.0}, line.plant), (7, {}, heavy)]
    for res, (seed, opts, plant) in zip(b.results, cases, strict=True):
        st = dataclasses.replace(line, plant=plant)
        one = runner.simulate("ch5-line", "pid", setup=st, sensors=SensorConfig(seed=seed),
                              controller_options=opts)
        np.testing.assert_array_equal(res.y, one.result.y)
        for f in ("q", "dq", "q_full", "tau_cmd", "tau", "pose"):
            np.testing.assert_array_equal(getattr(res, f), getattr(one.result, f), err_msg=f)
        assert res.y.shape == one.result.y.shape
    m = b.metrics["max_abs_error_x_mm"]
    assert m[0] != m[1] != m[2]            # the runs differ
    assert b.estimates is None             # PID estimates nothing


def test_batch_reports_the_estimates(line):
    """A-S in a batch: each run's final θ̂, the plant's θ, the time from
    which θ̂ stays in the 5 % band and the projection's activity are those
    of the single run (its controller's history; same function, same
    inputs: equal to the last bit)."""
    from prr_dyn.sweep.execute import truncated
    st = truncated(line, 0.3)
    b = simulate_batch(st, "as", seeds=[0, 3], threads=2)
    est = b.estimates
    assert est["names"] == ("m_platform", "m_link", "m_bracket") and est["final"].shape == (2, 3)
    for i, seed in enumerate((0, 3)):
        one = runner.simulate("ch5-line", "as", setup=st, sensors=SensorConfig(seed=seed))
        h, ctrl = one.controller.history, one.controller
        true = ctrl.theta_true(st.plant.pi, st.plant.friction)
        np.testing.assert_array_equal(est["final"][i], h["theta_hat"][-1])
        np.testing.assert_array_equal(est["true"][i], true)
        np.testing.assert_array_equal(est["error_percent"][i], 100 * (h["theta_hat"][-1] - true) / true)
        np.testing.assert_array_equal(est["within_band_s"][i],
                                      time_in_band(h["t"], h["theta_hat"], true, ESTIMATE_BAND))
        assert est["projection_active_samples"][i] == np.count_nonzero(h["projection_active"])
    assert not np.array_equal(est["final"][0], est["final"][1])      # the noise differs


def test_time_in_band():
    """From the sample after the last one outside the band; t[0] if never
    outside; inf if outside at the end; NaN for a target 0."""
    t = np.array([0.0, 1.0, 2.0, 3.0])
    x = np.array([[1.5, 1.0, 1.0, 0.0], [1.0, 1.0, 1.0, 0.0], [1.04, 1.0, 1.0, 0.0],
                  [1.0, 1.0, 1.2, 0.0]])
    np.testing.assert_array_equal(time_in_band(t, x, np.array([1.0, 1.0, 1.0, 0.0]), 0.05),
                                  [1.0, 0.0, np.inf, np.nan])
    with pytest.raises(InputValueError, match="time_in_band"):
        time_in_band(t, x[:, :2], np.ones(3), 0.05)


@pytest.mark.parametrize("kwargs,match", [
    ({"seeds": [0, 1], "controller_options": [{}, {}, {}]}, "batch sizes do not match"),
    ({"seeds": [0, 1], "runs": 3}, "batch sizes do not match"),
    ({"q0": np.zeros(2)}, "q0 must be"),
    ({"q0": np.full(3, np.nan)}, "q0 holds NaN"),
    ({"seeds": [-1]}, "seeds must be integers"),
    ({"controller_options": [{"feedforward": "hold"}, {"feedforward": "sample"}]},
     "change the structure"),
    ({"plants": "heavy"}, "is not a PlantConfig"),
])
def test_batch_bad_input_before_any_compiled_call(line, monkeypatch, kwargs, match):
    def no_call(*a, **k):
        raise AssertionError("a compiled call was made")
    monkeypatch.setattr(loop.CompiledLoop, "iterate", no_call)
    with pytest.raises(InputValueError, match=match):
        simulate_batch(line, "ct", **kwargs)


def test_batch_non_finite_plant(line, monkeypatch):
    monkeypatch.setattr(loop.CompiledLoop, "iterate", lambda *a, **k: (_ for _ in ()).throw(AssertionError))
    bad = dataclasses.replace(line.plant, friction=dataclasses.replace(
        line.plant.friction, viscous=np.array([1.0, np.inf, 1.0])))
    with pytest.raises(InputValueError, match=r"plants\[1\].friction.viscous holds NaN or inf at index 1"):
        simulate_batch(line, "pid", plants=[line.plant, bad])
