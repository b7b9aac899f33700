"""prr_dyn.symbolic.tree against Pinocchio (the reference).

Models: UR5 and Panda (example-robot-data URDFs, fixed base, built with
``pin.buildModelFromUrdf``: UR5 is RZ/RY only, Panda adds PY and
PrismaticUnaligned fingers) and a hand-built branching tree mixing aligned
and unaligned revolute and prismatic joints with random (rotated) joint
placements, random inertias and non-zero armature.

Tolerance: 1e-12 relative to the Frobenius norm of Pinocchio's matrix at
each state. Each entry is a float64 sum/product chain of O(100) flops
through the tree (a few spatial transforms and cross products per joint),
so round-off is at most ~100 eps ~ 2e-14 of the matrix's scale; 1e-12 gives
a margin of ~50 over that, while any modelling error (wrong axis, frame,
sign or parameter order) shows up at O(1e-3) or larger. Per-entry relative
error is meaningless for entries that cancel to ~0, hence the matrix norm.
"""

import importlib.metadata
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from prr_dyn.errors import InputValueError, UnsupportedJointError
from prr_dyn.symbolic import tree

N_STATES = 100
RTOL = 1e-12


def _erd_urdf(rel: str) -> Path:
    """Path of a URDF shipped by the example-robot-data wheel (offline)."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    path = Path(dist.locate_file(
        "cmeel.prefix/share/example-robot-data/robots")) / rel
    if not path.is_file():
        pytest.skip(f"{rel} not found in example-robot-data")
    return path


def _mixed_model(depth_first: bool = True) -> pin.Model:
    """Branching tree with all six supported joint kinds, rotated placements.

    Joints are added depth-first, as the URDF parser does: Pinocchio's crba
    and computeCoriolisMatrix assume each subtree's velocity indices are
    contiguous (``data.nvSubtree``) and are silently wrong otherwise
    (measured, pin 4.1); ``depth_first=False`` builds that case.
    """
    rng = np.random.default_rng(7)
    pin.seed(7)

    def unit(x):
        return np.asarray(x, float) / np.linalg.norm(x)

    joints = [  # (name, parent name, joint model)
        ("j1", None, pin.JointModelPX()),
        ("j2", "j1", pin.JointModelRevoluteUnaligned(unit([1.0, -2.0, 0.5]))),
        ("j3", "j2", pin.JointModelPrismaticUnaligned(unit([0.3, 0.4, -1.0]))),
        ("j4", "j3", pin.JointModelRY()),
        ("j5", "j2", pin.JointModelPY()),          # branch off j2
        ("j6", "j1", pin.JointModelRZ()),          # branch off j1
        ("j7", "j6", pin.JointModelPZ()),
        ("j8", "j7", pin.JointModelRX()),
    ]
    if not depth_first:                            # j5 last: not contiguous
        joints.append(joints.pop(4))
    model = pin.Model()
    model.name = "mixed"
    for name, parent, jmodel in joints:
        placement = pin.SE3.Random()
        placement.translation = rng.uniform(-0.3, 0.3, 3)
        parent_id = model.getJointId(parent) if parent else 0
        jid = model.addJoint(parent_id, jmodel, placement, name)
        model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    model.armature = rng.uniform(0.0, 0.2, model.nv)
    return model


MODELS = {
    "ur5": lambda: pin.buildModelFromUrdf(
        str(_erd_urdf("ur_description/urdf/ur5_robot.urdf"))),
    "panda": lambda: pin.buildModelFromUrdf(
        str(_erd_urdf("panda_description/urdf/panda.urdf"))),
    "mixed": _mixed_model,
}


@pytest.fixture(scope="module", params=sorted(MODELS))
def case(request):
    """(model, data, functions, states): functions built once per model."""
    model = MODELS[request.param]()
    rng = np.random.default_rng(20240611)
    n = model.nv
    states = [(rng.uniform(-np.pi, np.pi, n), rng.uniform(-2, 2, n),
               rng.uniform(-2, 2, n)) for _ in range(N_STATES)]
    return model, model.createData(), tree.tree_functions(model), states


def _rel(x, ref):
    x, ref = np.asarray(x, float).reshape(np.shape(ref)), np.asarray(ref)
    return np.linalg.norm(x - ref) / np.linalg.norm(ref)


def test_parameter_order_is_pinocchio_dynamic_parameters():
    """pi_i = [m, m c, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] about the origin."""
    inertia = pin.Inertia.Random()
    m, c, Ic = inertia.mass, inertia.lever, inertia.inertia
    I_O = Ic - m * pin.skew(c) @ pin.skew(c)
    expected = np.r_[m, m * c, I_O[0, 0], I_O[0, 1], I_O[1, 1], I_O[0, 2],
                     I_O[1, 2], I_O[2, 2]]
    np.testing.assert_allclose(inertia.toDynamicParameters(), expected,
                               rtol=1e-14, atol=1e-14)


def test_joint_types_of_models(case):
    model = case[0]
    assert model.nq == model.nv
    assert len(tree.joint_axes(model)) == model.njoints - 1


def test_rnea(case):
    model, data, F, states = case
    pi = F.pi0
    worst = max(_rel(F.rnea(q, v, a, pi), pin.rnea(model, data, q, v, a))
                for q, v, a in states)
    assert worst <= RTOL


def test_mass_matrix(case):
    model, data, F, states = case
    worst = 0.0
    for q, _, _ in states:
        M_ref = pin.crba(model, data, q)
        M_ref = np.triu(M_ref) + np.triu(M_ref, 1).T
        M = np.array(F.M(q, F.pi0))
        assert np.array_equal(M, M.T)
        worst = max(worst, _rel(M, M_ref))
    assert worst <= RTOL


def test_coriolis_equals_pinocchio(case):
    """Symbolic C is the Christoffel C; Pinocchio's C is found equal to it."""
    model, data, F, states = case
    worst = max(_rel(F.C(q, v, F.pi0),
                     pin.computeCoriolisMatrix(model, data, q, v))
                for q, v, _ in states)
    assert worst <= RTOL


def test_pinocchio_coriolis_is_christoffel(case):
    """Independent of the symbolic code: Christoffel C from central
    differences of pin.crba (h = 1e-5, error ~1e-10) equals Pinocchio's C."""
    model, data, _, states = case
    h, n = 1e-5, model.nv

    def crba(q):
        M = pin.crba(model, data, q)
        return np.triu(M) + np.triu(M, 1).T

    for q, v, _ in states[:3]:
        dM = np.stack([(crba(q + h * e) - crba(q - h * e)) / (2 * h)
                       for e in np.eye(n)], axis=-1)     # dM[i, j, k]
        C = 0.5 * (np.einsum("ijk,k->ij", dM, v) + np.einsum("ikj,k->ij", dM, v)
                   - np.einsum("jki,k->ij", dM, v))
        assert _rel(C, pin.computeCoriolisMatrix(model, data, q, v)) <= 1e-8


def test_coriolis_times_v_is_nonlinear_effects_minus_gravity(case):
    model, data, F, states = case
    for q, v, _ in states[:20]:
        Cv = np.array(F.C(q, v, F.pi0)) @ v
        h = pin.nonLinearEffects(model, data, q, v)
        g = pin.computeGeneralizedGravity(model, data, q)
        assert _rel(Cv, h - g) <= RTOL


def test_mdot_is_c_plus_c_transpose(case):
    """C + C^T against a central difference of pin.crba along v (h = 1e-5:
    truncation ~h^2 |M'''| and round-off ~eps/h, both <~1e-10 relative)."""
    model, data, F, states = case
    h = 1e-5

    def crba(q):
        M = pin.crba(model, data, q)
        return np.triu(M) + np.triu(M, 1).T

    for q, v, _ in states[:20]:
        Mdot = (crba(q + h * v) - crba(q - h * v)) / (2 * h)
        C = np.array(F.C(q, v, F.pi0))
        assert _rel(C + C.T, Mdot) <= 1e-8


def test_gravity(case):
    model, data, F, states = case
    worst = max(_rel(F.g(q, F.pi0), pin.computeGeneralizedGravity(model, data, q))
                for q, _, _ in states)
    assert worst <= RTOL


def test_regressor(case):
    model, data, F, states = case
    worst_Y = worst_tau = 0.0
    for q, v, a in states:
        Y = np.array(F.Y(q, v, a))
        worst_Y = max(worst_Y, _rel(
            Y, pin.computeJointTorqueRegressor(model, data, q, v, a)))
        # Y excludes the armature, as Pinocchio's regressor does
        tau = Y @ F.pi0 + model.armature * a
        worst_tau = max(worst_tau, _rel(tau, pin.rnea(model, data, q, v, a)))
    assert worst_Y <= RTOL
    assert worst_tau <= RTOL


def test_tau_is_linear_in_pi(case):
    model, _, F, states = case
    rng = np.random.default_rng(3)
    pi = rng.standard_normal(F.pi0.size)
    q, v, a = states[0]
    tau = np.array(F.rnea(q, v, a, pi)).ravel()
    np.testing.assert_allclose(tau, np.array(F.Y(q, v, a)) @ pi
                               + model.armature * a,
                               rtol=0, atol=RTOL * np.linalg.norm(tau))


def test_function_names_and_io(case):
    F = case[2]
    io = {f.name(): (f.name_in(), f.name_out())
          for f in (F.rnea, F.M, F.C, F.g, F.Y)}
    assert io == {"rnea": (["q", "v", "a", "pi"], ["tau"]),
                  "M": (["q", "pi"], ["M"]),
                  "C": (["q", "v", "pi"], ["C"]),
                  "g": (["q", "pi"], ["g"]),
                  "Y": (["q", "v", "a"], ["Y"])}


def test_joint_order_need_not_be_depth_first():
    """M against columns of pin.rnea (valid in any order; pin.crba is not)."""
    model = _mixed_model(depth_first=False)
    data = model.createData()
    F = tree.tree_functions(model)
    q, zero = np.random.default_rng(2).uniform(-np.pi, np.pi, 8), np.zeros(8)
    b = pin.rnea(model, data, q, zero, zero)
    M_ref = np.column_stack([pin.rnea(model, data, q, zero, e) - b
                             for e in np.eye(8)])
    assert _rel(F.M(q, F.pi0), M_ref) <= RTOL


def test_gravity_argument_and_numeric_inputs():
    model = _mixed_model()
    rng = np.random.default_rng(11)
    q, v, a = (rng.standard_normal(model.nv) for _ in range(3))
    g_lin = np.array([0.3, -1.0, -3.7])
    tau = np.array(tree.rnea(model, q, v, a, tree.pi0(model), gravity=g_lin))
    other = pin.Model(model)
    other.gravity = pin.Motion(g_lin, np.zeros(3))
    ref = pin.rnea(other, other.createData(), q, v, a)
    assert _rel(tau, ref) <= RTOL


def test_mx_symbols():
    model = _mixed_model()
    n, n_pi = model.nv, 10 * (model.njoints - 1)
    q, v, a = (ca.MX.sym(s, n) for s in "qva")
    pi = ca.MX.sym("pi", n_pi)
    f = ca.Function("rnea_mx", [q, v, a, pi],
                    [tree.rnea(model, q, v, a, pi)])
    rng = np.random.default_rng(5)
    qn, vn, an = (rng.standard_normal(n) for _ in range(3))
    ref = pin.rnea(model, model.createData(), qn, vn, an)
    assert _rel(f(qn, vn, an, tree.pi0(model)), ref) <= RTOL


def test_unbounded_revolute_is_unsupported():
    model = pin.buildModelFromUrdf(str(_erd_urdf(
        "double_pendulum_description/urdf/double_pendulum_continuous.urdf")))
    with pytest.raises(UnsupportedJointError, match="nq = 2 != nv = 1"):
        tree.tree_functions(model)


def test_spherical_is_unsupported():
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "hinge")
    model.addJoint(jid, pin.JointModelSphericalZYX(), pin.SE3.Identity(),
                   "ball")
    with pytest.raises(UnsupportedJointError, match="'ball'.*SphericalZYX"):
        tree.rnea(model, np.zeros(4), np.zeros(4), np.zeros(4),
                  np.zeros(20))


def test_non_unit_axis_is_rejected():
    model = pin.Model()
    model.addJoint(0, pin.JointModelPrismaticUnaligned(np.array([0.0, 0, 2])),
                   pin.SE3.Identity(), "slide")
    with pytest.raises(UnsupportedJointError, match="'slide'.*not a unit"):
        tree.tree_functions(model)


@pytest.mark.parametrize("bad", [
    dict(q=np.zeros(3)),
    dict(v=np.full(8, np.nan)),
    dict(a=np.zeros((2, 4))),
    dict(pi=np.zeros(79)),
    dict(gravity=np.zeros(4)),
    dict(q="abc"),
])
def test_bad_arguments(bad):
    model = _mixed_model()
    args = dict(q=np.zeros(8), v=np.zeros(8), a=np.zeros(8),
                pi=tree.pi0(model))
    args.update(bad)
    with pytest.raises(InputValueError):
        tree.rnea(model, **args)
