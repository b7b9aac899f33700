"""Gains that belong to the mechanism: a controller given no gains uses the
gain rule of *its* mechanism (prr_dyn/control/gain_rule.py), and every run
says where its gains came from (``gain_source``: experiment, tuned, rule
or set). Short paths (~0.2 s of motion and a 0.1 s dwell): the rule's
measured promises on the full paths are scripts/gain_rule_check.py's."""
from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from prr_dyn.cli import main
from prr_dyn.control import registry
from prr_dyn.simulation import experiment as experiments
from prr_dyn.simulation import tuning
from prr_dyn.simulation.runner import simulate
from prr_dyn.thesis.experiments import LAB_TUNED, PRESETS, TUNED_BANDWIDTH

THREE_RPR = Path(__file__).parent / "data" / "three_rpr" / "three-rpr-triangle.yaml"
#: every built-in controller but cs (its gains are its convex design's)
CONTROLLERS = ("pid", "ct", "sync", "as", "adaptive")


def short(name: str, fraction: float):
    """The experiment ``name`` without its ``controllers:`` entry, cut to
    ``fraction`` of its first segment and a 0.1 s dwell."""
    exp = experiments.resolve(name)
    v = exp.vertices
    return dataclasses.replace(exp, controllers={}, vertices=np.array([v[0], v[0] + fraction * (v[1] - v[0])]),
                               dwell=0.1, duration=None)


@pytest.fixture(scope="module", params=[("five-bar-square", 0.3), ("stewart-6dof", 0.2),
                                        (str(THREE_RPR), 0.3)], ids=["five-bar", "stewart", "3-rpr"])
def short_setup(request):
    name, fraction = request.param
    return experiments.setup(short(name, fraction))


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_rule_gains_keep_the_drives_out_of_saturation(short_setup, controller):
    """No gains anywhere: the controller's ω is the rule's, the drives
    saturate on ≤ 2 % of the samples (the tuning protocol's bound), and the
    run's JSON names the source of every gain."""
    # the Python loop: the same law, none of the compiles of a loop per law (short runs)
    run = simulate(short_setup.experiment, controller, setup=short_setup, compiled=False)
    out = json.loads(json.dumps(run.summary))
    assert out["saturated_fraction"] <= tuning.MAX_SATURATED
    assert out["gain_source"] == "rule" and out["gain_sources"] == {"bandwidth": "rule"}
    rule = out["gain_rule"]
    assert out["gains"]["bandwidth_rad_s"] == rule["bandwidth_rad_s"] > 0
    assert rule["binding"] in ("chatter", "sampling", "force")
    # the chosen ω is the smallest of the three limits, and the chatter at
    # it within the ripple bound (to the bisection's 1e-9 relative width)
    limits = [rule[k] for k in ("chatter_limit_rad_s", "sampling_limit_rad_s", "force_limit_rad_s")
              if rule[k] is not None]
    assert rule["bandwidth_rad_s"] == min(limits)
    assert rule["chatter_N_or_Nm"] <= rule["ripple_bound_N_or_Nm"] * (1 + 1e-9)
    assert "Gain rule: ω =" in _table(run) and "gain rule of this mechanism" in _table(run)


def _table(run):
    from prr_dyn.simulation.runner import markdown_table
    return markdown_table(run)


def test_presets_keep_their_tuned_gains():
    """Every P-R-R preset runs every controller at the P-R-R's tuned ω
    (source ``tuned``), on the lab plant at the lab's, and estimates the
    thesis's θ from θ̂(0) = (3.90, 0.32, 3.3) kg."""
    for name, exp in PRESETS.items():
        for c in CONTROLLERS:
            opts, source, sources, note = registry.layered_options(c, exp)
            assert (opts, source, sources, note) == ({"bandwidth": TUNED_BANDWIDTH[c]}, "tuned",
                                                     {"bandwidth": "tuned"}, None), (name, c)
            assert registry.layered_options(c, exp, "lab")[:2] == (LAB_TUNED[c], "tuned")
        assert exp.theta0 == {"m_platform": 3.90, "m_link": 0.32, "m_bracket": 3.3}


def test_a_preset_run_reports_tuned(prr):
    st = experiments.setup("ch5-line", mech=prr)
    run = simulate(st.experiment, "as", setup=st)
    assert run.summary["gain_source"] == "tuned" and "gain_rule" not in run.summary
    assert run.controller.bandwidth == TUNED_BANDWIDTH["as"]
    assert run.controller.pset.names == ("m_platform", "m_link", "m_bracket")
    np.testing.assert_array_equal(run.controller.estimator.theta0, [3.90, 0.32, 3.3])


def test_layers():
    """Each option of the caller's replaces the experiment's of that name,
    and each gain names its source; options without gains leave the
    source the experiment's; the lab tuning replaces the ideal plant's
    gains; an experiment without gains for the lab plant says so."""
    exp = dataclasses.replace(PRESETS["ch4-line"], controllers={"pid": {"bandwidth": 200.0,
                                                                         "velocity_cutoff_hz": 150.0}})
    assert registry.layered_options("pid", exp, options={"kp": 1e5})[:3] == (
        {"bandwidth": 200.0, "velocity_cutoff_hz": 150.0, "kp": 1e5}, "set",
        {"bandwidth": "tuned", "kp": "set"})
    assert registry.layered_options("pid", exp, "lab", {"kp": 1e5})[:3] == (
        {"velocity_cutoff_hz": 150.0, "bandwidth": LAB_TUNED["pid"]["bandwidth"], "kp": 1e5}, "set",
        {"bandwidth": "tuned", "kp": "set"})
    assert registry.layered_options("pid", exp, options={"velocity_cutoff_hz": 100.0})[:2] == (
        {"bandwidth": 200.0, "velocity_cutoff_hz": 100.0}, "tuned")
    stewart = experiments.resolve("stewart-6dof")
    opts, source, _, note = registry.layered_options("ct", stewart, "lab")
    assert opts == stewart.controllers["ct"] and source == "experiment"
    assert "no gains of ct tuned on this plant" in note and "ideal plant" in note
    _, source, _, note = registry.layered_options("ct", dataclasses.replace(stewart, controllers={}), "lab")
    assert source == "rule" and "gain rule" in note


def test_cli_set_and_lab_plant(tmp_path, capsys):
    """``--set`` gives ``set``; ``--plant lab`` on a mechanism with no lab
    tuning runs the rule's gains and says so, in the JSON and the table."""
    assert main(["run", "ch5-line", "--controller", "pid", "--set", "bandwidth=200", "--json",
                 "--no-animation", "--out", str(tmp_path / "a")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["gain_source"] == "set" and out["gain_sources"] == {"bandwidth": "set"}
    assert out["gains"]["bandwidth_rad_s"] == 200.0
    f = tmp_path / "five_bar.yaml"
    exp = short("five-bar-square", 0.3)
    f.write_text(json.dumps({"model": "five_bar", "coordinates": ["x", "z"],
                             "vertices": exp.vertices.tolist(), "limits": {"v_max": 0.2, "a_max": 2.0},
                             "dwell": 0.1}))
    assert main(["run", str(f), "--controller", "ct", "--plant", "lab", "--no-animation",
                 "--out", str(tmp_path / "b")]) == 0
    table = capsys.readouterr().out
    assert "has no gains of ct tuned on this plant; using the gain rule's" in table
    summary = json.loads((tmp_path / "b" / "metrics.json").read_text())
    assert summary["gain_source"] == "rule" and "gain_note" in summary


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_count_gain_is_the_laws_jump(prr, controller):
    """The rule's count gain K_c is what the law does: at rest on a
    constant reference, a one-count step of encoder j moves the forces by
    K_c[:, j] δ at once (the law's sample against the rule's formula).
    1e-4 of the column's largest entry: the law's Ĥ(y) at the stepped
    reading, Ĉ(y, v̂)ū and the adaptive law's first update differ from
    the formula's Ĥ₀ by O(δ/L) and O(gδ) terms (measured ≤ 1.3e-5; pid's
    integral enters a sample later). A missing D term is a factor ~4, the
    Γ g² term of sync and as 7 %."""
    from prr_dyn.control.base import ControllerContext, ControllerModel
    from prr_dyn.simulation import trajectory
    from prr_dyn.simulation.simulator import SensorConfig, Simulator
    st = experiments.setup("ch4-line", mech=prr)
    q0 = st.reference.q[0]
    ref = trajectory.constant_reference(prr, q0, 4)
    sim = Simulator(prr, st.plant, SensorConfig(), dt=st.dt)
    ctx = ControllerContext(prr, ControllerModel(prr, st.plant.armature, resources=sim.res), st.dt,
                            st.plant.force_limit, None, ref)
    ctrl = registry.make(controller, ctx)
    Kc, delta = np.array(ctrl.rule.count_gain), ctrl.rule.count
    for j in range(prr.n):
        ctrl.reset(0.0, q0, ref.sample(0))
        tau0 = ctrl.step(0.0, q0, ref.sample(0))
        y = q0.copy()
        y[j] += delta
        jump = ctrl.step(st.dt, y, ref.sample(1)) - tau0
        np.testing.assert_allclose(np.abs(jump), np.abs(Kc[:, j]) * delta, rtol=0,
                                   atol=1e-4 * np.abs(Kc[:, j]).max() * delta)


def test_stewart_with_its_entries_reports_experiment():
    """stewart-6dof with its ``controllers:`` entries (short path): every
    controller runs at the file's tuned ω, source ``experiment``, ≤ 2 %
    saturated samples."""
    exp = experiments.resolve("stewart-6dof")
    v = exp.vertices
    cut = dataclasses.replace(exp, vertices=np.array([v[0], v[0] + 0.2 * (v[1] - v[0])]), dwell=0.1,
                              duration=None)
    st = experiments.setup(cut)
    for c in CONTROLLERS:
        out = simulate(cut, c, setup=st, compiled=False).summary
        assert out["gain_source"] == "experiment" and out["gain_sources"] == {"bandwidth": "experiment"}, c
        assert out["gains"]["bandwidth_rad_s"] == exp.controllers[c]["bandwidth"], c
        assert out["saturated_fraction"] <= tuning.MAX_SATURATED, c


def test_cs_on_the_3rpr_reports_its_design():
    """cs on the 3-RPR (a mechanism that exists only as this suite's URDF),
    its first segment: it designs and runs, ≤ 2 % saturated samples, and
    names its gains' source ``design`` (its K̄*_d, not a bandwidth rule).
    On 30 % of that segment one of the thesis's samples no longer
    stabilizes the 1 kHz loop with the step's coupling: a typed error
    naming the sample and what to change."""
    from prr_dyn.errors import InputValueError
    st = experiments.setup(short(str(THREE_RPR), 1.0))
    out = simulate(st.experiment, "cs", setup=st).summary
    assert out["gain_source"] == "design"
    assert out["saturated_fraction"] <= tuning.MAX_SATURATED
    assert "specs" in out and out["specs"]
    st = experiments.setup(short(str(THREE_RPR), 0.3))
    with pytest.raises(InputValueError, match=r"sample\(s\) H\d.* do not stabilize the 1 kHz loop"):
        simulate(st.experiment, "cs", setup=st)
