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
    """A distal anchor 5 m away from links 0.16 m long: the loop cannot
    close (its side on distal_1 is longer than the other four together);
    the error names the loop, the link and the lengths."""
    text = FIVE_BAR.replace('<successor link="distal_1"><origin xyz="0.16 0 0"/>',
                            '<successor link="distal_1"><origin xyz="5 0 0"/>')
    with pytest.raises(errors.AssemblyError, match=r"loop 'tip' cannot close in any configuration: .*"
                                                   r"side on link 'distal_1' \(5 m\).*\(0\.5 m\)"):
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
    with pytest.raises(errors.ModelFileError, match="side file\\): not valid YAML"):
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


# -- load-time validation that names the element --------------------------------
PRR = builtin_path("prr.urdf").read_text()


def segment(text, start, end="</joint>"):
    """(before, segment, after) of ``text`` around the element that opens with ``start``."""
    i = text.index(start)
    j = text.index(end, i)
    return text[:i], text[i:j], text[j:]


def edit_joint(name, old, new):
    before, seg, after = segment(FIVE_BAR, f'<joint name="{name}"')
    assert old in seg
    return before + seg.replace(old, new, 1) + after


def massless(text, link):
    """``link`` with mass 0 kg and zero rotational inertia."""
    import re
    before, seg, after = segment(text, f'<link name="{link}">', "</link>")
    seg = re.sub(r'<mass value="[^"]*"/>', '<mass value="0"/>', seg)
    return before + re.sub(r'i(xx|yy|zz)="[^"]*"', r'i\1="0"', seg) + after


@pytest.mark.parametrize("base", ["prr", "five_bar"])
def test_every_mass_zero_is_refused_at_load(tmp_path, base):
    """Every mass 0 kg (rotational inertias kept: on the P-R-R they keep H
    positive definite, and `prr-dyn check` printed a NaN residual)."""
    import re
    text = re.sub(r'<mass value="[^"]*"/>', '<mass value="0"/>', builtin_path(f"{base}.urdf").read_text())
    with pytest.raises(errors.MasslessMotionError, match=r"every link has mass 0 kg.*'platform'|"
                                                         r"every link has mass 0 kg.*'distal_1'"):
        prr_dyn.load(write(tmp_path, text))


def test_cli_check_of_a_massless_mechanism_prints_no_nan(tmp_path):
    import re
    bad = write(tmp_path, re.sub(r'<mass value="[^"]*"/>', '<mass value="0"/>', PRR))
    proc = subprocess.run([sys.executable, "-m", "prr_dyn.cli", "check", str(bad), "--samples", "2"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "nan" not in proc.stdout.lower()
    assert "MasslessMotionError" in proc.stderr and "Traceback" not in proc.stderr


SERIAL_XY = """<?xml version="1.0"?>
<robot name="xy">
  <link name="base"/>
  <joint name="x" type="prismatic"><parent link="base"/><child link="carriage"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="carriage"><inertial><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="y" type="prismatic"><parent link="carriage"/><child link="slide"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="slide"><inertial><mass value="MASS"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
</robot>
"""


def test_motion_that_moves_no_mass_is_refused_naming_joint_and_links(tmp_path):
    """Joint y moves only the massless link 'slide': H is singular, the
    error names the direction and the link (not a sample's Cholesky failure)."""
    path = write(tmp_path, SERIAL_XY.replace("MASS", "0"))
    with pytest.raises(errors.MasslessMotionError, match=r"\{'y': 1\.0\} moves only links \['slide'\]"):
        prr_dyn.load(path, actuated=["x", "y"])


def test_cartesian_robot_checks_without_nan(tmp_path):
    """H constant along every motion: the central differences are exact, the
    observed order is not measurable (None, not NaN) and the check passes."""
    from prr_dyn.model import properties
    mech = prr_dyn.load(write(tmp_path, SERIAL_XY.replace("MASS", "2")), actuated=["x", "y"])
    report = properties.run(mech, samples=2)
    assert report.values["skew_fd_order"] is None and report.passed
    assert all(np.isfinite(v) for k, v in report.values.items() if not k.startswith("skew_fd_order"))


def test_massless_subtree_keeps_h_positive_definite(tmp_path, five_bar):
    """distal_1 massless: the tree mass matrix is singular (Pinocchio's
    constraint dynamics returns NaN) but H is not; the mechanism loads and
    the forward-dynamics reference falls back to the dense KKT solve."""
    from prr_dyn.model import properties
    mech = prr_dyn.load(write(tmp_path, massless(FIVE_BAR, "distal_1")))
    s = mech.state([0.1, 0.0])
    assert np.linalg.eigvalsh(s.M)[0] <= 1e-15 * np.linalg.eigvalsh(s.M)[-1]
    tau = np.array([0.1, -0.2])
    assert not np.all(np.isfinite(properties._pinocchio_constraint_dynamics(s, tau)))
    report = properties.run(mech, samples=3)
    # threshold of the check itself: two factorizations of a ≲1e4-conditioned system
    assert report.values["max_forward_dynamics_residual"] <= 1e-9 and report.passed


@pytest.mark.parametrize("name", ["prr", "five_bar"])
def test_kkt_reference_agrees_with_pinocchio(name):
    from prr_dyn.model import properties
    mech = prr_dyn.load(name)
    s = mech.state(mech.neutral[mech.idx_a] + 0.01, np.full(mech.n, 0.05))
    tau = s.H @ np.linspace(-1.0, 1.0, mech.n)
    a_pin = properties._pinocchio_constraint_dynamics(s, tau)
    a_kkt = properties.kkt_dynamics(s, tau)
    # two O(nv³) solves of a system with condition ≲ 1e4, proximal mu = 1e-12: ~1e-12
    assert np.linalg.norm(a_kkt - a_pin) <= 1e-9 * np.linalg.norm(a_pin)


def test_nan_in_a_property_becomes_a_typed_error(monkeypatch, five_bar):
    from prr_dyn.model import properties
    real = properties.check_state
    monkeypatch.setattr(properties, "check_state", lambda s, rng: {**real(s, rng), "Tdot": float("nan")})
    with pytest.raises(errors.NonFiniteResultError, match="max_Tdot_residual"):
        properties.run(five_bar, samples=1)


@pytest.mark.parametrize("xyz", ["0 0 0", "0 1e-300 0", "0 1e300 1e300"])
def test_zero_joint_axis_names_the_joint(tmp_path, xyz):
    text = edit_joint("elbow_1", '<axis xyz="0 1 0"/>', f'<axis xyz="{xyz}"/>')
    with pytest.raises(errors.JointDefinitionError, match=r"joint 'elbow_1' has axis .* not a direction"):
        prr_dyn.load(write(tmp_path, text))
    text = edit_joint("elbow_1", '<axis xyz="0 1 0"/>', "<axis/>")
    with pytest.raises(errors.JointDefinitionError, match=r"joint 'elbow_1' has an <axis> without xyz"):
        prr_dyn.load(write(tmp_path, text))


@pytest.mark.parametrize("old, new, match", [
    ('<link name="tip_2"/>', '<link name="tip_1"/>', r"link name 'tip_1' is used by 2 <link>"),
    ('<joint name="elbow_2"', '<joint name="elbow_1"', r"joint name 'elbow_1' is used by 2 <joint>"),
    ('<parent link="proximal_2"/>', '<parent link="proximal_9"/>',
     r"joint 'elbow_2' names unknown parent link 'proximal_9'"),
    ('<child link="proximal_2"/>', '<child link="proximal_9"/>',
     r"joint 'motor_2' names unknown child link 'proximal_9'"),
    ('<child link="tip_2"/>', '<child link="tip_1"/>',
     r"link 'tip_1' is the child of two joints, 'tip_1_joint' and 'tip_2_joint'"),
    ('<parent link="proximal_1"/>', '<parent link="distal_1"/>',
     r"joint 'elbow_1' has link 'distal_1' as both parent and child"),
    ('<link name="tip_2"/>', '<link name="tip_2"/><link name="orphan"/>',
     r"links \['base', 'orphan'\] are without a parent joint"),
    ('<joint name="elbow_2" type="revolute">', '<joint type="revolute">',
     r"<joint> number 5 in document order \(parent link 'proximal_2', child link 'distal_2'\) has no name"),
])
def test_tree_errors_name_the_element(tmp_path, old, new, match):
    """Today's urdfdom message is only "not a valid URDF model"."""
    assert old in FIVE_BAR
    with pytest.raises(errors.TreeError, match=match):
        prr_dyn.load(write(tmp_path, FIVE_BAR.replace(old, new, 1)))


LIMIT = '<limit lower="-3.0" upper="3.0" effort="20" velocity="20"/>'


@pytest.mark.parametrize("old, new, error, match", [
    (LIMIT, '<limit lower="-3.0" upper="3.0" effort="20" velocity="-1"/>', errors.JointDefinitionError,
     r"joint 'elbow_1' has negative velocity limit -1"),
    (LIMIT, '<limit lower="3.0" upper="-3.0" effort="20" velocity="20"/>', errors.JointDefinitionError,
     r"joint 'elbow_1' has lower limit 3 > upper limit -3"),
    (LIMIT, "", errors.JointDefinitionError, r"joint 'elbow_1' \(revolute\) needs <limit effort"),
    (LIMIT, LIMIT + '<dynamics damping="-0.1"/>', errors.JointDefinitionError,
     r"joint 'elbow_1' has negative damping"),
    ('type="revolute"', 'type="screw"', errors.JointDefinitionError, r"joint 'elbow_1' has type 'screw'"),
    ('<origin xyz="0.12 0 0"', '<origin xyz="0.12 nan 0"', errors.ModelFileError,
     r"joint 'elbow_1' <origin> xyz='0.12 nan 0' is not 3 finite numbers"),
    (LIMIT, '<limit lower="-inf" upper="3.0" effort="20" velocity="20"/>', errors.ModelFileError,
     r"joint 'elbow_1' <limit> lower='-inf' is not 1 finite number"),
])
def test_joint_errors_name_the_joint(tmp_path, old, new, error, match):
    with pytest.raises(error, match=match):
        prr_dyn.load(write(tmp_path, edit_joint("elbow_1", old, new)))


def test_limit_without_bounds_is_not_rejected_by_validation(tmp_path):
    """Pinocchio accepts a <limit> without lower/upper; so does the
    validation: the joint loads unbounded (±inf) with its effort limit, where
    the same element with lower > upper is refused."""
    import prr_dyn
    text = edit_joint("elbow_1", LIMIT, '<limit effort="20" velocity="20"/>')
    path = tmp_path / "m.urdf"
    path.write_text(text)
    mech = prr_dyn.load(path)
    j = mech.model.getJointId("elbow_1")
    iq, iv = mech.model.idx_qs[j], mech.model.idx_vs[j]
    assert (mech.model.lowerPositionLimit[iq], mech.model.upperPositionLimit[iq]) == (-np.inf, np.inf)
    assert mech.model.effortLimit[iv] == 20.0
    bad = tmp_path / "bad.urdf"
    bad.write_text(edit_joint("elbow_1", LIMIT, '<limit lower="1" upper="0" effort="20" velocity="20"/>'))
    with pytest.raises(errors.JointDefinitionError, match="lower limit 1 > upper limit 0"):
        prr_dyn.load(bad)


def test_joint_named_like_a_link_resolves_to_the_link(tmp_path, five_bar):
    """URDF names links and joints separately; a loop anchor names the link."""
    text = FIVE_BAR.replace('<joint name="elbow_2"', '<joint name="distal_2"')
    mech = prr_dyn.load(write(tmp_path, text))
    q_a = [0.05, -0.05]
    assert np.allclose(mech.state(q_a).q, five_bar.state(q_a).q, atol=1e-12)


@pytest.mark.parametrize("old, new", [('<mass value="0.15"/>', '<mass value="1e300"/>'),
                                      ('<origin xyz="0.08 0 0"/>', '<origin xyz="1e300 0 0"/>'),
                                      ('<origin xyz="0.08 0 0"/>', '<origin xyz="0.08 1e300 0"/>')])
def test_inertia_out_of_float_range_names_the_link(tmp_path, old, new):
    """Finite but absurd: the property checks' squared norms would overflow to NaN."""
    before, seg, after = segment(FIVE_BAR, '<link name="distal_1">', "</link>")
    with pytest.raises(errors.InertiaError, match=r"links \['distal_1', 'tip_1'\] have spatial inertia "
                                                  r"entries up to (1e\+300|inf) .* above 1e\+150"):
        prr_dyn.load(write(tmp_path, before + seg.replace(old, new, 1) + after))


def test_drive_out_of_float_range_names_the_transmission(tmp_path):
    """N = 1e300: N² J_m overflowed (an untyped OverflowError) when reflected."""
    text = PRR.replace("<mechanicalReduction>1047.1975511965977</mechanicalReduction>",
                       "<mechanicalReduction>1e300</mechanicalReduction>", 1)
    with pytest.raises(errors.ModelFileError, match=r"transmission 'slider_1_transmission' reflects inf"):
        prr_dyn.load(write(tmp_path, text))


def test_singular_passive_coordinates_name_the_joints(tmp_path):
    """motor_2 passive and motor_1 turned about x (default axis): the loops
    fix the passive joints elsewhere, but not at the assembled reference
    configuration, where the mobility is ranked: refused at load, naming
    the actuated joint the loops restrict."""
    text = edit_joint("motor_1", '<axis xyz="0 1 0"/>', "")
    text = text.split('  <transmission name="motor_2_transmission">')[0] + "</robot>\n"
    with pytest.raises(errors.MobilityError, match=r"restrict the actuated joints \['motor_1'\]"):
        prr_dyn.load(write(tmp_path, text))
