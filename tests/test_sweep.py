"""prr-dyn sweep: the spec, key-derived seeds, Dask execution, outputs, bad input."""
from __future__ import annotations

import json
import random
import time

import numpy as np
import pytest
import yaml

from prr_dyn.cli import main
from prr_dyn.errors import SchedulerUnreachable, SweepSpecError
from prr_dyn.simulation.plants import profile_names
from prr_dyn.sweep import keys, run_sweep, runner
from prr_dyn.sweep import spec as specs

SMALLEST = "experiment: ch5-line\ncontrollers: [as, adaptive]\nseeds: 4\nplant: {plant}\n"


@pytest.mark.parametrize("plant", profile_names())
def test_smallest_spec_works_as_written(tmp_path, capsys, plant):
    """The smallest spec through the command line, on the default local
    cluster: 2 controllers × 4 seeds, a table with one row per run, the
    summary with runs and results, an interval per controller."""
    path = tmp_path / "spec.yaml"
    path.write_text(SMALLEST.format(plant=plant))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["runs"] == 8
    import pyarrow.parquet as pq
    table = pq.read_table(res["parquet"]).to_pylist()
    lines = (tmp_path / "out" / "results.csv").read_text().splitlines()
    assert res["results"] == str(tmp_path / "out" / "results.csv") and len(lines) == 9
    assert [r["controller"] for r in table] == ["as"] * 4 + ["adaptive"] * 4
    assert {r["plant"] for r in table} == {plant}
    assert len({r["key"] for r in table}) == 8
    # paired: the same noise seed and plant variation for both controllers at a replicate
    for rep in range(4):
        a, b = [r for r in table if r["replicate"] == rep]
        assert (a["noise_seed"], a["variation"]) == (b["noise_seed"], b["variation"])
    assert len({r["noise_seed"] for r in table}) == 4
    ints = {i["controller"]: i for i in res["intervals"]}
    for c in ("as", "adaptive"):
        vals = [r["max_joint_error_mm"] for r in table if r["controller"] == c]
        assert ints[c]["runs"] == 4 and ints[c]["mean"] == pytest.approx(np.mean(vals), rel=1e-12)
        assert ints[c]["ci95"][0] < ints[c]["mean"] < ints[c]["ci95"][1]
        assert all(v > 0 for v in vals)
    assert (tmp_path / "out" / "max_joint_error_mm.png").stat().st_size > 1000


def test_seed_derives_from_the_key_not_the_order():
    """Same fields → same key, seed and variation (in any process: SHA-256,
    not Python's salted hash); another replicate or experiment → another seed;
    the controller and gains do not change the seed (pairing)."""
    a = keys.RunSpec("ch5-line", False, "as", (("bandwidth", 100.0),), "ideal", 3)
    b = keys.RunSpec("ch5-line", False, "as", (("bandwidth", 100.0),), "ideal", 3)
    assert a.key == b.key and a.noise_seed == b.noise_seed and a.plant_variation == b.plant_variation
    # a fixed value: the hash is of the canonical JSON, stable across machines and versions
    assert keys.stable_hash({"a": 1}) == int.from_bytes(
        __import__("hashlib").sha256(b'{"a":1}').digest()[:8], "big")
    other = keys.RunSpec("ch5-line", False, "pid", (), "ideal", 3)
    assert other.key != a.key and other.noise_seed == a.noise_seed
    assert keys.RunSpec("ch5-line", False, "as", (), "ideal", 4).noise_seed != a.noise_seed
    assert keys.RunSpec("ch5-quad", False, "as", (), "ideal", 3).noise_seed != a.noise_seed
    assert keys.RunSpec("ch5-line", False, "as", (), "ideal", 3, 7).plant_variation == 7


def test_plant_variation_is_shared_across_experiments_and_controllers():
    """The documented pairing of plants (keys module docstring): without a
    variation in the spec, replicate r is the same plant draw in every
    experiment, payload and controller and under any gains; another replicate
    or another plant profile is another draw."""
    ref = keys.RunSpec("ch5-line", False, "as", (("bandwidth", 100.0),), "lab", 2)
    for other in (keys.RunSpec("ch4-quad", False, "as", (("bandwidth", 100.0),), "lab", 2),
                  keys.RunSpec("ch5-line", True, "pid", (), "lab", 2),
                  keys.RunSpec("ch6-step", False, "cs", (("bandwidth", 50.0),), "lab", 2)):
        assert other.key != ref.key                     # other runs ...
        assert other.plant_variation == ref.plant_variation, other   # ... of the same plant
    assert keys.RunSpec("ch5-line", False, "as", (), "lab", 3).plant_variation != ref.plant_variation
    assert keys.RunSpec("ch5-line", False, "as", (), "ideal", 2).plant_variation != ref.plant_variation
    assert 0 <= ref.plant_variation < keys.VARIATION_RANGE


def test_rows_do_not_depend_on_the_order_of_the_runs():
    """The runs of a spec, shuffled, give each run the same row bit for bit
    (the groups, batches and threads differ)."""
    sp = specs.parse({"experiment": "ch5-line", "controllers": ["pid", "as"], "seeds": 3,
                      "payloads": [False, True], "plant": "ideal", "duration": 0.05})
    runs = keys.expand(sp)
    rows = runner.execute(runs, scheduler="synchronous", progress=False)
    shuffled = runs[:]
    random.Random(4).shuffle(shuffled)
    again = {r["key"]: r for r in runner.execute(shuffled, scheduler="synchronous", progress=False)}
    assert len(rows) == 12
    for r in rows:
        assert r == again[r["key"]]


def test_local_cluster_equals_the_local_run(tmp_path):
    """Two worker processes (the compiled libraries from the same cache,
    ``$PRR_DYN_CACHE`` inherited) give the table of the in-process run bit
    for bit: every run's inputs derive from its key."""
    from distributed import Client, LocalCluster
    sp = specs.parse({"experiment": "ch5-line", "controllers": ["as", "pid"], "seeds": 3,
                      "payloads": [False, True], "plant": "ideal", "duration": 0.1})
    local = runner.execute(keys.expand(sp), scheduler="synchronous", progress=False)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        res = run_sweep(sp, tmp_path, client=client, progress=False, figures=False)
    import pyarrow.parquet as pq
    dist = pq.read_table(res["parquet"]).to_pylist()
    assert len(dist) == len(local) == 12
    for a, b in zip(local, dist, strict=True):
        assert a == b                 # every column, floats compared exactly


def test_unreachable_scheduler_fails_within_seconds():
    """Nothing listens on the discard port: a typed error naming the
    address after the connect timeout (3 s), not a hang."""
    t0 = time.perf_counter()
    with pytest.raises(SchedulerUnreachable, match="tcp://127.0.0.1:9"):
        runner.connect("tcp://127.0.0.1:9")
    assert time.perf_counter() - t0 < 10


def test_random_draws_are_reproducible_and_in_range():
    doc = {"experiments": ["ch5-line", "ch5-quad"], "controllers": ["as", "pid"], "plant": "ideal",
           "seeds": 2, "mode": "random", "draws": 6, "seed": 11,
           "gains": {"as": {"bandwidth": {"log_uniform": [50, 400]}}, "pid": {"bandwidth": [80, 120]}}}
    runs = keys.expand(specs.parse(doc))
    assert runs == keys.expand(specs.parse(doc))
    more = keys.expand(specs.parse(dict(doc, draws=8)))
    assert more[:len(runs)] == runs                      # more draws keep the earlier ones
    for r in runs:
        bw = dict(r.options)["bandwidth"]
        assert (50 <= bw <= 400) if r.controller == "as" else bw in (80, 120)
    assert len({r.key for r in runs}) == len(runs)


def test_grid_covers_every_combination():
    sp = specs.parse({"experiment": "ch5-line", "controllers": ["as", "pid"], "plants": ["ideal"],
                      "gains": {"as": {"bandwidth": [100, 200], "gamma": [0.01, 0.02]}},
                      "seeds": [5, 9], "variations": 2})
    runs = keys.expand(sp)
    assert len(runs) == (4 + 1) * 2 * 2                  # (as: 2×2 gains, pid: 1) × variations × seeds
    assert {r.variation for r in runs} == {0, 1} and {r.replicate for r in runs} == {5, 9}


@pytest.mark.parametrize("doc,match", [
    ({"controllers": ["as"], "seeds": 2, "plant": "ideal"}, "field 'experiments': is required"),
    ({"experiment": "ch5-line", "controllers": [], "seeds": 2, "plant": "ideal"},
     "field 'controllers': is an empty list"),
    ({"experiment": "ch5-line", "controllers": ["as", "nope"], "seeds": 2, "plant": "ideal"},
     "field 'controllers': unknown controller 'nope'"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": 2, "plant": "moon"},
     "field 'plants': unknown plant profile 'moon'"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": 2, "plant": "ideal", "colour": 1},
     "field 'colour': unknown key"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": "4", "plant": "ideal"},
     "field 'seeds': must be an integer >= 1"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": 0, "plant": "ideal"},
     "field 'seeds': must be an integer >= 1"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": [1, 1], "plant": "ideal"},
     "field 'seeds': lists a value twice"),
    ({"experiment": "ch5-line", "experiments": ["ch5-quad"], "controllers": ["as"], "seeds": 2,
      "plant": "ideal"}, "give either 'experiment' or 'experiments'"),
    ({"experiment": 5, "controllers": ["as"], "seeds": 2, "plant": "ideal"},
     "field 'experiment': must be a non-empty string"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": 2, "plant": "ideal", "payload": "yes"},
     "field 'payload': must be true or false"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": 2, "plant": "ideal",
      "gains": {"pid": {"bandwidth": 100}}}, "field 'gains.pid': 'pid' is not one of"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": 2, "plant": "ideal",
      "gains": {"as": {"bandwidth": {"uniform": [1, 2]}}}}, "needs mode: random"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": 2, "plant": "ideal", "mode": "random",
      "draws": 2, "gains": {"as": {"bandwidth": {"uniform": [3, 2]}}}},
     "field 'gains.as.bandwidth.uniform': must be \\[lo, hi\\] with lo < hi"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": 2, "plant": "ideal", "mode": "random"},
     "field 'draws': is required"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": 2, "plant": "ideal", "mode": "line"},
     "field 'mode'"),
    ({"experiment": "ch5-line", "controllers": ["as"], "seeds": 2, "plant": "ideal", "duration": -1},
     "field 'duration'"),
    (["experiment", "ch5-line"], "must be a mapping"),
])
def test_malformed_spec_names_the_field(doc, match):
    with pytest.raises(SweepSpecError, match=match):
        specs.parse(doc)


@pytest.mark.parametrize("doc,match", [
    ({"experiment": "ch9-moon", "controllers": ["as"], "seeds": 2, "plant": "ideal"},
     "field 'experiments': unknown experiment 'ch9-moon'"),
    ({"experiment": "ch4-line", "controllers": ["pid"], "seeds": 2, "plant": "ideal", "payload": True},
     "field 'payloads': experiment 'ch4-line' has no payload variant"),
])
def test_bad_experiment_fails_before_any_run(tmp_path, monkeypatch, doc, match):
    def no_run(*a, **k):
        raise AssertionError("a run was started")
    monkeypatch.setattr(runner, "execute", no_run)
    with pytest.raises(SweepSpecError, match=match):
        run_sweep(specs.parse(doc), tmp_path, progress=False)


def test_cli_bad_input_is_one_line_exit_2(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"experiment": "ch5-line", "controllers": ["as"], "seeds": 2,
                                    "plant": "moon"}))
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "SweepSpecError" in err and "'moon'" in err
    path.write_text("experiment: [unclosed\n")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "not valid YAML" in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "missing.yaml"), "--out", str(tmp_path / "o")]) == 2
    assert "cannot be read" in capsys.readouterr().err


def test_unknown_metric_is_refused_after_the_first_group(tmp_path):
    sp = specs.parse({"experiment": "ch5-line", "controllers": ["pid"], "seeds": 2, "plant": "ideal",
                      "duration": 0.02, "metrics": ["max_joy_mm"]})
    with pytest.raises(SweepSpecError, match="field 'metrics': the runs have no 'max_joy_mm'"):
        run_sweep(sp, tmp_path, scheduler="synchronous", progress=False)


def test_reproduce_statistics_give_claims_with_the_required_fields(tmp_path):
    """The statistics of ``prr-dyn reproduce --quick`` (its repeated runs, on
    two presets here to keep the suite short): every claim has claim, verdict,
    mean_difference, ci95 and runs, per plant."""
    from prr_dyn.thesis import repeated
    comps = [("ch4-line", False, ("sync", "pid")), ("ch5-line", True, ("as", "adaptive", "pid"))]
    st = repeated.run(comps, repeated.QUICK_RUNS, duration=0.02)
    claims = [c.as_dict() for name, pay, ctrls in comps
              for c in st.claims(name, name, pay, ctrls)]
    assert len(claims) == 3 * len(profile_names())
    for c in claims:
        assert set(c) >= {"claim", "verdict", "mean_difference", "ci95", "runs"}
        assert c["verdict"] in ("holds", "fails", "not distinguishable")
        assert c["runs"] == repeated.QUICK_RUNS and c["ci95"][0] <= c["mean_difference"] <= c["ci95"][1]
    with pytest.raises(Exception, match="--runs must be an integer >= 2"):
        repeated.run(comps, 1)


def test_options_that_change_the_law_structure_run_in_their_own_batches():
    """Synchronized control with the feed-forward held over the interval and
    sampled are two law structures (simulate_batch refuses them in one
    batch): the group falls back to one batch per option set, and each
    run's row is the row of a sweep of its option set alone."""
    doc = {"experiment": "ch5-line", "controllers": ["sync"], "seeds": 2, "plant": "ideal",
           "duration": 0.02, "gains": {"sync": {"feedforward": ["hold", "sample"]}}}
    rows = runner.execute(keys.expand(specs.parse(doc)), scheduler="synchronous", progress=False)
    assert len(rows) == 4 and rows[0]["max_joint_error_mm"] != rows[2]["max_joint_error_mm"]
    for ff in ("hold", "sample"):
        alone = dict(doc, gains={"sync": {"feedforward": ff}})
        for r in runner.execute(keys.expand(specs.parse(alone)), scheduler="synchronous",
                                progress=False):
            assert r == next(x for x in rows if x["key"] == r["key"])


def test_a_plant_profile_runs_with_the_gains_tuned_on_it():
    """A lab run without gains uses the gains tuned on the lab plant (as
    `prr-dyn run --plant lab` does): its row equals the row of the same run
    with those gains given explicitly, and differs from the ideal plant's gains."""
    from prr_dyn.thesis.experiments import LAB_TUNED, TUNED_BANDWIDTH
    tuned = LAB_TUNED["pid"]
    doc = {"experiment": "ch5-line", "controllers": ["pid"], "seeds": 1, "plant": "lab",
           "duration": 0.05}
    row = runner.execute(keys.expand(specs.parse(doc)), scheduler="synchronous", progress=False)[0]
    given = dict(doc, gains={"pid": {k: [v] for k, v in tuned.items()}})
    row_given = runner.execute(keys.expand(specs.parse(given)), scheduler="synchronous",
                               progress=False)[0]
    ideal = dict(doc, gains={"pid": {"bandwidth": [TUNED_BANDWIDTH["pid"]]}})
    row_ideal = runner.execute(keys.expand(specs.parse(ideal)), scheduler="synchronous",
                               progress=False)[0]
    assert row["max_joint_error_mm"] == row_given["max_joint_error_mm"]
    assert row["max_joint_error_mm"] != row_ideal["max_joint_error_mm"]
