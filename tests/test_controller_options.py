"""Typed controller options (control/options.py): one frozen dataclass per
built-in controller, whose fields are its option names; every path in
(``--set``, an experiment file's ``controllers:``, a sweep's ``gains``,
``registry.make``) maps onto it, and an unknown or ill-typed option is an
InputValueError naming it and listing the known fields."""
from __future__ import annotations

import dataclasses

import pytest

from prr_dyn.cli import main
from prr_dyn.control import registry
from prr_dyn.control.adaptive import AdaptiveOptions
from prr_dyn.control.computed_torque import ComputedTorqueOptions
from prr_dyn.control.pid import PIDOptions
from prr_dyn.control.synchronized import SynchronizedOptions
from prr_dyn.errors import ExperimentFileError, InputValueError, SweepSpecError
from prr_dyn.simulation import experiment_file
from prr_dyn.sweep import spec as sweep_spec

CLASSES = {"pid": PIDOptions, "ct": ComputedTorqueOptions, "sync": SynchronizedOptions,
           "as": AdaptiveOptions, "adaptive": AdaptiveOptions}


def test_each_controller_has_its_dataclass():
    for name, cls in CLASSES.items():
        assert registry.option_names(name) == cls.names()
        opts = registry.options(name, {"bandwidth": 100.0})
        assert isinstance(opts, cls) and opts.bandwidth == 100.0
        with pytest.raises(dataclasses.FrozenInstanceError):
            opts.bandwidth = 1.0                                  # type: ignore[misc]
    # the option names experiment files and docs use are fields, unchanged
    assert {"bandwidth", "kp", "ki", "kd", "velocity_cutoff_hz"} <= set(PIDOptions.names())
    assert {"lam", "gamma", "kr", "ke", "zeta", "accel_cutoff_hz", "gain_inertia"} <= \
        set(SynchronizedOptions.names())
    assert {"theta0", "lambda0", "k0", "p0", "filter", "rho", "friction", "delay", "drive_lag"} <= \
        set(AdaptiveOptions.names())


@pytest.mark.parametrize("name, options, match", [
    ("pid", {"kq": 1.0}, r"unknown option\(s\) 'kq' \(known: velocity_cutoff_hz, bandwidth, kp, ki, kd\)"),
    ("pid", {"bandwidth": "fast"}, "pid option bandwidth must be a number"),
    ("ct", {"feedforward": "x"}, "ct option feedforward must be one of 'hold', 'sample'"),
    ("sync", {"kr": [1.0, "a"]}, "sync option kr must be a number or a list of numbers"),
    ("as", {"adapt": 1}, "as option adapt must be true or false"),
    ("adaptive", {"friction": "viscous"}, "adaptive option friction must be one of"),
    ("as", {"delay": 0.5}, "as option delay must be an integer"),
])
def test_unknown_or_ill_typed_options_are_named(name, options, match):
    with pytest.raises(InputValueError, match=match):
        registry.options(name, options)


def test_cli_refuses_a_bad_set_before_any_work(capsys):
    assert main(["run", "ch5-line", "--controller", "ct", "--set", "kd_gain=3"]) == 2
    err = capsys.readouterr().err
    assert "unknown option(s) 'kd_gain'" in err and "known:" in err


def test_experiment_file_and_sweep_spec_name_the_bad_option():
    doc = {"model": "five_bar", "coordinates": ["x", "z"], "vertices": [[0, 0.22], [0.01, 0.22]],
           "limits": {"v_max": 0.2, "a_max": 2.0}, "controllers": {"sync": {"zeta": "one"}}}
    with pytest.raises(ExperimentFileError, match=r"field 'controllers.sync': sync option zeta must be a number"):
        experiment_file.parse(doc, source="bad.yaml")
    spec = {"experiment": "ch5-line", "controllers": ["pid"], "plants": ["ideal"], "seeds": 1,
            "gains": {"pid": {"kq": [1.0]}}}
    with pytest.raises(SweepSpecError, match=r"gains.pid.kq.*unknown option of pid \(known: "):
        sweep_spec.parse(spec)
