"""PID and computed torque on every preset; registry and CLI."""
from __future__ import annotations

import json

import pytest

from prr_dyn import cli
from prr_dyn.control import registry
from prr_dyn.errors import InputValueError
from prr_dyn.progress import PREFIX
from prr_dyn.simulation.runner import simulate
from prr_dyn.simulation.simulator import PlantConfig, SensorConfig
from prr_dyn.thesis import experiments

PRESETS = [(n, p) for n in experiments.names()
           for p in ([False, True] if experiments.get(n).payload_variant else [False])]

#: Error bounds with the default plant and sensors (mm, max over joints and
#: time). PID: 0.6 mm — the thesis's PID columns range 0.19-0.87 mm and the
#: PID tuned by scripts/tune_baselines.py should stay at the better end of
#: that on every preset; CT: 0.05 mm — ten encoder counts' worth of margin
#: (3 × 1.5 µm counts of quantization noise and the unmodelled damping /
#: payload are all it has to reject); both well above what the runs give,
#: so they test for regressions, not for the current numbers.
PID_BOUND_MM = 0.6
CT_BOUND_MM = 0.05
#: Closure and velocity-constraint residuals along every run: every RK4 stage
#: closes the loop by Newton (to ~1e-14 m), so 1e-10 flags a drifting loop.
RESIDUAL_BOUND = 1e-10


@pytest.fixture(scope="module")
def setups(prr):
    return {k: experiments.setup(k[0], payload=k[1], mech=prr) for k in PRESETS}


@pytest.mark.parametrize("key", PRESETS, ids=[f"{n}{'-payload' if p else ''}" for n, p in PRESETS])
def test_bounds_with_default_sensors(setups, key):
    st = setups[key]
    for name, bound in (("pid", PID_BOUND_MM), ("ct", CT_BOUND_MM)):
        run = simulate(key[0], name, setup=st)
        m = run.metrics
        assert max(m["max_abs_error_q_mm"]) <= bound, (name, m["max_abs_error_q_mm"])
        assert m["max_closure_residual"] <= RESIDUAL_BOUND
        assert m["max_velocity_constraint_residual"] <= RESIDUAL_BOUND
        # the tuning protocol (scripts/tune_baselines.py, criterion (b)) admits
        # clipping at the trapezoids' acceleration steps on at most 2 % of samples
        assert m["saturated_fraction"] <= 0.02, (name, m["saturated_fraction"])


#: CT/PID ratio of the max joint errors with an exact model and exact
#: sensors. What is left of CT's error then is the 1 kHz hold of τ (the
#: discretization floor): measured 0.040-0.047 of PID's on the five presets.
#: A model error shows at once: armature 10 % low gives 0.12-0.14, 30 % low
#: 0.31-0.35, 30 % high 0.23-0.25 (``model_armature=``, same runs). 0.08
#: allows the floor to grow by 70 % and is still below a 10 % armature error.
CT_PID_RATIO = 0.08


@pytest.mark.parametrize("name", experiments.names())
def test_ct_beats_pid_by_its_model_with_exact_model(setups, name):
    """Exact model (plant = the controllers' model: no damping, no payload)
    and exact sensors: computed torque's max joint error ≤ CT_PID_RATIO × PID's."""
    st = setups[(name, False)]
    exact = PlantConfig.default(st.mech, damping=0.0)
    st_exact = experiments.Setup(st.mech, st.experiment, False, st.reference, exact, st.dt)
    err = {c: max(simulate(name, c, setup=st_exact, sensors=SensorConfig.exact())
                  .metrics["max_abs_error_q_mm"]) for c in ("pid", "ct")}
    print(f"{name}: CT/PID = {err['ct'] / err['pid']:.3g}")
    assert err["ct"] <= CT_PID_RATIO * err["pid"], err


def test_registry_errors(prr):
    with pytest.raises(InputValueError):
        registry.factory("nope")
    with pytest.raises(InputValueError):
        simulate("ch6-step", "pid", controller_options={"no_such_gain": 1.0})
    with pytest.raises(InputValueError):
        simulate("ch6-step", "ct", controller_options={"bandwidth": -5.0})


def test_cli_bad_input_exit_2(capsys):
    for argv in (["run", "ch9"], ["run", "ch4-line", "--controller", "nope"],
                 ["run", "ch4-line", "--payload"], ["run", "ch6-step", "--set", "junk"]):
        assert cli.main(argv) == 2
        # progress lines (prr_dyn.progress, off a terminal) may precede a slow error
        err = [x for x in capsys.readouterr().err.strip().splitlines() if not x.startswith(PREFIX)]
        assert len(err) == 1 and err[0].startswith("prr-dyn: error: InputValueError")


def test_cli_run_writes_outputs(tmp_path, capsys):
    out = tmp_path / "ch5"
    assert cli.main(["run", "ch5-line", "--controller", "ct", "--payload", "--out", str(out),
                     "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["real_time_factor"] > 0 and summary["wall_s"] > 0
    for f in ("signals.csv", "table.md", "metrics.json", "pose_errors.png", "joint_errors.png",
              "path.png"):
        assert (out / f).stat().st_size > 0, f
    head = (out / "signals.csv").read_text().splitlines()[0]
    assert "q1_desired_m" in head and "tau1_N" in head and "rz_rad" in head and "phi" not in head
    table = (out / "table.md").read_text()
    assert "Table 5.5" in table and "0.7862" in table     # the thesis's PID x error, ch5 payload
