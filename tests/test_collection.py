"""The example-parallel-robots collection (tests/data/example_parallel_robots,
BSD-3, see its README) as test data: every model loads with a fixed base,
assembles, and passes the property suite on a few samples; the loader
features it needs (joint frames, unbounded limits, YAML joint types, q0,
idle motions, redundant rows) are checked on it and on the five-bar."""
from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml

import prr_dyn
from prr_dyn import errors
from prr_dyn.model import closure, properties, reach
from prr_dyn.model.assembly import ASSEMBLY_RESIDUAL
from prr_dyn.model.mechanism import builtin_path

ROOT = Path(__file__).parent / "data" / "example_parallel_robots"
INDEX = yaml.safe_load((ROOT / "index.yaml").read_text())

#: Property samples per model: the suite's share of the collection is
#: ~45 s on the 2-core machine; scripts/check_collection.py runs 20.
SAMPLES = 2


@cache
def load(name: str, yaml_key: str = "yaml"):
    """The model on the Pinocchio back end: the compiled back end is tested on
    the built-ins (tests/test_backends.py), and compiling the query library
    of every collection model would cost the suite minutes (36 s alone for
    true_talos_2_legs' 46 joints). Loaded once per model and side file (the
    tests only read it)."""
    entry = INDEX[name]
    mech = prr_dyn.load(ROOT / entry["urdf"], ROOT / entry[yaml_key])
    mech.backend = "pinocchio"
    return mech


@pytest.mark.parametrize("name", sorted(INDEX))
def test_model_loads_assembles_and_passes_checks(name):
    mech = load(name)
    report = mech.load_report
    assert report.moved                              # no model of the collection closes at neutral
    assert report.assembly_residual <= ASSEMBLY_RESIDUAL
    assert np.abs(closure.residual(mech, mech.data, mech.neutral)).max() <= ASSEMBLY_RESIDUAL
    assert report.mobility - len(report.idle_motions) == mech.n      # what is left is driven
    check = properties.run(mech, samples=SAMPLES)
    failed = {k: check.values[k] for k, ok in check.verdicts().items() if not ok}
    assert check.passed, failed


def test_published_kangaroo_like_cannot_close():
    """The published robot.yaml welds (6d) the 4-bar's coupler part_5 to
    part_1: the origin of its revolute 'sherical_4bar' then sits 0.1208 m
    from the origin of 'upper_knee', while part_2 and part_4 reach at most
    0.05 + 0.05 m. The typed error says so before any start is tried."""
    with pytest.raises(errors.AssemblyError,
                       match=r"loop 'closedloop7_B__closedloop7_A' cannot close in any configuration"
                             r".*side on link 'part_1\+part_5 \(welded\)' \(0\.1208 m\) is longer "
                             r"than its other 2 sides together \(0\.1 m\), on links \['part_2', 'part_4'\]"):
        prr_dyn.load(ROOT / INDEX["kangaroo_like"]["urdf"], ROOT / INDEX["kangaroo_like"]["verbatim_yaml"])


def test_polygon_sides_are_configuration_invariant():
    """Each side of a loop's polygon is a distance between two points of one
    link, so it is the same at neutral (not closed) and at the assembled
    reference, to the round-off of forward kinematics (~1e-16 m per metre
    of lever, 1e-13 allows a few hundred ulps over the ~1 m trees); and an
    assembled loop's polygon closes (gap <= 0)."""
    mech = load("kangaroo_like")
    model = mech.model
    polygons = []
    for q in (pin.neutral(model), mech.neutral):
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        polygons.append([reach.polygon(mech, data, lf) for lf in mech.loop_frames])
    judged = [(a, b) for a, b in zip(*polygons, strict=True) if a is not None]
    assert len(judged) >= 6          # the rods' and the 4-bar's loops (pistons are prismatic)
    for a, b in judged:
        assert np.abs(np.subtract(a.lengths, b.lengths)).max() <= 1e-13, a.loop
        assert b.gap <= 0, b.loop


def test_weld_that_no_start_aligns_names_the_loop(tmp_path):
    """The five-bar's tip as a weld whose successor frame is turned 0.5 rad
    about x: the points can meet (the polygon closes), but every joint turns
    about y, so the frames never align and no start assembles. A rotation
    of at least 0.5 rad (the distance from Rx(0.5) to the rotations about
    y) has a rotation-vector component of at least 0.5/sqrt(3) rad."""
    text = FIVE_BAR.replace('<loop name="tip" type="revolute">', '<loop name="tip" type="fixed">')
    text = text.replace('<successor link="distal_1"><origin xyz="0.16 0 0"/>',
                        '<successor link="distal_1"><origin xyz="0.16 0 0" rpy="0.5 0 0"/>')
    assert text.count("rpy=\"0.5 0 0\"") == 1 and 'type="fixed">' in text
    (tmp_path / "m.urdf").write_text(text)
    with pytest.raises(errors.AssemblyError, match=r"no start assembles.*loop 'tip' keeps residual") as info:
        prr_dyn.load(tmp_path / "m.urdf")
    residual = float(str(info.value).split("keeps residual ")[1].split()[0])
    assert residual >= 0.5 / np.sqrt(3)


@pytest.mark.parametrize("name, idle", [("robot_delta", 3), ("cassie_like", 2), ("wl16_like", 6)])
def test_idle_motions_are_found_and_locked(name, idle):
    """Mobility exceeds the motor count by the idle motions exactly (Delta-like
    5 vs 2, Cassie-like 7 vs 5, WL16-like 12 vs 6); each is one body about
    one axis, and the locked tree has rank K_p = n_p."""
    mech = load(name)
    report = mech.load_report
    assert len(report.idle_motions) == idle and report.mobility == mech.n + idle
    for motion in report.idle_motions:
        assert abs(np.linalg.norm(motion.axis) - 1) < 1e-12
        # the moving body is named by its link, not by the joint that carries it
        assert mech.model.frames[mech.model.getFrameId(motion.body)].type == pin.FrameType.BODY
        if motion.universal:     # the ball became two revolutes orthogonal to the spin
            assert mech.model.existJointName(motion.locked_joint + "_u1")
        else:                    # the revolute is frozen out of the tree
            assert not mech.model.existJointName(motion.locked_joint)
    s = mech.state(mech.neutral[mech.idx_qa])
    assert np.linalg.matrix_rank(s.K[:, mech.idx_p]) == mech.n_p


def test_wound_up_passive_angles_are_wrapped():
    """Delta-like: from a cold start, Newton's least-squares steps wound its
    passive revolutes up by whole turns (|q| up to 1455 rad, more than half of
    the draws beyond 7 rad), where an ulp of the angle (2e-13 rad) held the
    closure residual above its 1e-14 tolerance: ``check --samples 20 --seed 0``
    and ``--samples 5 --seed 9`` stopped on a ClosureError (residual 1.03e-14
    and 1.03e-13). The solve now keeps every passive angle whose limits span at
    most a turn within a turn of their middle (the same configuration), and
    both checks pass."""
    mech = load("robot_delta")
    index, centre = closure.wrapped_passive_angles(mech)
    assert len(index) == mech.n_p            # every passive joint of this model is a revolute within a turn
    rng = np.random.default_rng(0)
    for _ in range(20):
        q_a = mech.neutral[mech.idx_qa] + rng.uniform(-0.2, 0.2, mech.n)
        try:
            q = mech.state(q_a).q
        except errors.PrrDynError:           # a draw that does not close (typed): the check rejects it
            continue
        assert np.all(np.abs(q[index] - centre) <= np.pi)
    for samples, seed in ((20, 0), (5, 9)):
        assert properties.run(mech, samples=samples, seed=seed).passed


def test_wrapping_moves_by_whole_turns_only():
    """An angle within [c − π, c + π) is returned bit for bit; any other moves
    by a whole number of turns (the same cos and sin, to round-off of the
    angle's size: 1455 rad has ulps of 2.3e-13)."""
    inside = np.array([-np.pi, -1.0, 0.0, 3.0, np.pi - 1e-12])
    np.testing.assert_array_equal(closure.wrapped(inside, np.zeros(5)), inside)
    np.testing.assert_array_equal(closure.wrapped(inside + 0.5, np.full(5, 0.5)), inside + 0.5)
    wound = np.array([-1455.11165, 395.98, 2 * np.pi * 7 + 0.25])
    w = closure.wrapped(wound, np.zeros(3))
    assert np.all((-np.pi <= w) & (w < np.pi))
    turns = (wound - w) / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns), rtol=0, atol=1e-12)


def test_stagnation_is_accepted_only_at_the_round_off_floor(five_bar):
    """The round-off floor of a loop is 32 eps per joint of its two chains,
    times max(1, L) (1.1e-14 ... 1.6e-14 on the Delta-like linkage, 5 to 7
    joints); the five-bar with its proximal links turned outward cannot
    close: Newton stagnates at the geometric mismatch (the distal links
    ~0.02 m short), decades above its floor, and that stays a ClosureError
    naming the loop (the Python solve itself, as the compiled back end's
    fallback uses it)."""
    mech = load("robot_delta")
    for lp in mech.loop_frames:
        floor = closure.roundoff_floor(mech, lp.name)
        assert 5 * 32 * np.finfo(float).eps <= floor <= 7 * 32 * np.finfo(float).eps
    assert closure.roundoff_floor(mech, "?") == 0.0
    assert closure.roundoff_floor(five_bar, "tip") < 1e-13
    with pytest.raises(errors.ClosureError, match=r"loop 'tip' does not close .* residual 0\.0"):
        closure.solve(five_bar, five_bar.model.createData(), np.array([-1.2, 1.2]))


def test_redundant_rows_are_accepted():
    """Delta-like: three 6d loops on a planar linkage, 18 rows of rank 9."""
    report = load("robot_delta").load_report
    assert (report.rows, report.rank) == (18, 9)


def test_yaml_joint_types():
    """SPHERICAL (nq = 4, nv = 3: q on the Lie group) and UJOINT_YZ (two
    revolutes <joint>_Y, <joint>_Z) of the battobot-like biped."""
    mech = load("battobot_6d")
    model = mech.model
    assert model.nq > model.nv
    assert model.joints[model.getJointId("right_spherical_foot_1")].shortname() in (
        "JointModelSpherical", "JointModelRevoluteUnaligned")     # a locked spin makes it two revolutes
    assert model.existJointName("free_knee_left_Y") and model.existJointName("free_knee_left_Z")
    assert not model.existJointName("free_knee_left")


def test_yaml_fixed_joint_type():
    mech = load("digit_like_2legs_6D")
    assert not mech.model.existJointName("tarsus_toe_a_1/2_rev2")


def test_verbatim_yaml_errors_name_the_cause():
    """The published YAML files beside the three completions: disney_robot
    names a joint the URDF spells differently (noted, then the revolute
    it leaves over-constrains the leg); disney_like keeps a free motion
    that is not idle (a revolute 0.3 mm from a ball centre)."""
    with pytest.raises(errors.MobilityError, match="over-constrained"):
        load("disney_robot", "verbatim_yaml")
    with pytest.raises(errors.MobilityError, match="not an idle motion of one body"):
        load("disney_like", "verbatim_yaml")


def test_note_for_unknown_joint_name(tmp_path):
    text = builtin_path("five_bar.yaml").read_text() + "joint_name: [nope]\njoint_type: [SPHERICAL]\n"
    (tmp_path / "m.yaml").write_text(text)
    mech = prr_dyn.load(builtin_path("five_bar.urdf"), tmp_path / "m.yaml")
    assert any("'nope'" in n and "ignored" in n for n in mech.load_report.notes)


def test_bad_joint_type_names_the_joint(tmp_path):
    text = builtin_path("five_bar.yaml").read_text() + "joint_name: [elbow_1]\njoint_type: [HINGE]\n"
    (tmp_path / "m.yaml").write_text(text)
    with pytest.raises(errors.ModelFileError, match=r"joint_type\[0\]='HINGE' \(joint 'elbow_1'\)"):
        prr_dyn.load(builtin_path("five_bar.urdf"), tmp_path / "m.yaml")


FIVE_BAR = builtin_path("five_bar.urdf").read_text()


def test_limit_without_bounds_is_an_unbounded_joint(tmp_path):
    text = FIVE_BAR.replace('<limit lower="-3.0" upper="3.0"', '<limit', 1)
    assert text != FIVE_BAR
    (tmp_path / "m.urdf").write_text(text)
    mech = prr_dyn.load(tmp_path / "m.urdf")
    j = mech.model.getJointId("motor_1")
    assert mech.model.lowerPositionLimit[mech.model.idx_qs[j]] == -np.inf
    half = FIVE_BAR.replace('<limit lower="-3.0" upper="3.0"', '<limit lower="-3.0"', 1)
    (tmp_path / "h.urdf").write_text(half)
    with pytest.raises(errors.ModelFileError, match="joint 'motor_1'.*only one of lower/upper"):
        prr_dyn.load(tmp_path / "h.urdf")


def test_loop_anchor_on_a_joint_frame(tmp_path, five_bar):
    """URDF+ anchors on a joint's frame (here the fixed joint carrying the
    tip link, same pose): the same mechanism, H equal to round-off."""
    text = FIVE_BAR.replace('<predecessor link="distal_2">', '<predecessor link="elbow_2">')
    assert text != FIVE_BAR
    (tmp_path / "m.urdf").write_text(text)
    mech = prr_dyn.load(tmp_path / "m.urdf")
    # elbow_2's joint frame is distal_2's link frame: identical placements, identical arithmetic
    assert np.abs(mech.state([0.1, 0.2]).H - five_bar.state([0.1, 0.2]).H).max() <= 1e-15


def test_q0_selects_the_start(tmp_path):
    """A five-bar whose neutral does not close: q0 (keyword, or the YAML key
    q0) is where assembly starts, and the reference configuration is the
    assembled one nearest it."""
    text = FIVE_BAR.replace('<successor link="distal_1"><origin xyz="0.16 0 0"/>',
                            '<successor link="distal_1"><origin xyz="0.15 0 0"/>')
    (tmp_path / "m.urdf").write_text(text)
    q0 = {"motor_1": 0.4, "motor_2": -0.3}
    a = prr_dyn.load(tmp_path / "m.urdf")
    b = prr_dyn.load(tmp_path / "m.urdf", q0=q0)
    assert b.load_report.assembly_residual <= ASSEMBLY_RESIDUAL
    start = pin.neutral(b.model)
    for joint, value in q0.items():
        start[b.model.idx_qs[b.model.getJointId(joint)]] = value
    def dist(m):
        return np.linalg.norm(pin.difference(m.model, start, m.neutral))
    assert dist(b) < dist(a)
    yaml_text = builtin_path("five_bar.yaml").read_text()
    (tmp_path / "plain.yaml").write_text(yaml_text)
    (tmp_path / "q0.yaml").write_text(yaml_text + "q0: {motor_1: 0.4, motor_2: -0.3}\n")
    from_yaml = prr_dyn.load(builtin_path("five_bar.urdf"), tmp_path / "q0.yaml")
    from_keyword = prr_dyn.load(builtin_path("five_bar.urdf"), tmp_path / "plain.yaml", q0=q0)
    assert from_yaml.load_report.moved
    assert np.array_equal(from_yaml.neutral, from_keyword.neutral)
    with pytest.raises(errors.ModelFileError, match="q0 names unknown joint 'nope'"):
        prr_dyn.load(tmp_path / "m.urdf", q0={"nope": 1.0})


def test_lie_group_closure_step():
    """Closure Newton steps with spherical joints stay on the unit
    quaternions (pin.integrate), to round-off."""
    mech = load("digit_like_2legs")
    s = mech.state(mech.neutral[mech.idx_qa] + 0.05)
    for j in range(1, mech.model.njoints):
        if mech.model.nqs[j] == 4:
            quat = s.q[mech.model.idx_qs[j]: mech.model.idx_qs[j] + 4]
            assert abs(np.linalg.norm(quat) - 1) <= 1e-14
