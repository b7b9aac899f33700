"""Trajectories: profiles, presets, joint-space consistency."""
from __future__ import annotations

import numpy as np
import pytest

from prr_dyn.errors import InputValueError
from prr_dyn.reference import trajectory
from prr_dyn.thesis import experiments
from prr_dyn.thesis import prr as prr_mod

REL = 1e-9   # limits hold to round-off of the closed-form profile


@pytest.mark.parametrize("L,v,a", [(0.0364, 0.16, 80.0), (0.001, 0.16, 80.0), (0.3, 0.2, 1.0)])
def test_trapezoid(L, v, a):
    p = trajectory.trapezoid(L, v, a)
    t = np.linspace(0, p.duration, 20001)
    s, sd, sdd = p.evaluate(t)
    assert abs(s[-1] - L) <= REL * L and abs(sd[-1]) <= REL * v
    assert sd.max() <= v * (1 + REL) and np.abs(sdd).max() <= a * (1 + REL)
    # ṡ integrates to s (trapezoidal rule, error O(Δt² s̈ₘₐₓ) ~ 1e-8 L here)
    integ = np.concatenate([[0], np.cumsum(0.5 * (sd[1:] + sd[:-1]) * np.diff(t))])
    assert np.abs(integ - s).max() <= 1e-6 * L


def test_jerk_limited():
    j = 2e4
    p = trajectory.jerk_limited(0.0364, 0.16, 80.0, j)
    t = np.linspace(0, p.duration, 40001)
    s, sd, sdd = p.evaluate(t)
    assert abs(s[-1] - 0.0364) <= REL and sd.max() <= 0.16 * (1 + REL)
    assert np.abs(sdd).max() <= 80 * (1 + REL)
    jerk = np.diff(sdd) / np.diff(t)
    assert np.abs(jerk).max() <= j * (1 + 1e-6)      # finite differences of a piecewise-linear s̈


def test_ch4_line_motion_time():
    """docs/departures.md, "Numbers taken from the thesis": the ch. 4 line moves in ~0.23 s at 0.16 m/s, 80 m/s²."""
    e = experiments.get("ch4-line")
    task = trajectory.task_trajectory(e.vertices, v_max=e.v_max, a_max=e.a_max, duration=e.duration)
    assert abs(task.arrivals[-1] - 0.2295) < 1e-3


@pytest.fixture(scope="module")
def presets(prr):
    return {(n, p): experiments.setup(n, payload=p, mech=prr)
            for n in experiments.names() for p in ([False, True] if experiments.get(n).payload_variant else [False])}


def test_presets_respect_limits_and_end(presets):
    for (name, _), st in presets.items():
        e, ref = st.experiment, st.reference
        v = np.linalg.norm(ref.dx[:, :2], axis=1)
        a = np.linalg.norm(ref.ddx[:, :2], axis=1)
        assert v.max() <= e.v_max * (1 + REL), name
        assert a.max() <= e.a_max * (1 + REL), name
        assert np.allclose(ref.x[-1], e.vertices[-1], atol=1e-15), name
        assert np.allclose(ref.q[-1], prr_mod.inverse_kinematics(prr_mod.geometry(st.mech), e.vertices[-1]),
                           atol=1e-14), name
        assert np.all(ref.dq[-1] == 0) and np.all(ref.ddq[-1] == 0), name
        if e.duration is not None:
            assert abs(ref.t[-1] - e.duration) < 1e-9, name
        g = prr_mod.geometry(st.mech)
        assert np.all(ref.q >= g.q_min) and np.all(ref.q <= g.q_max), name
        # the vertices are visited
        for V in e.vertices:
            assert np.min(np.abs(ref.x - V).max(axis=1)) < 1e-12, name


def test_joint_space_consistent(prr):
    """A smooth task path (sines at 2 Hz): central differences of q match q̇
    to 1e-6 m/s and of q̇ match q̈ to 3e-6 relative: the truncation is
    Δt²/6·max|d³q| ≈ 4e-8 m/s and Δt²/6·max|d⁴q| ≈ 3e-7·max|q̈| at
    Δt = 0.1 ms (measured), so a 10× margin; q̇ = J_p ẋ with the analytic
    (4.7) to 1e-10 (both exact, round-off)."""
    dt = 1e-4
    t = np.arange(0, 0.5, dt)
    w = 2 * np.pi * 2
    x0 = np.array([0.035, 0.035, np.pi / 4])
    A = np.array([0.01, 0.008, 0.02])
    x = x0 + A * np.sin(w * t)[:, None]
    dx = A * w * np.cos(w * t)[:, None]
    ddx = -A * w ** 2 * np.sin(w * t)[:, None]
    task = trajectory.TaskTrajectory(t, x, dx, ddx, [], np.array([0.0]))
    ref = trajectory.to_joint_space(task, prr, experiments.prr_inverse_kinematics(prr))
    cq = (ref.q[2:] - ref.q[:-2]) / (2 * dt)
    cv = (ref.dq[2:] - ref.dq[:-2]) / (2 * dt)
    assert np.abs(cq - ref.dq[1:-1]).max() < 1e-6
    assert np.abs(cv - ref.ddq[1:-1]).max() < 3e-6 * np.abs(ref.ddq).max()
    g = prr_mod.geometry(prr)
    for k in (0, 1234, 4321):
        assert np.allclose(ref.Jp[k], prr_mod.jacobian_p(g, x[k]), atol=1e-10)


def test_reference_head_keeps_the_hold_acceleration(presets):
    """``head(k)``: every sampled array cut to k samples, the task kept, and
    ``ddq_hold`` the whole reference's (its last kept row toward sample k,
    not the 0 of a reference that ends there); all samples if fewer."""
    ref = presets["ch5-line", False].reference
    k = int(np.flatnonzero(np.any(ref.ddq_hold != 0, axis=1))[0]) + 1   # into the first acceleration
    h = ref.head(k)
    assert len(h) == k and h.task is ref.task
    for f in ("t", "q", "dq", "ddq", "x", "dx", "ddx", "Jp", "q_full"):
        np.testing.assert_array_equal(getattr(h, f), getattr(ref, f)[:k])
    np.testing.assert_array_equal(h.ddq_hold, ref.ddq_hold[:k])
    assert np.any(h.ddq_hold[-1] != 0)       # recomputed from the cut it would be 0
    assert len(ref.head(len(ref) + 50)) == len(ref)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(InputValueError, match="k must be an integer"):
            ref.head(bad)


def test_bad_input():
    with pytest.raises(InputValueError):
        experiments.get("ch9")
    with pytest.raises(InputValueError):
        experiments.setup("ch4-line", payload=True)
    with pytest.raises(InputValueError):
        trajectory.trapezoid(1.0, -1.0, 1.0)
    with pytest.raises(InputValueError):
        trajectory.task_trajectory([[0, 0, 0]], v_max=1, a_max=1)
    with pytest.raises(InputValueError):
        trajectory.task_trajectory([[0, 0, 0], [1e-3, 0, 0]], v_max=1, a_max=1, duration=1e-4)
