"""scripts/performance_report.py renders the benchmark scripts' JSON it is
given (saved files): each kind in its section with its command, a JSON it
does not know (e.g. a future bench_anchors.py) as a table of its leaves, and
the machine record. Synthetic JSON: no benchmark runs here."""
from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("performance_report", ROOT / "scripts" / "performance_report.py")
pr = importlib.util.module_from_spec(spec)
spec.loader.exec_module(pr)

ROW = {"controller": "as", "experiment": "ch5-quad", "compiled_cpu_us_per_sample": 9.5,
       "compiled_cpu_real_time_factor": 105.0, "compiled_real_time_factor": 90.0,
       "python_cpu_us_per_sample": 380.0, "python_cpu_real_time_factor": 2.6, "law_us": 3.4,
       "law_in_motion_us": 4.3, "plant_step_us": 4.4, "sample_over_plant_step": 2.2}
LOOP = {"model": "prr", "flags": "size policy", "controllers": [ROW], "plant_step_us": 4.4, "batch": None,
        "goals": {"as_law_us_le_5": {"goal": 5.0, "measured": 4.3, "met": True}},
        "load_average_1min": 1.5, "cpus": 2}
Q = {"pinocchio_us": 300.0, "casadi_vm_us": 9.0, "compiled_us": 2.0, "compiled_call_us": 2.5,
     "speedup_vs_pinocchio": 150.0, "max_rel_diff": 1e-14}
EXPORT = {**{n: Q for n in pr.NAMES}, "batch": {"states": 100, "median_s": 0.01},
          "context": {"model": "stewart", "n": 6, "nv": 21, "n_pi": 210, "backend": "compiled",
                      "compiler": "cc", "jobs": 2},
          "build": {"load_s": 0.1, "symbolic_s": 7.0, "model_library": {"wall_s": 20.0, "compiler_cpu_s": 12.0},
                    "step_library": {"wall_s": 30.0, "compiler_cpu_s": 12.5}}}
ANCHORS = {"anchors": {"prr": {"us": 12.25}, "note": "new"}, "runs": [1, 2]}


def test_saved_json_of_each_kind_is_rendered(tmp_path):
    files = []
    for name, data in (("loop", LOOP), ("export", EXPORT), ("anchors", ANCHORS)):
        files.append(tmp_path / f"{name}.json")
        files[-1].write_text(json.dumps(data))
    out = tmp_path / "performance.md"
    assert pr.main([str(f) for f in files] + ["--out", str(out)]) == 0
    page = out.read_text()
    assert "Command: `python scripts/bench_loop.py prr --json`" in page
    assert "| as | ch5-quad | 9.5 | 105 | 90 |" in page
    assert "1.50 (1 min, as the benchmark recorded it)" in page     # the loop benchmark's own load
    assert "Command: `python scripts/bench_export.py stewart --json`" in page
    assert "model library 20 s wall (12 s compiler CPU)" in page
    assert "| anchors.prr.us | 12.2 |" in page and "| runs[1] | 2 |" in page
    assert "(saved JSON: anchors.json)" in page
    assert "- CPU: " in page and "cores" in page and "pin " in page and "casadi " in page


def test_commands_include_anchors_only_when_the_script_exists(monkeypatch, tmp_path):
    monkeypatch.setattr(pr, "ROOT", tmp_path)
    (tmp_path / "scripts").mkdir()
    assert [c[1:3] for c in pr.commands(["prr", "stewart"], ["prr"])] == \
        [["scripts/bench_loop.py", "prr"], ["scripts/bench_loop.py", "stewart"],
         ["scripts/bench_export.py", "prr"], ["scripts/bench_model.py", "--json"]]
    (tmp_path / "scripts" / "bench_anchors.py").write_text("")
    assert ["python", "scripts/bench_anchors.py", "prr", "stewart", "--json"] in pr.commands(["prr", "stewart"])


def test_model_queries_are_rendered(tmp_path):
    f = tmp_path / "model.json"
    f.write_text(json.dumps({"prr": {"compiled": {"state": 6.0}, "pinocchio": {"state": 300.0, "closure": 90.0},
                                     "library": "compiled"}}))
    out = tmp_path / "p.md"
    pr.main([str(f), "--out", str(out)])
    page = out.read_text()
    assert "Command: `python scripts/bench_model.py --json`" in page and "| prr | state | 6 | 300 | 50 |" in page


def test_a_saved_wrapper_keeps_command_wall_time_and_load(tmp_path):
    f = tmp_path / "00_bench_loop_prr.json"
    f.write_text(json.dumps({"command": "python scripts/bench_loop.py prr --json", "wall_s": 40.0,
                             "load_before": [9.0, 8.0, 7.0], "load_after": [3.0, 2.0, 1.0], "data": LOOP}))
    out = tmp_path / "p.md"
    pr.main([str(f), "--out", str(out)])
    page = out.read_text()
    assert "(40 s wall). Load average before: 9.00 / 8.00 / 7.00; after: 3.00 / 2.00 / 1.00." in page
    assert "1-min load average 3.0 to 9.0 on" in page
