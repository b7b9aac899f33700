"""The convex synchronized (C-S, thesis ch. 6) design and controller off the
P-R-R: the generic design inputs (control/convex/inputs.py) on the five-bar
and the Gough-Stewart platform (6-UPS), the typed error of a mechanism out
of the design's scope, and the P-R-R preset through the same interface
(prr_dyn/thesis/ch6_inputs.py)."""
from __future__ import annotations

import numpy as np
import pytest

import prr_dyn
from prr_dyn.control.convex import design, inputs, specs
from prr_dyn.errors import ControllerScopeError, ExperimentFileError
from prr_dyn.simulation import experiment_file
from prr_dyn.simulation.experiment import setup
from prr_dyn.simulation.runner import simulate

#: Largest share of samples with a saturated drive the runs may have (the task's bound).
MAX_SATURATED = 0.02

#: Short paths (a few hundred ms) so that the design, the run and the
#: report's runs (3 samples, the other design, the box) stay within seconds.
FIVE_BAR = {"model": "five_bar", "coordinates": ["x", "z"], "units": {"length": "mm"},
            "vertices": [[0, 220], [20, 235]], "limits": {"v_max": 0.2, "a_max": 2.0},
            "duration": 0.35,
            "parameters": {"m_proximal": ["proximal_1", "proximal_2"],
                           "m_distal": ["distal_1", "distal_2"]},
            # a PPA bound from the file; the ST band and time are left to the scaling
            "controllers": {"cs": {"ppa_bound": 0.06}}}
STEWART = {"model": "stewart", "coordinates": ["x", "y", "z", "rx", "ry", "rz"],
           "units": {"length": "mm", "angle": "deg"},
           "vertices": [[0, 0, 600, 0, 0, 0], [10, -5, 608, 2, -1, 2]],
           "limits": {"v_max": 0.1, "a_max": 2.0}, "duration": 0.25,
           # one mass group: a box of 2^2 vertices keeps the report's runs within seconds
           "parameters": {"m_platform": ["platform"]}}


def _step(doc) -> float:
    """The translation (m) of the design step of a two-vertex path, from the
    file's numbers (mm): the positional coordinates' distance."""
    V = np.array(doc["vertices"], float)
    rows = [i for i, c in enumerate(doc["coordinates"]) if not c.startswith("r")]
    return float(np.linalg.norm(V[1, rows] - V[0, rows])) * 1e-3


@pytest.fixture(scope="module", params=["five_bar", "stewart"])
def cs_run(request):
    doc = FIVE_BAR if request.param == "five_bar" else STEWART
    e = experiment_file.parse(doc, source=f"{request.param}.yaml")
    run = simulate(e, "cs", setup=setup(e))
    _ = run.summary                      # the report: sample runs, other design, box runs
    return doc, run


def test_cs_designs_runs_and_reports_against_the_bounds(cs_run):
    """The report has PPA, ST and R (value, bound, met) on the linear loop
    and the run for the combination and each sample; the bounds are the
    file's (PPA) or the thesis's scaled by the step (ST band: 5 µm × step /
    30 mm, ST time 0.03 s unscaled, PPA 0.05 % unscaled), R ≤ 1/M*; the
    run saturates at most 2 % of its samples and stays near the path."""
    doc, run = cs_run
    s = run.summary
    sp = s["specs"]
    assert s["saturated_fraction"] <= MAX_SATURATED
    step = _step(doc)
    b = sp["bounds"]
    file_ppa = doc.get("controllers", {}).get("cs", {}).get("ppa_bound")
    assert b["PPA"] == (file_ppa if file_ppa is not None else inputs.THESIS_PPA_BOUND)
    assert b["ST"] == pytest.approx(inputs.THESIS_BAND * step / inputs.THESIS_STEP, rel=1e-12)
    assert run.controller.design.problem.settle_after == inputs.THESIS_SETTLE_AFTER
    assert b["R"] == pytest.approx(1.0 / sp["M_star"], rel=1e-12) and 0 < sp["M_star"] < 1
    scaling = sp["inputs"]["scaling"]
    assert ("experiment file" in scaling["PPA"]) == (file_ppa is not None)
    assert f"{inputs.THESIS_STEP:g} m" in scaling["ST_band"]
    assert sp["inputs"]["step_translation_m"] == pytest.approx(step, rel=1e-12)
    assert set(sp["loops"]) == {"combination", "H1", "H2", "H3"}
    for loop in sp["loops"].values():
        for kind, names in (("linear", specs.SPEC_NAMES), ("nonlinear", specs.SPEC_NAMES)):
            for k in names:
                e = loop[kind][k]
                assert set(e) == {"value", "bound", "met"} and np.isfinite(e["value"])
                if e["met"] is not None:                  # the flag is the comparison
                    assert e["met"] == (e["value"] <= b[k])
    # the run follows the path: its task error (m) within the PPA bound of the step
    c = sp["loops"]["combination"]["nonlinear"]
    assert c["PPA"]["value"] <= b["PPA"], c
    # an infeasible LP runs the maximin-slack compromise and says so (the short five-bar
    # path's ST band of 4.2 µm is below the static error of its lightest vertex)
    assert ("maximin" in sp["combination"]) == (not run.controller.design.lp.feasible)
    # the box: 2^(k+1) vertices (k masses of the file, the drive-inertia factor), every run
    # completed and judged against the same bounds
    k = len(doc["parameters"])
    assert len(sp["robustness"]) == 2 ** (k + 1)
    for v in sp["robustness"].values():
        assert "error" not in v and v["PPA"]["bound"] == b["PPA"] and v["ST"]["bound"] == b["ST"]
        assert v["PPA"]["met"] == (v["PPA"]["value"] <= b["PPA"])


def test_generic_box_and_workspace(cs_run):
    """The generic box is the file's masses ± 5 % and the drive inertia ± 10 %;
    the workspace sample holds closed configurations of the mechanism."""
    doc, run = cs_run
    inp = run.controller.design.inputs
    assert inp.source == "generic" and inp.box.names == tuple(doc["parameters"])
    nominal = inp.box.pset.nominal
    np.testing.assert_allclose(inp.box.lower, (1 - inputs.BOX_SPREAD) * nominal, rtol=1e-15)
    np.testing.assert_allclose(inp.box.upper, (1 + inputs.BOX_SPREAD) * nominal, rtol=1e-15)
    assert inp.box.armature_factor == inputs.ARMATURE_FACTOR
    mech = run.setup.mech
    from prr_dyn.model import closure
    worst = max(np.abs(closure.residual(mech, mech.data, q)).max() for q in inp.configurations)
    assert worst < 1e-9, worst                     # closed to the solver's tolerance
    # rho: the joints' travel from the start to the far vertex, as the reference has it
    np.testing.assert_allclose(inp.rho, run.setup.reference.q[-1] - run.setup.reference.q[0],
                               rtol=0, atol=1e-12)


def test_more_drives_than_task_coordinates_is_out_of_scope():
    """The P-R-R with a 2-coordinate task (x, y): three drives, two task
    coordinates; the design refuses it with the typed error naming why."""
    mech = prr_dyn.load("prr", task_coordinates=("x", "y"))
    with pytest.raises(ControllerScopeError, match="3 drives .* 2 task coordinates"):
        inputs.generic_inputs(mech, None, None)
    from prr_dyn.control import base, registry
    ctx = base.ControllerContext(mech, base.ControllerModel(mech, mech.drive_armature), 1e-3,
                                 np.full(3, np.inf), None, None)
    with pytest.raises(ControllerScopeError, match="redundant"):
        registry.make("cs", ctx)


def test_a_free_motion_that_reaches_the_task_is_refused_at_load():
    """The five-bar with one motor: its free motion moves the tip (the task
    frame), not one body alone; the mechanism is refused when loaded, so no
    controller (cs included) ever gets it."""
    from prr_dyn.errors import MobilityError
    from prr_dyn.model.mechanism import builtin_path
    with pytest.raises(MobilityError, match="and the task frame"):
        prr_dyn.load(builtin_path("five_bar.urdf"), actuated=["motor_1"])


def test_unknown_or_bad_design_options_are_typed(five_bar):
    """An option the design does not have, or a bound that is not a number,
    is an InputValueError naming it (not a TypeError from inside the design)."""
    from prr_dyn.errors import InputValueError
    e = experiment_file.parse(FIVE_BAR, source="five_bar.yaml")
    st = setup(e, mech=five_bar)
    with pytest.raises(InputValueError, match="bandwidth"):
        simulate(e, "cs", setup=st, controller_options={"bandwidth": 100.0})
    with pytest.raises(InputValueError, match="band"):
        simulate(e, "cs", setup=st, controller_options={"band": "wide"})


def test_a_path_without_translation_is_out_of_scope(prr):
    """A pure rotation of the P-R-R platform: PPA (a percentage of the
    step's translation) is undefined, a typed error."""
    e = experiment_file.parse({"model": "prr", "coordinates": ["x", "y", "rz"],
                               "units": {"length": "mm", "angle": "deg"},
                               "vertices": [[20, 20, 45], [20, 20, 46]],
                               "limits": {"v_max": 0.1, "a_max": 1.0}, "duration": 0.1},
                              source="rotation.yaml")
    st = setup(e, mech=prr)
    with pytest.raises(ControllerScopeError, match="translat"):
        inputs.generic_inputs(prr, e, st.reference)


def test_experiment_file_bounds_are_checked():
    bad = dict(FIVE_BAR, controllers={"cs": {"band": -1e-6}})
    with pytest.raises(ExperimentFileError, match="controllers.cs.band"):
        experiment_file.parse(bad, source="bad.yaml")


def test_prr_preset_through_the_interface():
    """ch6-step's design inputs are the thesis's (the P-R-R preset factory):
    ρ by (4.4), the 30 mm step, the thesis box (16 vertices) and payload,
    M* over the workspace square (equal, to round-off, to M* from the
    generic Newton IK of the same poses), and the bounds unscaled; the
    design from the inputs equals the design from the experiment."""
    from prr_dyn.thesis import ch6_inputs, experiments, prr
    st = experiments.setup("ch6-step")
    inp = experiments.cs_design_inputs(st.mech, st.experiment, st.reference)
    assert inp.source.startswith("thesis")
    geom = prr.geometry(st.mech)
    V = st.experiment.vertices
    np.testing.assert_array_equal(inp.rho, prr.inverse_kinematics(geom, V[-1])
                                  - prr.inverse_kinematics(geom, V[0]))
    assert inp.translation == pytest.approx(0.03, rel=1e-15)
    assert (inp.ppa_bound, inp.band, inp.settle_after) == (design.DEFAULT_PPA_BOUND, design.DEFAULT_BAND,
                                                           design.DEFAULT_SETTLE_AFTER)
    assert isinstance(inp.box, specs.ParameterBox) and len(list(inp.box.vertices())) == 16
    np.testing.assert_array_equal(inp.payload_pi, experiments.payload_pi(st.mech))
    d = design.design(st)
    assert d.inputs.source == inp.source and d.problem.translation == inp.translation
    assert list(d.problem.cases) == list(specs.box_plants(st.mech, specs.ParameterBox(), inp.payload_pi))
    generic_ik = specs.mismatch_bound(st.mech, specs.ParameterBox())      # poses by the Newton IK
    # the Newton IK converges to the analytic (4.4) configuration to round-off (measured: M*
    # agrees to 7e-16 relative); 1e-12 leaves room for the solver's last step, and catches any
    # other box or workspace (those move M* in its first digits)
    assert d.problem.mismatch.M_star == pytest.approx(generic_ik.M_star, rel=1e-12)
    d2 = design.design(st, inputs=ch6_inputs.thesis_inputs(st.mech, st.experiment))
    np.testing.assert_array_equal(d2.lp.lam, d.lp.lam)
    # the generic derivation on the same experiment finds the same joint travels from the
    # reference (built with (4.4)), but its own box: the preset is what keeps the thesis's
    gen = inputs.generic_inputs(st.mech, st.experiment, st.reference)
    np.testing.assert_allclose(gen.rho, inp.rho, rtol=0, atol=1e-12)
    assert not isinstance(gen.box, specs.ParameterBox)
