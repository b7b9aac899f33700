"""Geometric calibration errors γ as an input of the plant's functions.

The decisive check: the plant's functions at a γ that moves some
placements equal, to round-off, those of a URDF whose text has those
placements edited. Tolerances: 1e-12 is about 1e4 round-offs of quantities
of order 1 (m, kg, N); the closure's Newton solve stops at its tolerance
(``funcs.tolerance`` ~ 1e-12 m scaled by the mechanism's length), so
closed configurations are compared to that.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import prr_dyn
from prr_dyn.errors import InputValueError
from prr_dyn.model import geometry
from prr_dyn.model.friction import DriveFriction
from prr_dyn.model.kinematics import pose_coordinates
from prr_dyn.model.mechanism import builtin_path
from prr_dyn.symbolic import reduced
from prr_dyn.symbolic.step import friction_vector
from prr_dyn.thesis import experiments
from prr_dyn.thesis import prr as prr_thesis

ROUND_OFF = 1e-12


@pytest.fixture(scope="module")
def plant_funcs(prr):
    return reduced.reduced_functions(prr, geometry=True)


def _state(mech, funcs, qa, gamma=None):
    args = () if gamma is None else (gamma,)
    q, _, ok = funcs.closure(qa, mech.neutral, *args)
    assert ok[0] == 1.0
    return np.array(q).ravel()


def _max_diff(a, b):
    a, b = (x if isinstance(x, (tuple, list)) else [x] for x in (a, b))
    return max(float(np.abs(np.array(x) - np.array(y)).max()) for x, y in zip(a, b, strict=True))


def test_layout_names_and_planar_mask(prr, five_bar):
    lay = geometry.layout(prr)
    assert lay.size == 6 * (prr.model.njoints - 1 + 2 * len(prr.loop_frames))
    assert lay.names[:6] == tuple(f"slider_1.{c}" for c in geometry.COMPONENTS)
    assert "wrist_2.succ.dy" in lay.names
    assert geometry.is_planar(prr)
    assert [c for c, a in zip(lay.names[:6], lay.active[:6], strict=True) if a] == ["slider_1.dx", "slider_1.dy",
                                                                       "slider_1.rz"]
    assert geometry.planar_axis(five_bar) == 1                   # moves in x-z planes
    assert [c for c, a in zip(geometry.COMPONENTS, geometry.layout(five_bar).active[:6], strict=True) if a] == \
        ["dx", "dz", "ry"]
    delta = prr_dyn.load("delta")
    assert not geometry.is_planar(delta) and geometry.layout(delta).active.all()


def test_zero_gamma_is_the_nominal_plant(prr, plant_funcs):
    """γ = 0 gives today's functions (the same graph with zeros folded in)."""
    nominal = reduced.reduced_functions(prr)
    z = np.zeros(geometry.layout(prr).size)
    qa = prr.neutral[prr.idx_a] + np.array([0.01, -0.02, 0.015])
    dqa, ddqa = np.array([0.1, -0.2, 0.05]), np.array([1.0, 0.5, -2.0])
    assert _max_diff(nominal.closure(qa, prr.neutral), plant_funcs.closure(qa, prr.neutral, z)) <= ROUND_OFF
    q = _state(prr, nominal, qa)
    for name, args in (("hcg", (q, dqa)), ("T", (q, dqa)), ("phi", (q,)), ("K", (q,)),
                       ("Y", (q, dqa, ddqa)), ("forward_dynamics", (q, dqa, ddqa))):
        assert _max_diff(getattr(nominal, name)(*args), getattr(plant_funcs, name)(*args, z)) <= ROUND_OFF, name


def _edited_urdf(tmp_path, edits):
    text = builtin_path("prr.urdf").read_text()
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    path = tmp_path / "prr_edited.urdf"
    path.write_text(text)
    return prr_dyn.load(str(path))


def test_gamma_equals_an_edited_urdf(prr, plant_funcs, tmp_path):
    """Decisive: γ of a guide angle, a joint position, a link length and a
    platform joint equals the URDF with those origins edited: same closure,
    H, C, G, T and task pose, to round-off."""
    edited = _edited_urdf(tmp_path, [
        ('rpy="0 0 4.71238898038469"', 'rpy="0 0 4.71325931251"'),                # slider_2 guide +0.05°
        ('<origin xyz="0.0 0.0 0" rpy="0 0 -0.2808089834767292"/>',               # elbow_3 on its carriage
         '<origin xyz="0.0001 -0.00007 0" rpy="0 0 -0.2808089834767292"/>'),
        ('<origin xyz="0.14 0.0 0" rpy="0 0 -1.469242956118277"/>',               # link 1 length +0.05 mm
         '<origin xyz="0.14005 0.0 0" rpy="0 0 -1.469242956118277"/>'),
        ('<successor link="platform"><origin xyz="0.03940879702421385 ',          # platform joint C_2
         '<successor link="platform"><origin xyz="0.03950879702421385 '),
    ])
    lay = geometry.layout(prr)
    gamma = np.zeros(lay.size)
    for i in range(1, prr.model.njoints):
        gamma[lay.joint_slice(i)] = geometry.placement_error(prr.model.jointPlacements[i],
                                                             edited.model.jointPlacements[i])
    for lf in prr.loop_frames:
        for f in (lf.pred_frame, lf.succ_frame):
            gamma[lay.frame_slice(f)] = geometry.placement_error(prr.model.frames[f].placement,
                                                                 edited.model.frames[f].placement)
    names = {lay.names[k] for k in np.flatnonzero(np.abs(gamma) > 1e-15)}
    assert {"slider_2.rz", "elbow_3.dx", "elbow_3.dy", "wrist_1.dx", "wrist_2.succ.dx"} <= names
    assert names <= {n for n, a in zip(lay.names, lay.active, strict=True) if a}
    gamma = geometry.as_geometry(prr, np.where(np.abs(gamma) > 1e-15, gamma, 0.0))

    ref = reduced.reduced_functions(edited)
    qa = prr.neutral[prr.idx_a] + np.array([0.01, -0.02, 0.015])
    dqa = np.array([0.1, -0.2, 0.05])
    q_ref = _state(edited, ref, qa)
    q_gam = _state(prr, plant_funcs, qa, gamma)
    assert np.abs(q_ref - q_gam).max() <= 10 * ref.tolerance           # both solves stop at tolerance
    assert _max_diff(ref.hcg(q_ref, dqa), plant_funcs.hcg(q_ref, dqa, gamma)) <= ROUND_OFF
    assert _max_diff(ref.T(q_ref, dqa), plant_funcs.T(q_ref, dqa, gamma)) <= ROUND_OFF
    assert float(np.abs(np.array(plant_funcs.phi(q_ref, gamma))).max()) <= 10 * ref.tolerance
    nominal = reduced.reduced_functions(prr)
    assert _max_diff(ref.hcg(q_ref, dqa), nominal.hcg(q_ref, dqa)) > 1e-6     # γ matters

    from prr_dyn.simulation.simulator import resources
    step = resources(prr).step
    data = edited.model.createData()
    pin.framesForwardKinematics(edited.model, data, q_ref)
    M = data.oMf[edited.task_frame]
    pose_edited = np.array(pose_coordinates(edited, M.rotation, M.translation))
    assert np.abs(np.array(step.plant_pose(q_ref, gamma)).ravel() - pose_edited).max() <= ROUND_OFF
    pi = reduced.reduced_functions(edited).pi
    fd = np.array(step.plant_fd(q_ref, dqa, np.ones(3), pi, np.zeros(3),
                                friction_vector(DriveFriction.none(3)), gamma)).ravel()
    fd_ref = np.array(ref.forward_dynamics(q_ref, dqa, np.ones(3))).ravel()
    assert np.abs(fd - fd_ref).max() <= 1e-9 * max(1.0, np.abs(fd_ref).max())   # H⁻¹ of cond ~1e3


@pytest.fixture(scope="module")
def line():
    """ch4-line cut to its first 0.3 s (301 samples)."""
    st = experiments.setup("ch4-line")
    r = st.reference
    cut = {f.name: getattr(r, f.name)[:301] for f in dataclasses.fields(r) if f.name != "task"}
    return dataclasses.replace(st, reference=dataclasses.replace(r, **cut))


def _run(st, plant, compiled):
    from prr_dyn.control import base, registry
    from prr_dyn.simulation.simulator import Simulator
    sim = Simulator(st.mech, plant, dt=st.dt)
    model = base.ControllerModel(st.mech, plant.armature, resources=sim.res)
    ctx = base.ControllerContext(st.mech, model, st.dt, plant.force_limit, st.experiment, st.reference)
    ctrl = registry.make("pid", ctx)          # as simulate_batch makes it
    return sim.run(ctrl, st.reference, progress=False, compiled=compiled)


def test_perturbed_plant_closes_along_a_run_and_costs_no_compile(line, monkeypatch):
    """Two P-R-R calibration draws: every step closes to round-off for the
    plant's geometry, the compiled and the Python loop agree, the logged
    task pose is the perturbed plant's, and the second γ loads no library."""
    from prr_dyn.symbolic import build
    calls = []
    real = build.load_library
    monkeypatch.setattr(build, "load_library", lambda *a, **k: calls.append(a[2]) or real(*a, **k))
    results, plants = [], []
    for seed in (1, 2):
        gamma = prr_thesis.calibration_errors(line.mech, np.random.default_rng(seed))
        plant = dataclasses.replace(line.plant, geometry=gamma)
        plants.append(plant)
        r = _run(line, plant, True)
        if seed == 1:
            n_calls = len(calls)
            slow = _run(line, plant, False)
            assert np.abs(slow.q_full - r.q_full).max() <= ROUND_OFF
            assert np.abs(slow.pose - r.pose).max() <= ROUND_OFF
        assert r.closure_residual.max() <= ROUND_OFF and r.velocity_residual.max() <= ROUND_OFF
        results.append(r)
    assert len(calls) == n_calls                              # the second γ loads nothing
    assert np.abs(results[0].q_full - results[1].q_full).max() > 1e-6
    assert np.abs(results[0].pose[0] - results[1].pose[0]).max() > 1e-6   # the true pose differs

    from prr_dyn.simulation.batch import simulate_batch
    batch = simulate_batch(line, "pid", plants=[plants[0], line.plant, plants[1]], seeds=[0, 0, 0],
                           signals=True, threads=1)
    for got, want in zip(batch.results[::2], results, strict=True):          # each run closed for its own γ
        assert np.abs(got.q_full - want.q_full).max() <= ROUND_OFF
        assert np.abs(got.pose - want.pose).max() <= ROUND_OFF
        assert got.closure_residual.max() <= ROUND_OFF
    assert batch.results[1].closure_residual.max() <= ROUND_OFF   # the nominal one in between


def test_draws_are_seeded_and_within_tolerance(prr):
    a = prr_thesis.calibration_errors(prr, np.random.default_rng(3))
    b = prr_thesis.calibration_errors(prr, np.random.default_rng(3))
    assert np.array_equal(a, b)
    names = geometry.error_names(prr)
    for k, x in enumerate(a):
        n = names[k]
        if n.startswith("slider_") and n.endswith(".rz"):
            assert 0 < abs(x) <= np.deg2rad(0.05)
        elif n.endswith((".dx", ".dy")) and not n.startswith(("wrist_1", "wrist_2.pred", "wrist_3.pred")):
            assert 0 < abs(x) <= 1e-4
        elif n.endswith((".dx", ".dy")):
            assert 0 < abs(x) <= 5e-5
        else:
            assert x == 0.0, n
    g = geometry.calibration_errors(prr, np.random.default_rng(0), 1e-4, 1e-3, which="slider_*.rz",
                                    distribution="gaussian")
    assert np.count_nonzero(g) == 3 and np.abs(g).max() <= 1e-3


def test_bad_geometry_input_is_a_typed_error(prr, line):
    from prr_dyn.simulation.simulator import Simulator
    size = geometry.layout(prr).size
    with pytest.raises(InputValueError, match="unknown geometry error"):
        geometry.geometry_errors(prr, {"slider_9.dx": 1e-4})
    with pytest.raises(InputValueError, match="slider_1.dx"):
        geometry.geometry_errors(prr, {"slider_1.dx": float("nan")})
    with pytest.raises(InputValueError, match="out of plane"):
        geometry.geometry_errors(prr, {"slider_1.dz": 1e-4})
    with pytest.raises(InputValueError, match="matching nothing"):
        geometry.calibration_errors(prr, np.random.default_rng(0), 1e-4, 1e-3, which="sldr_*")
    with pytest.raises(InputValueError, match=f"{size} entries"):
        Simulator(prr, dataclasses.replace(line.plant, geometry=np.zeros(size - 1)))
    bad = np.zeros(size)
    bad[7] = np.inf
    with pytest.raises(InputValueError, match=geometry.error_names(prr)[7]):
        Simulator(prr, dataclasses.replace(line.plant, geometry=bad))
    g = geometry.geometry_errors(prr, {"slider_1.rz": 1e-3})
    assert g[5] == 1e-3 and np.count_nonzero(g) == 1
