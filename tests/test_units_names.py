"""Units and names that follow the model: N/mm for prismatic drives, N·m/deg
for revolute ones, task coordinates named by the model's ``<task>``, a
payload flag that tells the truth and a missing-``<task>`` message that says
what to add."""
from __future__ import annotations

import json
import re
from types import SimpleNamespace

import numpy as np
import pytest

import prr_dyn
from prr_dyn.errors import ExperimentFileError
from prr_dyn.model.mechanism import builtin_path
from prr_dyn.simulation import experiment, experiment_file, metrics
from prr_dyn.simulation.runner import simulate

#: A short five-bar path (two vertices, 0.1 s dwell), the tip's x z in mm.
FIVE_BAR = {"model": "five_bar", "coordinates": ["x", "z"], "units": {"length": "mm"},
            "vertices": [[0, 220], [20, 235]], "limits": {"v_max": 0.2, "a_max": 2.0},
            "dwell": 0.1}
PAYLOAD = {"link": "tip_1", "point": [0, 0, 0], "mass": 0.1}

# The metrics below are SI values times 1e3 or 180/π: one rounding of a
# binary float each, relative error ~1e-16; 1e-12 leaves room and still
# tells a wrong factor (1e3 vs 180/π, or N·m read as N) by many orders.
REL = 1e-12


def fake_run(mech, *, task_error=None, joint_error=None, tau_peak=None, samples=6):
    """A result/reference pair with known errors: the pose and joint errors
    (SI, one value per coordinate/joint at sample 2) and |τ| peaks (SI) at
    sample 3; every other sample exact and τ = 0."""
    m, n = len(mech.task_coordinates), mech.n
    ref = SimpleNamespace(x=np.zeros((samples, m)), q=np.zeros((samples, n)))
    pose, q, tau = np.zeros((samples, m)), np.zeros((samples, n)), np.zeros((samples, n))
    pose[2] = -np.asarray(task_error if task_error is not None else np.zeros(m), float)
    q[2] = -np.asarray(joint_error if joint_error is not None else np.zeros(n), float)
    tau[3] = -np.asarray(tau_peak if tau_peak is not None else np.zeros(n), float)
    res = SimpleNamespace(pose=pose, q=q, tau=tau, tau_cmd=tau.copy(),
                          closure_residual=np.zeros(samples), velocity_residual=np.zeros(samples))
    return res, ref


def test_prismatic_drives_report_N_and_mm(prr):
    """The P-R-R's sliders: joint errors in mm, forces in N, no torque."""
    res, ref = fake_run(prr, task_error=[1e-3, 2e-3, np.deg2rad(0.5)],
                        joint_error=[2e-4, 0, 0], tau_peak=[10.0, 150.0, 20.0])
    m = metrics.compute(prr, res, ref, force_limit=np.full(3, 4000.0))
    assert m["max_abs_error_q1_mm"] == pytest.approx(0.2, rel=REL)
    assert m["max_abs_error_q_mm"] == pytest.approx([0.2, 0, 0], rel=REL)
    assert m["max_joint_error_mm"] == pytest.approx(0.2, rel=REL)
    assert m["peak_force_N"] == pytest.approx(150.0, rel=REL)
    assert m["peak_force_q2_N"] == pytest.approx(150.0, rel=REL)
    assert not [k for k in m if "torque" in k or "Nm" in k or k.endswith("_deg") and "_q" in k]
    # the task's names and units: x, y in mm, the platform angle rz in deg
    assert m["max_abs_error_x_mm"] == pytest.approx(1.0, rel=REL)
    assert m["max_abs_error_y_mm"] == pytest.approx(2.0, rel=REL)
    assert m["max_abs_error_rz_deg"] == pytest.approx(0.5, rel=REL)
    assert not [k for k in m if "phi" in k]


def test_revolute_drives_report_Nm_and_deg(five_bar):
    """The five-bar's revolute drives: joint errors in deg, torques in N·m."""
    res, ref = fake_run(five_bar, task_error=[1e-3, 0], joint_error=[0, np.deg2rad(1.5)],
                        tau_peak=[0.25, 2.0])
    m = metrics.compute(five_bar, res, ref, force_limit=np.full(2, 20.0))
    assert m["max_abs_error_q2_deg"] == pytest.approx(1.5, rel=REL)
    assert m["max_joint_error_deg"] == pytest.approx(1.5, rel=REL)
    assert m["peak_torque_Nm"] == pytest.approx(2.0, rel=REL)
    assert m["peak_torque_q1_Nm"] == pytest.approx(0.25, rel=REL)
    assert not [k for k in m if "force" in k or k.endswith("_mm") and "_q" in k]
    assert m["max_abs_error_x_mm"] == pytest.approx(1.0, rel=REL)
    assert "max_abs_error_z_mm" in m


def test_a_mixed_mechanism_reports_each_drive_in_its_unit():
    """The P-R-R actuated at two sliders and one elbow: two forces (N), one
    torque (N·m); the aggregates and the lists stay within one unit."""
    mech = prr_dyn.load("prr", actuated=["slider_1", "slider_2", "elbow_3"])
    res, ref = fake_run(mech, joint_error=[1e-4, 3e-4, np.deg2rad(2.0)],
                        tau_peak=[40.0, 60.0, 500.0])
    m = metrics.compute(mech, res, ref)
    assert m["peak_force_N"] == pytest.approx(60.0, rel=REL)        # not the 500 N·m torque
    assert m["peak_torque_Nm"] == pytest.approx(500.0, rel=REL)
    assert m["peak_torque_q3_Nm"] == pytest.approx(500.0, rel=REL) and "peak_force_q3_N" not in m
    assert m["max_abs_error_q_mm"] == pytest.approx([0.1, 0.3], rel=REL)
    assert m["max_abs_error_q_deg"] == pytest.approx([2.0], rel=REL)
    assert m["max_joint_error_mm"] == pytest.approx(0.3, rel=REL)
    assert m["max_abs_error_q3_deg"] == pytest.approx(2.0, rel=REL)


def test_task_metric_names_follow_the_urdf_task_element(tmp_path):
    """The five-bar with ``<task coordinates="x ry">``: its one angle is
    named ry (as the model names it), not a generic angle name."""
    text = builtin_path("five_bar.urdf").read_text()
    assert 'coordinates="x z"' in text
    urdf = tmp_path / "five_bar_ry.urdf"
    urdf.write_text(text.replace('coordinates="x z"', 'coordinates="x ry"'))
    mech = prr_dyn.load(str(urdf))
    res, ref = fake_run(mech, task_error=[0, np.deg2rad(3.0)])
    m = metrics.compute(mech, res, ref)
    assert m["max_abs_error_ry_deg"] == pytest.approx(3.0, rel=REL)
    assert {k for k in m if k.startswith("max_abs_error_") and not k.startswith("max_abs_error_q")} \
        == {"max_abs_error_x_mm", "max_abs_error_ry_deg"}


def test_the_thesis_tables_use_the_model_names_and_print_phi(prr):
    """The thesis layer keys its printed tables by the metrics' names (rz)
    and shows the thesis's φ in its report rows only."""
    from prr_dyn.thesis import experiments as presets
    from prr_dyn.thesis import reproduce
    res, ref = fake_run(prr)
    names = set(metrics.compute(prr, res, ref))
    for label, cols in presets.THESIS_TABLES.values():
        for col in cols.values():
            assert set(col) <= names, label
    assert {k for k, _ in reproduce.ROWS} <= names
    assert dict(reproduce.ROWS)["max_abs_error_rz_deg"] == "max abs φ error (deg)"


def test_payload_flag_is_true_for_an_experiment_file_payload(five_bar, tmp_path):
    """The experiment file's payload is always in the plant: the setup, the
    run's summary (metrics.json) and the sweep's row say so; without one
    they say false."""
    import pyarrow.parquet as pq

    from prr_dyn.sweep import run_sweep
    from prr_dyn.sweep import spec as specs
    with_payload = experiment_file.parse(dict(FIVE_BAR, payload=PAYLOAD), source="p.yaml")
    without = experiment_file.parse(FIVE_BAR, source="n.yaml")
    st, st0 = experiment.setup(with_payload, mech=five_bar), experiment.setup(without, mech=five_bar)
    assert st.payload is True and st0.payload is False
    # the flag and the plant agree: the plant carries the payload's 0.1 kg more
    # (sums of a few link masses of order 0.1-1 kg: round-off ~1e-16 relative)
    assert np.sum(st.plant.pi[0::10]) == pytest.approx(np.sum(st0.plant.pi[0::10]) + 0.1, rel=1e-12)
    assert json.loads(json.dumps(simulate(with_payload, "ct", setup=st).summary))["payload"] is True
    assert simulate(without, "ct", setup=st0).summary["payload"] is False
    (tmp_path / "p.yaml").write_text(json.dumps(dict(FIVE_BAR, payload=PAYLOAD)))
    doc = {"experiment": "p.yaml", "controllers": ["ct"], "seeds": 1, "plant": "ideal",
           "duration": 0.05}
    res = run_sweep(specs.parse(doc, base=tmp_path), tmp_path / "sweep", scheduler="synchronous",
                    progress=False, figures=False)
    (row,) = pq.read_table(res["parquet"]).to_pylist()
    assert row["payload"] is True
    assert row["max_joint_error_deg"] > 0 and row["peak_torque_Nm"] > 0 and "peak_force_N" not in row
    # without `metrics` the sweep summarises the joint error of the drives it has (deg here)
    assert [i["metric"] for i in res["intervals"]] == ["max_joint_error_deg"]


def test_missing_task_element_says_what_to_add(tmp_path):
    """A URDF without ``<task>`` and an experiment asking for x z: the
    message names the element to add, the coordinates asked for and a frame
    of the model."""
    text = builtin_path("five_bar.urdf").read_text()
    urdf = tmp_path / "no_task.urdf"
    urdf.write_text(re.sub(r"<task [^>]*/>", "", text))
    mech = prr_dyn.load(str(urdf))
    exp = experiment_file.parse(dict(FIVE_BAR, model=str(urdf)), source="e.yaml")
    with pytest.raises(ExperimentFileError) as info:
        experiment.setup(exp, mech=mech)
    msg = str(info.value)
    found = re.search(r'add <task frame="([^"]+)" coordinates="x z"/> to the URDF', msg)
    assert found, msg
    assert mech.model.existFrame(found.group(1))
    assert "field 'coordinates'" in msg


def test_mismatched_task_element_names_its_coordinates(five_bar):
    """With a ``<task>`` that names other coordinates the message says which."""
    exp = experiment_file.parse(dict(FIVE_BAR, coordinates=["x", "y"]), source="e.yaml")
    with pytest.raises(ExperimentFileError, match=r"its <task> names x z") as info:
        experiment.setup(exp, mech=five_bar)
    assert "add <task" not in str(info.value)


def test_gain_names_carry_the_drives_units():
    from prr_dyn.control.base import gain_units
    assert gain_units(prr_dyn.load("prr")) == ("N", "m")            # three sliders
    assert gain_units(prr_dyn.load("five_bar")) == ("Nm", "rad")    # two revolute drives
    mixed = SimpleNamespace(revolute_v=np.array([False, True, False, True]), idx_a=np.array([0, 1]))
    assert gain_units(mixed) == ("N_or_Nm", "m_or_rad")
