"""MJCF export (prr_dyn.interop.mjcf) checked in MuJoCo.

For each mechanism: the MJCF loads; MuJoCo's joint-space mass matrix at the
keyframe minus the armature on its diagonal equals Pinocchio's crba; and a
stated 1 s open-loop force input keeps MuJoCo close to prr-dyn's simulator.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import yaml

import prr_dyn
from prr_dyn.errors import InputValueError
from prr_dyn.interop import mjcf, mujoco_check


def _crba(mech, q):
    M = pin.crba(mech.model, mech.model.createData(), q)
    return np.triu(M) + np.triu(M, 1).T


COLLECTION = Path(__file__).parent / "data" / "example_parallel_robots"


def _load(name):
    """A built-in, or a model of the vendored collection (3d: point loops,
    6d: frame loops; ``5bar_linkage_iso6d`` has a ball joint, nq ≠ nv)."""
    if name in prr_dyn.BUILTIN:
        return prr_dyn.load(name)
    entry = yaml.safe_load((COLLECTION / "index.yaml").read_text())[name]
    mech = prr_dyn.load(COLLECTION / entry["urdf"], COLLECTION / entry["yaml"])
    mech.backend = "pinocchio"
    return mech


MODELS = ["prr", "five_bar", "stewart", "delta", "5bar_linkage_iso3d", "5bar_linkage_iso6d",
          "robot_delta"]


@pytest.mark.parametrize("name", MODELS)
def test_mass_matrix_and_gravity_equal_pinocchio_at_keyframe(name):
    """At the keyframe (the assembled reference): ‖M_mj − armature − M_pin‖ ≤
    1e-12 ‖M_pin‖ and ‖bias_mj − g_pin‖ ≤ 1e-12 ‖g_pin‖ at rest: both are
    exact composite rigid-body sums of the same inertias (17 significant
    digits in the file), so only round-off (~1e-16 per operation, measured
    ≤ 1.7e-15) separates them; and the keyframe closes every loop."""
    mech = _load(name)
    M = mujoco_check.mujoco_mass_matrix(mech)
    Mp = _crba(mech, mech.neutral)
    assert np.abs(M - Mp).max() <= 1e-12 * np.abs(Mp).max()
    m = mujoco.MjModel.from_xml_string(mjcf.to_mjcf(mech))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    g = pin.computeGeneralizedGravity(mech.model, mech.model.createData(), mech.neutral)
    assert np.abs(d.qfrc_bias - g).max() <= 1e-12 * max(np.abs(g).max(), 1e-300)
    eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert np.abs(d.efc_pos[eq]).max() <= 1e-10          # assembled to 1e-12 at load


def test_keyframe_is_assembled_and_drives_are_exported(prr):
    m = mujoco.MjModel.from_xml_string(mjcf.to_mjcf(prr))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    mujoco.mj_forward(m, d)
    eq = d.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert eq.sum() == 3 * len(prr.loops)               # one connect (3 rows) per point loop
    assert np.abs(d.efc_pos[eq]).max() <= 1e-12          # closure solved to round-off at load
    dof = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in prr.actuated_joints]
    assert np.allclose(m.dof_armature[dof], prr.drive_armature, rtol=1e-15)
    assert np.allclose(m.dof_damping[dof], prr.drive_damping, rtol=1e-15)
    assert m.nu == prr.n
    assert np.allclose(m.actuator_ctrlrange[:, 1], prr.model.effortLimit[prr.idx_a])


MASSLESS_CROSS = """<?xml version="1.0"?>
<robot name="ujoint">
  <link name="base"/>
  <joint name="u1" type="revolute"><parent link="base"/><child link="cross"/>
    <origin xyz="0.1 0 0.2" rpy="0.3 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <link name="cross"/>
  <joint name="u2" type="revolute"><parent link="cross"/><child link="arm"/>
    <origin xyz="0 0.02 0.05" rpy="0 0.4 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
  <link name="arm"><inertial><origin xyz="0.2 0.01 0"/><mass value="1.5"/>
    <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.02" iyz="0.002" izz="0.025"/></inertial></link>
  <joint name="slide" type="prismatic"><parent link="arm"/><child link="tip"/>
    <origin xyz="0.3 0 0"/><axis xyz="0.6 0.8 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="5"/></joint>
  <link name="tip"><inertial><origin xyz="0 0 0.01"/><mass value="0.4"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
</robot>
"""


def test_massless_body_is_merged_with_exact_kinematics(tmp_path):
    """A universal joint whose cross is massless (MuJoCo refuses such a
    moving body): the cross merges into the arm, both hinges in one body,
    and the mass matrix still equals Pinocchio's at random configurations
    (1e-12 relative: round-off, as above)."""
    path = tmp_path / "ujoint.urdf"
    path.write_text(MASSLESS_CROSS)
    mech = prr_dyn.load(path, actuated=["u1", "u2", "slide"])
    xml = mjcf.to_mjcf(mech)
    m = mujoco.MjModel.from_xml_string(xml)
    assert m.nbody == 3                       # world, arm (with the cross merged), tip
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1.0, 1.0, 3)
        M = mujoco_check.mujoco_mass_matrix(mech, q)
        Mp = _crba(mech, q)
        assert np.abs(M - Mp).max() <= 1e-12 * np.abs(Mp).max()


def test_open_loop_prr_stays_with_prr_dyn(prr):
    """τ_i = A_i cos(2π f_i t), A = (10, −8, 9) N, f = (2, 2.5, 3) Hz, 1 s
    from rest at the assembled reference (≈ 5.5 mm of slider travel).
    MuJoCo's soft connect constraints (solref 1 ms, solimp 0.9999) leave a
    gap proportional to the constraint force over their stiffness, measured
    2.5e-10 m and 7.2e-11 m of slider deviation (scripts/compare_mujoco.py);
    the bounds 1e-8 m are 40× and 100× above and ~2e-6 of the travel.
    MuJoCo's default solref/solimp give 7.8e-5 m and 2.6e-5 m, far past them."""
    r = mujoco_check.compare_open_loop(
        prr, mujoco_check.sine_forces([10, -8, 9], [2.0, 2.5, 3.0], np.pi / 2), 1.0)
    assert r.max_travel > 5e-3                 # it moved: the comparison is not vacuous
    assert r.prr_closure_residual <= 1e-12
    assert r.max_loop_gap <= 1e-8
    assert r.max_joint_deviation <= 1e-8


def test_open_loop_five_bar_swinging(five_bar, five_bar_hanging):
    """The five-bar from its hanging equilibrium under τ = A cos(2π f t),
    A = (5, −4) mN·m, f = (1, 1.3) Hz, 1 s (≈ 0.076 rad of swing), gravity
    in the plane. Measured: loop gap 2.9e-10 m, joint deviations 7.4e-10 and
    8.3e-10 rad (the sag of the soft constraint under gravity is most of it:
    5.8e-10 rad at τ = 0); bounds 1e-8, 10× above. MuJoCo's defaults give
    1e-4 m and 3.5e-4 rad."""
    q_a, q_full = five_bar_hanging
    r = mujoco_check.compare_open_loop(
        five_bar, mujoco_check.sine_forces([5e-3, -4e-3], [1.0, 1.3], np.pi / 2), 1.0,
        q_a0=q_a, q_guess=q_full)
    assert r.max_travel > 0.05
    assert r.max_loop_gap <= 1e-8
    assert r.max_joint_deviation <= 1e-8
    assert r.max_passive_deviation <= 1e-8


def test_open_loop_stewart_stays_with_prr_dyn():
    """The 6-UPS from its assembled reference under τ = G(q₀) + A cos(2π f t)
    with A = ±5 N, f = 1.5 … 2.5 Hz per leg (gravity held, ≈ 2.5 cm of leg
    travel in 1 s), gravity along the legs. Measured (scripts/compare_mujoco.py
    stewart): loop gap 1.2e-9 m, leg deviation 3.8e-9 m, passive 1.9e-8 rad;
    bounds 1e-7, 5-80× above (MuJoCo's defaults: 3.9e-4 m, 1.1e-3 m, 5.5e-3 rad)."""
    mech = prr_dyn.load("stewart")
    r = mujoco_check.compare_open_loop(mech, mujoco_check.gravity_held_forces(mech), 1.0)
    assert r.max_travel > 5e-3
    assert r.max_loop_gap <= 1e-7
    assert r.max_joint_deviation <= 1e-7
    assert r.max_passive_deviation <= 1e-7


def test_unknown_loop_kind_is_named(prr):
    bad = replace(prr.loop_frames[0], kind="screw")
    mech = object.__new__(type(prr))
    mech.__dict__.update(prr.__dict__)
    mech.loop_frames = (bad,) + tuple(prr.loop_frames[1:])
    with pytest.raises(InputValueError, match=prr.loop_frames[0].name):
        mjcf.to_mjcf(mech)


def test_bad_options_are_typed(prr, tmp_path):
    with pytest.raises(InputValueError):
        mjcf.to_mjcf(prr, timestep=float("nan"))
    with pytest.raises(InputValueError):
        mjcf.to_mjcf(prr, solref=(1e-3,))
    out = mjcf.write_mjcf(prr, tmp_path / "sub" / "prr.xml")
    mujoco.MjModel.from_xml_path(str(out))


def test_cli_writes_mjcf(tmp_path):
    from prr_dyn import cli
    out = tmp_path / "five_bar.xml"
    assert cli.main(["export", "five_bar", "--mjcf", str(out)]) == 0
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.neq == 1 and m.nu == 2
    assert cli.main(["export", "five_bar"]) == 2          # neither --out nor --mjcf: a one-line error


def test_declared_coulomb_friction_is_exported_as_frictionloss(tmp_path):
    """A drive's declared Coulomb friction F_c reaches MuJoCo as the joint's
    frictionloss (MuJoCo's dry friction); joints without it get none."""
    from prr_dyn.model.mechanism import builtin_path
    xml = builtin_path("prr.urdf").read_text().replace(
        '<limit lower="-0.2" upper="0.2" effort="4000.0" velocity="0.5"/>',
        '<limit lower="-0.2" upper="0.2" effort="4000.0" velocity="0.5"/>'
        '<dynamics damping="0" friction="12.5"/>', 1)
    path = tmp_path / "prr_coulomb.urdf"
    path.write_text(xml)
    mech = prr_dyn.load(path)
    m = mujoco.MjModel.from_xml_string(mjcf.to_mjcf(mech))
    dof = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in mech.actuated_joints]
    assert mech.drive_friction.coulomb[0] == 12.5
    assert np.array_equal(m.dof_frictionloss[dof], mech.drive_friction.coulomb)   # 12.5, 0, 0
