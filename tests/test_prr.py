"""P-R-R specifics: analytic inverse kinematics (4.4), J_p (4.7) as
corrected (docs/departures.md §5), and the geometry of urdf/prr.urdf holding
every path of the thesis's experiments."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import prr_dyn.thesis.prr as P
from prr_dyn import errors
from prr_dyn.model import kinematics

# Region holding every thesis path (docs/departures.md, "Numbers taken from the thesis"): [0, 70 mm]² at φ ∈ [40°, 50°]
REGION = dict(x=(0.0, 0.07), y=(0.0, 0.07), phi=(np.radians(40), np.radians(50)))

pose_strategy = st.tuples(st.floats(*REGION["x"]), st.floats(*REGION["y"]), st.floats(*REGION["phi"]))


@pytest.fixture(scope="module")
def g(prr):
    return P.geometry(prr)


def test_geometry_read_from_model(g):
    np.testing.assert_allclose(np.degrees(np.arctan2(g.a[:, 1], g.a[:, 0])) % 360, [120, 270, 30], atol=1e-12)
    np.testing.assert_allclose(g.l, 0.14, rtol=1e-12)
    np.testing.assert_allclose(g.q_max - g.q_min, 0.4, rtol=1e-12)   # 400 mm stroke


def test_neutral_is_home_pose(prr, g):
    s = prr.state(np.zeros(3))
    x = kinematics.task_pose(s)
    np.testing.assert_allclose(P.inverse_kinematics(g, x), 0.0, atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(pose_strategy)
def test_forward_of_inverse_kinematics_is_identity(prr, g, pose):
    """FK(IK(x)) = x: closure solved to 1e-14 m, so 1e-12 m / rad."""
    s = prr.state(P.inverse_kinematics(g, pose))
    np.testing.assert_allclose(kinematics.task_pose(s), pose, rtol=0, atol=1e-12)


def test_jacobian_p_against_finite_differences(g):
    """J_p = ∂q/∂x: central differences of (4.4), h = 1e-7: truncation
    ~h²·q''' ≈ 1e-13, round-off ≈ 1e-16/1e-7 = 1e-9, relative bound 1e-7."""
    rng = np.random.default_rng(0)
    h = 1e-7
    for _ in range(50):
        x = np.array([rng.uniform(*REGION[k]) for k in ("x", "y", "phi")])
        J = P.jacobian_p(g, x)
        J_fd = np.column_stack([(P.inverse_kinematics(g, x + h * e) - P.inverse_kinematics(g, x - h * e)) / (2 * h)
                                for e in np.eye(3)])
        assert np.linalg.norm(J_fd - J) <= 1e-7 * np.linalg.norm(J)


def test_jacobian_p_is_inverse_of_generic_task_jacobian(prr, g):
    """The generic constrained-model J_x (kinematics.task_jacobian) and the
    analytic J_p are inverses (1e-10: both exact, J_p κ ≈ 10)."""
    for x in ([0.005, 0.0, np.radians(45)], [0.06, 0.07, np.radians(44.3)], [0.0, 0.03, np.radians(50)]):
        q = P.inverse_kinematics(g, x)
        J_x = kinematics.task_jacobian(prr.state(q))
        np.testing.assert_allclose(P.jacobian_p(g, x) @ J_x, np.eye(3), atol=1e-10)


def jacobian_p_as_printed(g, pose):
    """(4.7) exactly as printed, with the *normalized* ē_i in the third column."""
    J = P.jacobian_p(g, pose)
    r = g.c @ np.array([[np.cos(pose[2]), np.sin(pose[2])], [-np.sin(pose[2]), np.cos(pose[2])]])
    J[:, 2] /= np.linalg.norm(r, axis=1)
    return J


def test_printed_jacobian_departs_from_the_mathematics(g):
    """(4.7) as printed (normalized ē_i) differs from ∂q/∂x in the third
    column by the factor ‖r_i‖ (≈ 0.02-0.07 m here): an O(1) relative error."""
    x = np.array([0.04, 0.01, np.radians(45.04)])
    h = 1e-7
    col_fd = (P.inverse_kinematics(g, x + h * np.eye(3)[2]) - P.inverse_kinematics(g, x - h * np.eye(3)[2])) / (2 * h)
    printed = jacobian_p_as_printed(g, x)[:, 2]
    assert np.linalg.norm(printed - col_fd) > 0.5 * np.linalg.norm(col_fd)
    np.testing.assert_allclose(P.jacobian_p(g, x)[:, 2], col_fd, rtol=1e-6)


def test_thesis_region_is_well_conditioned(g):
    """Homogenized κ⁻¹(J_p) ≥ 0.2 and |q| ≤ 200 mm on a 15×15×5 grid of
    the region (urdf/README.md reports the worst value)."""
    worst = 1.0
    for x in np.linspace(*REGION["x"], 15):
        for y in np.linspace(*REGION["y"], 15):
            for phi in np.linspace(*REGION["phi"], 5):
                q = P.inverse_kinematics(g, [x, y, phi])        # raises outside the stroke
                worst = min(worst, P.homogenized_inverse_condition(g, P.jacobian_p(g, [x, y, phi], q)))
    assert worst >= 0.2


def test_unreachable_pose(g):
    with pytest.raises(errors.UnreachablePose, match="out of reach"):
        P.inverse_kinematics(g, [1.0, 1.0, 0.0])


def test_pose_beyond_stroke(g):
    """A reachable pose that needs more than the stroke (limits shrunk to ±1 mm)."""
    from dataclasses import replace
    short = replace(g, q_min=np.full(3, -1e-3), q_max=np.full(3, 1e-3))
    with pytest.raises(errors.UnreachablePose, match="outside"):
        P.inverse_kinematics(short, [0.06, 0.07, np.radians(45)])
    P.inverse_kinematics(short, [0.06, 0.07, np.radians(45)], check_limits=False)


def test_bad_pose_shape(g):
    with pytest.raises(errors.InputValueError):
        P.inverse_kinematics(g, [0.0, 0.0])
