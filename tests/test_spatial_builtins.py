"""The spatial built-ins: the 6-UPS Gough-Stewart platform and the rotary Delta.

They load and are assembled at the neutral configuration, keep the
kinematics their generators (scripts/make_stewart_urdf.py,
scripts/make_delta_urdf.py) claim, pass the property suite, and their
symbolic model agrees with Pinocchio (the agreement tests of
tests/test_symbolic_reduced.py run on a few states of each; their
tolerances assume a homogenized condition number of K_p ≲ 1e2; measured
at sampled states ≤ 45 for the Delta, ≤ 13 for the Stewart).
"""
import numpy as np
import pinocchio as pin
import pytest

import prr_dyn
from prr_dyn.model import closure, properties
from prr_dyn.symbolic import build

EXPECTED = {  # name: (actuated joints, tree joints nv, loops, task coordinates)
    "stewart": ([f"leg_{k}" for k in range(1, 7)], 21, 5, ("x", "y", "z", "rx", "ry", "rz")),
    "delta": ([f"motor_{k}" for k in range(1, 4)], 18, 5, ("x", "y", "z")),
}


@pytest.fixture(scope="module", params=sorted(EXPECTED))
def mech(request):
    return prr_dyn.load(request.param)


def test_structure_and_drives(mech):
    actuated, nv, loops, coords = EXPECTED[mech.name]
    assert list(mech.actuated_joints) == actuated
    assert mech.model.nv == nv and len(mech.loops) == loops
    assert all(lp.kind == "point" for lp in mech.loops)            # spherical cuts
    assert mech.task_coordinates == coords
    assert nv - 3 * loops == mech.n                               # mobility = motors
    assert np.all(mech.drive_armature > 0) and np.all(mech.drive_damping > 0)
    ids = [mech.model.getJointId(j) for j in actuated]
    effort = np.array([mech.model.effortLimit[mech.model.idx_vs[j]] for j in ids])
    assert np.all(effort > 0)
    for j in range(1, mech.model.njoints):                       # every body has mass (SI, kg)
        assert mech.model.inertias[j].mass > 0


def test_neutral_is_assembled(mech):
    """All joints 0 close every loop: the generators build the neutral pose
    exactly (≤ 1e-12 m, the reference-configuration requirement; measured
    ~1e-16 m, the round-off of 0.5 m chains)."""
    data = mech.model.createData()
    r = closure.residual(mech, data, np.zeros(mech.model.nq))
    assert np.abs(r).max() <= 1e-12
    assert np.abs(mech.neutral).max() <= 1e-12


def test_property_suite(mech):
    report = properties.run(mech, samples=3, seed=0)
    assert report.passed, report.verdicts()


def test_stewart_legs_are_prismatic_between_the_joint_centres():
    """Leg i's length |P_i − B_i| is L0_i + q_a,i (the prismatic joint
    moves the platform joint along the leg), to round-off (1e-14 m)."""
    mech = prr_dyn.load("stewart")
    model, data = mech.model, mech.model.createData()
    states, _ = properties.sample_states(mech, 5, seed=3)
    for s in states:
        pin.forwardKinematics(model, data, s.q)
        for k, qa in zip(range(1, 7), s.q_a, strict=True):
            leg = model.getJointId(f"leg_{k}")
            L0 = np.linalg.norm(model.jointPlacements[leg].translation)
            length = np.linalg.norm(data.oMi[leg].translation - data.oMi[model.getJointId(f"u1_{k}")].translation)
            assert abs(length - (L0 + qa)) <= 1e-14
        # the spherical joint built of revolutes stays far from its gimbal singularity (±90°)
        assert abs(s.q[model.idx_qs[model.getJointId("s2_1")]]) < np.radians(45)


def test_delta_platform_only_translates():
    """The parallelograms keep the platform parallel to the base, so the
    middle revolute of rod 1a's spherical joint stays 0 (never near the
    gimbal singularity); both to round-off of the closure (1e-12)."""
    mech = prr_dyn.load("delta")
    model, data = mech.model, mech.model.createData()
    frame = model.getFrameId("platform_center")
    states, _ = properties.sample_states(mech, 5, seed=3)
    for s in states:
        pin.framesForwardKinematics(model, data, s.q)
        assert np.abs(pin.log3(data.oMf[frame].rotation)).max() <= 1e-12
        assert abs(s.q[model.idx_qs[model.getJointId("s2_1a")]]) <= 1e-12


@pytest.fixture(scope="module", params=sorted(EXPECTED))
def case(request, symbolic_case):
    return symbolic_case(request.param, 4)     # the states of tests/test_symbolic_reduced.py


def _rel(x, ref):
    x, ref = np.asarray(x, float).ravel(), np.asarray(ref, float).ravel()
    return np.linalg.norm(x - ref) / max(np.linalg.norm(ref), 1e-300)


def test_compiled_small_functions(case, tmp_path):
    """The parallel build path on a spatial mechanism: phi, K and closure
    compiled (-O1, into an empty cache) equal the symbolic functions to a
    few ulps (same IEEE operations; libm only differs, 1e-14 relative)."""
    mech, F, states, _ = case
    if build.find_compiler() is None:
        pytest.skip("no C compiler")
    names = ("phi", "K", "closure")
    lib = build.load_library(mech, {k: getattr(F, k) for k in names}, "t", "t_small", cache=tmp_path)
    assert lib.backend == "compiled" and set(lib.flags) == set(names)
    assert all("-O1" in lib.flags[k] for k in names)
    for s in states:
        assert _rel(lib.phi(s.q), F.phi(s.q)) <= 1e-14
        assert _rel(lib.K(s.q), F.K(s.q)) <= 1e-14
        q, _, ok = lib.closure(s.q_a, mech.neutral)
        assert ok.item() == 1.0 and _rel(q, F.closure(s.q_a, mech.neutral)[0]) <= 1e-14


def test_optimization_policy(tmp_path):
    """Small sources and hot ones below LARGE_SOURCE at -O1, the rest at
    -O0; never -ffast-math or -march=native."""
    sizes = {"small": 10, "large": build.SMALL_SOURCE + 1, "huge": build.LARGE_SOURCE + 1}
    files = {}
    for label, size in sizes.items():
        files[label] = tmp_path / f"{label}.c"
        files[label].write_bytes(b" " * size)
    assert "-O1" in build.optimization_flags("Y", files["small"])
    assert "-O0" in build.optimization_flags("Y", files["large"])
    assert "-O1" in build.optimization_flags("hcg", files["large"])
    assert "-O0" in build.optimization_flags("hcg", files["huge"])
    for name in ("Y", "hcg"):
        for path in files.values():
            flags = build.optimization_flags(name, path)
            assert not any(f.startswith(("-ffast-math", "-march", "-Ofast")) for f in flags)
