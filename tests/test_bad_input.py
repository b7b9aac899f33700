"""Bad input: each case raises a typed error from prr_dyn.errors naming the
cause; never a silent NaN, a hang or a traceback at the command line."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import prr_dyn
from prr_dyn import errors
from prr_dyn.model import kinematics
from prr_dyn.model.mechanism import builtin_path

FIVE_BAR = builtin_path("five_bar.urdf").read_text()


def write(tmp_path, text, name="m.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_missing_file(tmp_path):
    with pytest.raises(errors.ModelFileError, match="no such model file"):
        prr_dyn.load(tmp_path / "absent.urdf")


def test_malformed_xml(tmp_path):
    with pytest.raises(errors.ModelFileError, match="malformed XML"):
        prr_dyn.load(write(tmp_path, FIVE_BAR.replace("</robot>", "")))


def test_root_is_not_robot(tmp_path):
    with pytest.raises(errors.ModelFileError, match="not <robot>"):
        prr_dyn.load(write(tmp_path, "<?xml version='1.0'?><world/>"))


def test_external_entity_is_never_resolved(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("0.5")
    text = FIVE_BAR.replace('<?xml version="1.0"?>',
                            f'<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY x SYSTEM "file://{secret}">]>')
    text = text.replace('<mass value="0.2"/>', '<mass value="&x;"/>', 1)
    with pytest.raises(errors.UnsafeXMLError, match="DOCTYPE"):
        prr_dyn.load(write(tmp_path, text))


def test_loop_names_unknown_link(tmp_path):
    text = FIVE_BAR.replace('<predecessor link="distal_2">', '<predecessor link="distal_9">')
    with pytest.raises(errors.LoopDefinitionError, match="unknown link 'distal_9'"):
        prr_dyn.load(write(tmp_path, text))


def test_loop_not_closed_at_neutral_is_assembled(tmp_path):
    """A distal link 1 cm shorter: neutral no longer closes; the load moves
    to the nearest assembled configuration and says so."""
    import pinocchio as pin
    from prr_dyn.model import closure
    text = FIVE_BAR.replace('<successor link="distal_1"><origin xyz="0.16 0 0"/>',
                            '<successor link="distal_1"><origin xyz="0.15 0 0"/>')
    assert text != FIVE_BAR
    mech = prr_dyn.load(write(tmp_path, text))
    report = mech.load_report
    assert report.moved and report.start == 0
    # assembled to the closure Newton's tolerance (1e-14 m per metre), below the 1e-12 promise
    assert report.assembly_residual <= 1e-12
    assert np.abs(closure.residual(mech, mech.data, mech.neutral)).max() <= 1e-12
    # near neutral: a 1 cm misfit on 0.16 m links moves the joints by well under 1 rad
    assert 0 < np.linalg.norm(pin.difference(mech.model, pin.neutral(mech.model), mech.neutral)) < 1.0


def test_loop_that_cannot_assemble(tmp_path):
    """A distal anchor 5 m away from links 0.16 m long: no start assembles;
    the error names the loop and its residual."""
    text = FIVE_BAR.replace('<successor link="distal_1"><origin xyz="0.16 0 0"/>',
                            '<successor link="distal_1"><origin xyz="5 0 0"/>')
    with pytest.raises(errors.AssemblyError, match=r"loop 'tip' keeps residual \d"):
        prr_dyn.load(write(tmp_path, text))


def test_loop_cannot_close(five_bar):
    """Proximal links turned outward (elbows 0.337 m apart > 2 × 0.16 m):
    the distal links cannot meet."""
    with pytest.raises(errors.ClosureError, match="loop 'tip' does not close"):
        five_bar.state([-1.2, 1.2])


def test_nan_and_inf_inputs(five_bar):
    with pytest.raises(errors.InputValueError, match="NaN"):
        five_bar.state([np.nan, 0.0])
    s = five_bar.state([0.0, 0.0])
    with pytest.raises(errors.InputValueError, match="NaN or inf"):
        prr_dyn.forward_dynamics(s, [np.inf, 0.0])


def test_wrong_shape(five_bar):
    with pytest.raises(errors.InputValueError, match=r"shape \(2,\)"):
        five_bar.state([0.0, 0.0, 0.0])
    s = five_bar.state([0.0, 0.0])
    with pytest.raises(errors.InputValueError, match="qdd_a"):
        prr_dyn.inverse_dynamics(s, np.zeros((2, 2)))
    with pytest.raises(errors.InputValueError):
        five_bar.state("not a vector")


def test_actuated_joint_does_not_exist(tmp_path):
    text = FIVE_BAR.replace('<joint name="motor_2"><hardwareInterface>', '<joint name="motor_7"><hardwareInterface>')
    with pytest.raises(errors.ActuationError, match="'motor_7' does not exist"):
        prr_dyn.load(write(tmp_path, text))


def test_no_actuated_joint(tmp_path):
    text = FIVE_BAR.split("  <transmission")[0] + "</robot>\n"
    with pytest.raises(errors.ActuationError, match="no actuated joint"):
        prr_dyn.load(write(tmp_path, text))


def test_under_determined_mechanism():
    """One motor only: the five-bar keeps one free degree of freedom."""
    with pytest.raises(errors.MobilityError, match="under-determined"):
        prr_dyn.load(builtin_path("five_bar.urdf"), actuated=["motor_1"])


def test_over_constrained_mechanism(tmp_path, five_bar):
    """A fixed (frame) cut at the tip, assembled at neutral (its successor
    origin rotated to match), also locks the relative rotation of a
    revolute cut: the loops then restrict the actuated joints."""
    import pinocchio as pin
    data = five_bar.model.createData()
    pin.framesForwardKinematics(five_bar.model, data, five_bar.neutral)
    R_pred = data.oMf[five_bar.model.getFrameId("distal_2")].rotation
    R_succ = data.oMf[five_bar.model.getFrameId("distal_1")].rotation
    rpy = pin.rpy.matrixToRpy(R_succ.T @ R_pred)
    text = FIVE_BAR.replace('<loop name="tip" type="revolute">', '<loop name="tip" type="fixed">').replace(
        '<successor link="distal_1"><origin xyz="0.16 0 0"/>',
        f'<successor link="distal_1"><origin xyz="0.16 0 0" rpy="{rpy[0]:.17g} {rpy[1]:.17g} {rpy[2]:.17g}"/>')
    with pytest.raises(errors.MobilityError, match="over-constrained"):
        prr_dyn.load(write(tmp_path, text))


def test_loop_without_closure_leaves_passive_joints_free(tmp_path):
    yaml_text = "closed_loop: []\ntype: []\nname_mot: [motor_1, motor_2]\n"
    with pytest.raises(errors.MobilityError, match="under-determined"):
        prr_dyn.load(builtin_path("five_bar.urdf"), write(tmp_path, yaml_text, "m.yaml"))


def test_fixed_joint_is_not_actuable():
    with pytest.raises(errors.ActuationError, match="fixed joint"):
        prr_dyn.load("five_bar", actuated=["motor_1", "tip_2_joint"])


def test_unknown_task_coordinate():
    with pytest.raises(errors.ModelFileError, match="task coordinates"):
        prr_dyn.load("five_bar", task_coordinates=["x", "q"])


def test_overflowing_velocity(five_bar):
    """A finite but absurd velocity overflows the Coriolis forces: typed error, no NaN."""
    with pytest.raises(errors.InputValueError, match="overflows|not finite"):
        prr_dyn.forward_dynamics(five_bar.state([0.0, 0.0], [1e300, 0.0]), [0.0, 0.0])


def test_bad_sample_count(five_bar):
    from prr_dyn.model import properties
    with pytest.raises(errors.InputValueError, match="samples"):
        properties.run(five_bar, samples=0)


def test_yaml_names_unknown_frame(tmp_path):
    yaml_text = builtin_path("five_bar.yaml").read_text().replace("tip_2, tip_1", "tip_2, tip_9")
    with pytest.raises(errors.LoopDefinitionError, match="unknown frame 'tip_9'"):
        prr_dyn.load(builtin_path("five_bar.urdf"), write(tmp_path, yaml_text, "m.yaml"))


def test_malformed_yaml(tmp_path):
    with pytest.raises(errors.ModelFileError, match="malformed YAML"):
        prr_dyn.load(builtin_path("five_bar.urdf"), write(tmp_path, "closed_loop: [[a, b]\n", "m.yaml"))


def test_non_physical_inertia(tmp_path):
    text = FIVE_BAR.replace('<mass value="0.2"/>', '<mass value="-0.2"/>', 1)
    with pytest.raises(errors.InertiaError, match="negative mass"):
        prr_dyn.load(write(tmp_path, text))
    text = FIVE_BAR.replace('ixx="1.3333333333333335e-05"', 'ixx="0.01"', 1)   # ixx > iyy + izz
    with pytest.raises(errors.InertiaError, match="triangle inequality"):
        prr_dyn.load(write(tmp_path, text))


def test_continuous_joint_on_its_lie_group(tmp_path, five_bar):
    """A passive continuous joint (nq = 2, nv = 1) is integrated on SO(2):
    the model equals the revolute five-bar (same H, closure) to round-off;
    an actuated one is refused (the actuated coordinates are angles)."""
    text = FIVE_BAR.replace('<joint name="elbow_1" type="revolute">', '<joint name="elbow_1" type="continuous">')
    mech = prr_dyn.load(write(tmp_path, text))
    assert mech.model.nq == five_bar.model.nq + 1 and mech.model.nv == five_bar.model.nv
    a, b = mech.state([0.1, -0.2], [0.3, 0.1]), five_bar.state([0.1, -0.2], [0.3, 0.1])
    # same float64 arithmetic up to cos/sin vs angle: a few ulps of H (kg m^2 ~ 1e-3)
    assert np.abs(a.H - b.H).max() <= 1e-14 and np.abs(a.C - b.C).max() <= 1e-14
    motor = FIVE_BAR.replace('<joint name="motor_1" type="revolute">', '<joint name="motor_1" type="continuous">')
    with pytest.raises(errors.ActuationError, match="motor_1"):
        prr_dyn.load(write(tmp_path, motor, "m.urdf"))


def stretched_five_bar_configuration():
    """Actuated angles at which branch 1 is fully stretched (a type-I
    singularity: the tip cannot move along branch 1), from the geometry of
    urdf/five_bar.urdf: motors at x = ∓0.05 m, links 0.12 m and 0.16 m,
    direction angle of a proximal link = neutral angle − joint value."""
    alpha = np.radians(60.0)
    tip = np.array([-0.05, 0.0]) + 0.28 * np.array([np.cos(alpha), np.sin(alpha)])
    m2 = np.array([0.05, 0.0])
    d = np.linalg.norm(tip - m2)
    gamma = np.arctan2(*(tip - m2)[::-1]) + np.arccos((0.12 ** 2 + d ** 2 - 0.16 ** 2) / (2 * 0.12 * d))
    return np.array([np.radians(120.0) - alpha, np.radians(60.0) - gamma])


def test_singular_configuration(five_bar):
    q_a = stretched_five_bar_configuration()
    s = five_bar.state(q_a)          # the passive coordinates are still determined
    assert kinematics.task_singularity(s) < 1e-6
    with pytest.raises(errors.SingularConfiguration, match="task Jacobian singular"):
        kinematics.check_task_regular(s)


def test_entity_mentioned_in_a_comment_is_harmless(tmp_path):
    text = FIVE_BAR.replace('<link name="base"/>', '<link name="base"/><!-- no <!ENTITY here, nor a DOCTYPE -->', 1)
    assert prr_dyn.load(write(tmp_path, text)).n == 2


def test_builtin_name_with_yaml_side_file():
    assert prr_dyn.load("five_bar", builtin_path("five_bar.yaml")).loops[0].kind == "point"


@pytest.mark.parametrize("args", [["check", "--seed", "-1"], ["check", "--samples", "0"],
                                  ["run", "ch4-line", "--out", "/proc/no/such/dir"]])
def test_cli_rejects_bad_options(args):
    proc = subprocess.run([sys.executable, "-m", "prr_dyn.cli", *args], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_cli_reports_one_line_without_traceback(tmp_path):
    bad = write(tmp_path, FIVE_BAR.replace("</robot>", ""))
    proc = subprocess.run([sys.executable, "-m", "prr_dyn.cli", "check", str(bad)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "ModelFileError" in proc.stderr
