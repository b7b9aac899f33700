"""Experiment files, the generic inverse kinematics, the spatial orientation
coordinates, the tuning protocol and the physically consistent estimates."""
from __future__ import annotations

import json
import re
import types

import numpy as np
import pinocchio as pin
import pytest

from prr_dyn.cli import main
from prr_dyn.errors import ExperimentFileError, InputValueError, UnreachablePose
from prr_dyn.model import inverse_kinematics, kinematics
from prr_dyn.simulation import experiment, experiment_file, tuning
from prr_dyn.thesis import experiments as presets
from prr_dyn.thesis import prr as prr_mod

FIVE_BAR = {"model": "five_bar", "coordinates": ["x", "z"], "units": {"length": "mm"},
            "vertices": [[0, 220], [20, 235]], "limits": {"v_max": 0.2, "a_max": 2.0},
            "dwell": 0.1}


def parse(**changes):
    doc = dict(FIVE_BAR)
    doc.update(changes)
    return experiment_file.parse({k: v for k, v in doc.items() if v is not None}, source="t.yaml")


# -- the schema ------------------------------------------------------------------

def test_file_parses_to_si():
    e = parse()
    np.testing.assert_allclose(e.vertices, [[0, 0.22], [0.02, 0.235]], rtol=0, atol=1e-15)
    assert (e.v_max, e.a_max, e.dwell, e.model) == (0.2, 2.0, 0.1, "five_bar")


@pytest.mark.parametrize("changes, field", [
    ({"limits": {"v_max": -1, "a_max": 2}}, "limits.v_max"),
    ({"limits": {"v_max": 0.2}}, "limits.a_max"),
    ({"limits": {"v_max": 0.2, "a_max": 2, "jerk": 1}}, "limits.jerk"),
    ({"vertices": [[0, 220]]}, "vertices"),
    ({"vertices": [[0, 220], [1, 2, 3]]}, "vertices[1]"),
    ({"vertices": [[0, 220], [1, "a"]]}, "vertices[1][1]"),
    ({"coordinates": ["x", "q"]}, "coordinates"),
    ({"units": {"length": "inch"}}, "units.length"),
    ({"model": "no_such_model"}, "model"),
    ({"dwell": "long"}, "dwell"),
    ({"payload": {"link": "tip_1"}}, "payload.mass"),
    ({"parameters": {"m_a": []}}, "parameters.m_a"),
    ({"speed": 3}, "speed"),
    ({"model": None}, "model"),
])
def test_bad_fields_are_named(changes, field):
    with pytest.raises(ExperimentFileError, match=re.escape(f"field '{field}'")):
        parse(**changes)


def test_angles_in_degrees_are_converted_to_radians():
    """units.angle: deg scales the angular coordinates only (90° = π/2 rad,
    −45° = −π/4 rad), lengths by their own unit; rad is the default."""
    e = parse(coordinates=["x", "rz"], units={"length": "mm", "angle": "deg"},
              vertices=[[10, 90], [20, -45]])
    np.testing.assert_allclose(e.vertices, [[0.01, np.pi / 2], [0.02, -np.pi / 4]], rtol=1e-15)
    e = parse(coordinates=["x", "rz"], units={"length": "m"}, vertices=[[0.01, 0.5], [0.02, 1.0]])
    np.testing.assert_allclose(e.vertices, [[0.01, 0.5], [0.02, 1.0]], rtol=0)


def test_wrong_coordinates_and_unknown_links_are_named_at_setup(five_bar):
    with pytest.raises(ExperimentFileError, match="field 'coordinates'"):
        experiment.setup(parse(coordinates=["x", "y"]), mech=five_bar)
    with pytest.raises(ExperimentFileError, match="field 'parameters'.*no_link"):
        experiment.setup(parse(parameters={"m": ["no_link"]}), mech=five_bar)


def test_path_outside_the_workspace_is_refused(five_bar):
    with pytest.raises(UnreachablePose):
        experiment.setup(parse(vertices=[[0, 220], [0, 2000]]), mech=five_bar)


def test_bad_yaml_and_missing_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("model: [unclosed\n")
    with pytest.raises(ExperimentFileError, match="not valid YAML"):
        experiment_file.load(p)
    with pytest.raises(InputValueError, match="does not exist"):
        experiment.resolve(str(tmp_path / "missing.yaml"))
    assert main(["run", str(p)]) == 2


def test_run_a_file_from_the_command_line(tmp_path, capsys):
    p = tmp_path / "fb.yaml"
    p.write_text(json.dumps(FIVE_BAR))                 # JSON is YAML
    assert main(["run", str(p), "--controller", "ct", "--json", "--out", str(tmp_path / "o")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["experiment"] == "fb"
    # computed torque on the matched model: well below a tenth of a degree
    assert max(out["max_abs_error_q_deg"]) < 0.1


# -- generic inverse kinematics --------------------------------------------------

def test_generic_ik_matches_the_prr_analytic_ik(prr):
    """Newton on the closure with the task fixed against (4.4) on every
    preset path's vertices: agreement to ~1e-13 m (the Newton tolerance
    times the conditioning of the stacked Jacobian, ~10)."""
    geom = prr_mod.geometry(prr)
    q = prr.neutral
    for name in presets.names():
        for pose in presets.get(name).vertices:
            q = inverse_kinematics.solve(prr, pose, q)
            np.testing.assert_allclose(q[prr.idx_a], prr_mod.inverse_kinematics(geom, pose),
                                       rtol=0, atol=1e-12)
            np.testing.assert_allclose(kinematics.task_pose(prr.state(q[prr.idx_a], q_guess=q)),
                                       pose, rtol=0, atol=1e-12)


def test_generic_ik_refuses_an_unreachable_pose(prr):
    with pytest.raises(UnreachablePose, match="does not converge"):
        inverse_kinematics.solve(prr, [2.0, 2.0, 0.8])


# -- spatial orientation -----------------------------------------------------------

def test_rotation_vector_reduces_to_the_planar_angle():
    for phi in (0.0, 1e-6, 0.3, -2.5):
        R = pin.utils.rotate("z", phi)
        np.testing.assert_allclose(pin.log3(R), [0, 0, phi], rtol=0, atol=1e-15)


def test_orientation_error_is_the_relative_angle():
    rng = np.random.default_rng(0)
    for _ in range(5):
        r = rng.normal(size=3) * 0.3
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        Rd = pin.exp3(r) @ pin.exp3(0.01 * axis)     # 0.01 rad about a body axis
        # round-off of exp/log of angles ~0.5 rad: 1e-15
        assert abs(kinematics.orientation_error(pin.log3(Rd), r) - 0.01) < 1e-14


# -- tuning -------------------------------------------------------------------------

def test_tuning_protocol_on_the_five_bar(five_bar):
    st = experiment.setup(parse(), mech=five_bar)
    res = tuning.tune("ct", st, grid=[20.0, 100.0, 1e5])
    rows = {r["bandwidth"]: r for r in res["rows"]}
    assert not rows[1e5]["ok"]                          # far beyond the 1 kHz loop
    assert res["best"]["bandwidth"] in (20.0, 100.0)
    # the five-bar's joints are revolute: the criterion is the joint error in deg
    assert res["best"]["criterion"] == "max_error_q_deg"
    assert res["best"]["max_error_q_deg"] == min(r["max_error_q_deg"] for r in res["rows"] if r["ok"])
    assert "peak_torque_Nm" in res["best"] and "peak_force_N" not in res["best"]
    with pytest.raises(InputValueError):
        tuning.tune("ct", st, grid=[-1.0])


# -- physically consistent estimates -------------------------------------------------

def test_adaptive_on_a_file_estimates_its_groups(five_bar):
    from prr_dyn.simulation.runner import simulate
    e = parse(parameters={"m_proximal": {"links": ["proximal_1", "proximal_2"], "initial": 0.1}})
    run = simulate(e, "as", setup=experiment.setup(e, mech=five_bar))
    s = run.summary
    assert list(s["theta_hat"]) == ["m_proximal"] and s["theta0"]["m_proximal"] == 0.1
    assert s["theta_hat"]["m_proximal"] >= 0


# -- the Gough-Stewart platform: spatial task coordinates ---------------------------

@pytest.fixture(scope="module")
def stewart():
    import prr_dyn
    return prr_dyn.load("stewart")


def test_stewart_rotation_vector_jacobian_against_finite_differences(stewart):
    """J_x with rotation-vector rows against central differences of the
    task pose along q_a: error ~h² |x'''| ≈ 1e-10 at h = 1e-5 m, plus
    round-off ε/h ≈ 1e-11."""
    assert kinematics.spatial_orientation(stewart)
    pose = np.array([0.02, -0.01, 0.62, 0.05, -0.03, 0.08])
    q = inverse_kinematics.solve(stewart, pose)
    s = stewart.state(q[stewart.idx_a], q_guess=q)
    np.testing.assert_allclose(kinematics.task_pose(s), pose, rtol=0, atol=1e-12)
    J = kinematics.task_jacobian(s)
    h = 1e-5
    for i in range(stewart.n):
        e = np.zeros(stewart.n)
        e[i] = h
        xp = kinematics.task_pose(stewart.state(s.q_a + e, q_guess=s.q))
        xm = kinematics.task_pose(stewart.state(s.q_a - e, q_guess=s.q))
        np.testing.assert_allclose(J[:, i], (xp - xm) / (2 * h), rtol=0, atol=1e-8)


def test_stewart_ik_round_trip_and_orientation_error(stewart):
    """IK then FK returns the pose; a pose rotated by 0.5° about an
    arbitrary axis has an orientation error of 0.5° (round-off ~1e-12 rad)."""
    r = np.radians([4.0, -3.0, 6.0])
    pose = np.concatenate([[0.03, -0.02, 0.63], r])
    q = inverse_kinematics.solve(stewart, pose)
    x = kinematics.task_pose(stewart.state(q[stewart.idx_a], q_guess=q))
    np.testing.assert_allclose(x, pose, rtol=0, atol=1e-12)
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    r2 = pin.log3(pin.exp3(axis * np.radians(0.5)) @ pin.exp3(r))
    assert abs(np.degrees(kinematics.orientation_error(r2, r)) - 0.5) < 1e-10
    # leaving the legs' ±0.2 m stroke is refused, naming the joint
    st_exp = experiment_file.load(experiment_file.shipped()["stewart-6dof"])
    assert st_exp.coordinates == stewart.task_coordinates
    q_far = inverse_kinematics.solve(stewart, [0.0, 0.0, 0.9, 0.0, 0.0, 0.0])   # legs +0.3 m
    ref = types.SimpleNamespace(q_full=q_far[None, :], t=np.zeros(1))
    with pytest.raises(UnreachablePose, match="leaves the limits of joint 'leg_1'"):
        experiment.check_joint_limits(stewart, ref, "far")
