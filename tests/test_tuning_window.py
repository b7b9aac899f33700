"""The tuning protocol's ripple window follows the path's final rest, and
`prr-dyn tune` prints the experiment-file lines of what it chose."""
from __future__ import annotations

import types

import numpy as np
import pytest
import yaml

from prr_dyn.errors import InputValueError
from prr_dyn.simulation import experiment, experiment_file, tuning

# A short five-bar path (revolute drives): two vertices, then a dwell.
FIVE_BAR = {"model": "five_bar", "coordinates": ["x", "z"], "units": {"length": "mm"},
            "vertices": [[0, 220], [20, 235]], "limits": {"v_max": 0.2, "a_max": 2.0}}


def _setup(dwell: float, duration: float | None = None):
    doc = dict(FIVE_BAR, dwell=dwell, **({} if duration is None else {"duration": duration}))
    return experiment.setup(experiment_file.parse(doc, source="short.yaml"))


def test_final_rest_counts_the_samples_after_the_last_motion():
    # 10 samples; the desired velocity is nonzero up to index 5 and the
    # acceleration up to index 6: the rest is samples 7, 8, 9.
    dq = np.zeros((10, 2))
    ddq = np.zeros((10, 2))
    dq[2:6, 0] = 0.1
    ddq[6, 1] = -1.0
    ref = types.SimpleNamespace(t=np.arange(10) * 1e-3, dq=dq, ddq=ddq)
    assert tuning.final_rest(ref) == 3
    ref.ddq[:] = 0.0
    assert tuning.final_rest(ref) == 4
    ref.dq[:] = 0.0                                  # never moves: all of it is rest
    assert tuning.final_rest(ref) == 10


def test_window_is_the_whole_final_rest_when_shorter_than_the_default():
    st = _setup(dwell=0.1)
    rest = tuning.final_rest(st.reference)
    # the dwell is 0.1 s at 1 kHz: 100 samples (± 1 for where the trapezoid's
    # last sample lands), fewer than the 0.25 s default window
    assert abs(rest - round(0.1 / st.dt)) <= 1
    assert tuning.ripple_window(st) == rest - 1
    assert tuning.ripple_window(st) < round(tuning.RIPPLE_WINDOW_S / st.dt)


def test_window_keeps_the_default_on_a_long_rest():
    st = _setup(dwell=0.4)
    assert tuning.ripple_window(st) == round(tuning.RIPPLE_WINDOW_S / st.dt)


def test_a_path_without_a_final_rest_is_refused_naming_the_dwell():
    st = _setup(dwell=0.0)
    with pytest.raises(InputValueError, match=r"dwell .* at least 0\.05\d s"):
        tuning.ripple_window(st)
    with pytest.raises(InputValueError, match="rest"):
        tuning.tune("pid", st, grid=[100.0])


def test_yaml_lines_paste_into_an_experiment_file():
    results = [{"controller": "pid", "best": {"bandwidth": 136.74}},
               {"controller": "ct", "best": {"bandwidth": 158.5}},
               {"controller": "sync", "best": None}]
    text = tuning.yaml_lines(results)
    exp = experiment_file.parse(dict(FIVE_BAR, dwell=0.3, **yaml.safe_load(text)), source="pasted.yaml")
    assert exp.controllers == {"pid": {"bandwidth": 136.7}, "ct": {"bandwidth": 158.5}}
    assert "sync" in text and "no feasible" in text

