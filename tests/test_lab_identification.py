"""The lab plant's identification: its stored result, its parameters'
effect on the plant, and the rows, classes and targets that judge it
against the thesis's tables (prr_dyn.thesis.calibration).

The fit itself (minutes of least squares) is ``scripts/identify_lab.py``;
these tests check what it and ``prr-dyn reproduce`` rest on, in well under
a second each except the one short batch."""
from __future__ import annotations

import json

import numpy as np
import pytest

from prr_dyn import errors
from prr_dyn.simulation import plants
from prr_dyn.simulation.statistics import Interval
from prr_dyn.thesis import calibration, experiments


def _interval(value, runs=4):
    return Interval(value, value * 0.99, value * 1.01, runs, 0.0)


def _scaled(factor):
    """An interval function whose means are the thesis's times ``factor(row)``."""
    def interval(name, payload, controller, metric):
        row = metric.replace("measured_", "")                  # the thesis's row of a sim metric
        th = experiments.THESIS_TABLES[(name, payload)][1][controller][row]
        return _interval(th * factor(name, payload, controller, metric))
    return interval


def test_the_rows_are_the_printed_tables():
    """24 fit rows (Tables 4.2, 4.3: 2 controllers × 6) and 72 validation
    rows (Tables 5.2-5.6: 3 × 6), each of one kind; Table 6.1 is not a row."""
    fit = calibration.row_specs(calibration.FIT_TABLES)
    val = calibration.row_specs(calibration.VALIDATION_TABLES)
    assert len(fit) == 24 and len(val) == 72
    assert {r[2] for r in fit} == {"Table 4.2", "Table 4.3"}
    assert {r[2] for r in val} == {"Table 5.2", "Table 5.4", "Table 5.5", "Table 5.6"}
    kinds = [calibration.row_kind(r[4]) for r in val]
    assert kinds.count("joint") == 36 and kinds.count("position") == 24 and kinds.count("orientation") == 12
    with pytest.raises(errors.InputValueError, match="not a row"):
        calibration.row_kind("peak_force_N")
    with pytest.raises(errors.InputValueError, match="no thesis table"):
        calibration.row_specs([("ch6-step", False)])


def test_relative_errors_classes_and_targets():
    """(sim − thesis)/thesis per row; the targets hold at +10 % everywhere
    and fail when one row class is 3× the thesis, which is then the worst."""
    rows = calibration.rows(calibration.VALIDATION_TABLES, _scaled(lambda *_: 1.1))
    # 1.1 × the thesis's value: 0.1 to the round-off of the ratio
    np.testing.assert_allclose([r["relative_error"] for r in rows], 0.1, rtol=1e-12)
    s = calibration.summary(rows)
    assert s["targets_met"] and s["all"]["rows"] == 72
    assert len(s["classes"]) == 4 * 3 * 3                  # tables × controllers × kinds
    bad = calibration.rows(calibration.VALIDATION_TABLES, _scaled(
        lambda n, p, c, m: 3.0 if (n, p, c) == ("ch5-quad", True, "as") and "rz" in m else 1.1))
    s = calibration.summary(bad)
    assert not s["targets_met"]
    assert s["all"]["median"] == pytest.approx(0.1)       # one row of 72 moves no median
    assert (s["worst_class"]["table"], s["worst_class"]["controller"], s["worst_class"]["kind"]) == \
        ("Table 5.6", "as", "orientation")
    assert s["worst_class"]["median"] == pytest.approx(2.0)
    with pytest.raises(errors.InputValueError):
        calibration.summary([])


def test_log_residuals_refuse_what_is_not_an_error():
    rows = calibration.rows(calibration.FIT_TABLES, _scaled(lambda *_: np.e))
    np.testing.assert_allclose(calibration.log_residuals(rows), 1.0, rtol=1e-12)
    rows[3]["sim_mean"] = float("nan")
    with pytest.raises(errors.InputValueError, match="positive finite"):
        calibration.log_residuals(rows)


def test_calibration_document_has_the_issue_fields(tmp_path):
    """``calibration.json``'s fields: fit and validation rows with table,
    row, controller, sim_mean, ci95, thesis, relative_error; every
    identified parameter with its value, interval and physical range."""
    fit = calibration.rows(calibration.FIT_TABLES, _scaled(lambda *_: 0.9))
    val = calibration.rows(calibration.VALIDATION_TABLES, _scaled(lambda *_: 1.2))
    doc = json.loads(json.dumps(calibration.document(fit, val, plants.LAB_FIT)))
    for key in ("fit", "validation"):
        for r in doc[key]:
            assert {"table", "row", "controller", "sim_mean", "ci95", "thesis", "relative_error"} <= set(r)
    assert set(doc["parameters"]) == set(plants.LAB_PARAMETERS) | {"delay"}
    for name in plants.LAB_PARAMETERS:
        p = doc["parameters"][name]
        lo, hi = p["bounds"]
        assert lo <= p["value"] <= hi and lo <= p["ci95"][0] <= p["ci95"][1] <= hi
    assert doc["parameters"]["delay"]["value"] in plants.LAB_DELAY_CHOICES
    md = calibration.section(doc, 4)
    assert md[0].startswith("## Calibration") and any("not met" in x or "met" in x for x in md)
    assert sum(x.startswith("| Table") for x in md) == 24 + 72 + 12     # rows + class lines


def test_stored_fit_is_in_range_and_sets_the_lab_plant(tmp_path, prr):
    """plants.py's constants are the stored fit's values; the lab gains are
    the ones stored with it; a stored value outside its range is refused."""
    fit = plants.load_fit()
    assert plants.LAB_DRIVE_LAG == fit["parameters"]["drive_lag"]["value"]
    assert plants.LAB_GEOMETRY_SCALE == fit["parameters"]["geometry_scale"]["value"]
    assert experiments.LAB_TUNED == fit["gains"]
    assert "scripts/identify_lab.py" in fit["command"] or fit["command"].startswith("prior")
    st = experiments.setup("ch4-line", mech=prr)
    p = plants.lab_plant(st, 1)
    assert p.drive_lag == plants.LAB_DRIVE_LAG
    bad = json.loads(json.dumps(fit))
    bad["parameters"]["drive_lag"]["value"] = 0.01                       # 10 ms: beyond 1.5 ms
    path = tmp_path / "fit.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(errors.InputValueError, match="drive_lag"):
        plants.load_fit(path)


def test_geometry_and_viscous_scales(prr):
    """The geometry scale multiplies the same draw (0: nominal γ = 0); the
    viscous scale moves the viscous term alone, the friction scale the
    Coulomb and break-away terms alone."""
    st = experiments.setup("ch4-line", mech=prr)
    g1 = plants.lab_plant(st, 3, geometry_scale=1.0).geometry
    g2 = plants.lab_plant(st, 3, geometry_scale=2.0).geometry
    assert np.abs(g1).max() > 0
    np.testing.assert_array_equal(g2, 2.0 * g1)
    assert not np.any(plants.lab_plant(st, 3, geometry_scale=0.0).geometry)
    base = plants.lab_friction(prr, 1.0, viscous_scale=1.0)
    visc = plants.lab_friction(prr, 1.0, viscous_scale=2.0)
    coul = plants.lab_friction(prr, 2.0, viscous_scale=1.0)
    np.testing.assert_array_equal(visc.coulomb, base.coulomb)
    np.testing.assert_allclose(visc.viscous - base.viscous, plants.PRR_SLIDER.viscous, rtol=1e-12)
    np.testing.assert_array_equal(coul.viscous, base.viscous)
    np.testing.assert_allclose(coul.coulomb - base.coulomb, plants.PRR_SLIDER.coulomb, rtol=1e-12)
    with pytest.raises(errors.InputValueError, match="viscous scale"):
        plants.lab_friction(prr, 1.0, viscous_scale=-1.0)
    with pytest.raises(errors.InputValueError, match="geometry scale"):
        plants.lab_plant(st, 0, geometry_scale=float("nan"))


def test_measured_pose_errors_see_no_calibration_error(prr):
    """The encoders' pose error (J_x e_q, the thesis's way of measuring):
    on the ideal plant it is the true pose error to first order (within
    3 %: the second-order term is |e_q|/L ≈ 1 mm / 0.1 m of it); on the
    lab plant without any tracking error it would be 0 while the true pose
    error is the calibration error, so there it is the smaller one."""
    from prr_dyn.simulation import metrics
    from prr_dyn.simulation.batch import simulate_batch
    st = experiments.setup("ch5-line", mech=prr)
    ideal = simulate_batch(st, "pid", seeds=[0], controller_options={"bandwidth": 118.0}, threads=1).metrics
    lab = simulate_batch(st, "pid", seeds=[0], plants=[plants.lab_plant(st, 0, geometry_scale=3.0)],
                         controller_options={"bandwidth": 118.0}, threads=1).metrics
    for k in ("x_mm", "y_mm", "rz_deg"):
        np.testing.assert_allclose(ideal[f"max_abs_measured_error_{k}"], ideal[f"max_abs_error_{k}"], rtol=0.03)
    assert lab["max_abs_measured_error_rz_deg"] < lab["max_abs_error_rz_deg"]
    e = metrics.measured_pose_errors(st.reference, st.reference.q)          # no joint error: no pose error
    assert e.shape == st.reference.x.shape and not np.any(e)
    assert metrics.measured_pose_errors(st.reference, st.reference.q[:, :2]) is None


def _identify_script():
    import importlib.util
    import sys
    from pathlib import Path
    path = Path(__file__).resolve().parent.parent / "scripts" / "identify_lab.py"
    spec = importlib.util.spec_from_file_location("identify_lab", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["identify_lab"] = module
    spec.loader.exec_module(module)
    return module


def test_identification_script_reproduces_the_stored_point():
    """scripts/identify_lab.py's coordinates map each range onto [0, 1] and
    back; its residuals at the stored values, with the stored gains and 2
    runs, are the 24 rows' ln(sim/thesis), finite, and their cost is the
    stored fit's within 5 % (the fit averaged 6 runs; the runs differ only
    in the encoder noise and the ±2 % mass draw, which move a row's mean by
    about 1 %: measured 0.3 % on the cost)."""
    ident = _identify_script().Identification(runs=2)
    stored = {k: plants.LAB_FIT["parameters"][k]["value"] for k in ident.names}
    z = ident.z_of(stored)
    assert np.all((0 <= z) & (z <= 1))
    for k, v in ident.params(z).items():
        assert v == pytest.approx(stored[k], rel=1e-12)
    r = ident.residuals(z, plants.LAB_FIT["gains"])
    assert r.shape == (24,) and np.all(np.isfinite(r))
    assert 0.5 * float(r @ r) == pytest.approx(plants.LAB_FIT["fit_cost"], rel=0.05)
