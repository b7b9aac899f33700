#!/usr/bin/env python3
"""Write docs/performance.md from the JSON the benchmark scripts print.

    python scripts/performance_report.py [--out docs/performance.md] [--models prr five_bar delta stewart]
        [--export-models prr stewart]
    python scripts/performance_report.py SAVED.json [SAVED.json ...] [--out FILE]

Without files, it runs the benchmarks itself, one after the other, each as a
child process with ``--json`` (stdout: the JSON; stderr passes through):

* ``python scripts/bench_loop.py MODEL --json`` for every model of
  ``--models`` (the closed loop, compiled against the Python loop);
* ``python scripts/bench_anchors.py MODELS --json`` (the plant step against
  MuJoCo and Pinocchio's C++, every model in one process);
* ``python scripts/bench_export.py MODEL --json`` for every model of
  ``--export-models`` (model queries: Pinocchio, CasADi VM, compiled; cold build);
* ``python scripts/bench_model.py --json`` (``mech.state`` and the dynamics
  functions from Python, compiled against Pinocchio back end).

``--save DIR`` also keeps each benchmark's JSON in DIR, wrapped with its
command, wall time and load averages (``{"command", "wall_s",
"load_before", "load_after", "data"}``), to render again later from the
files; such a wrapper is read back as it was measured.

With files, it reads saved JSON instead (the output of those commands) and
recognises each by its keys; a file it does not recognise (e.g. from
``bench_anchors.py``) is rendered as a table of its numeric leaves, so a
new benchmark needs no change here.

The page records the machine (CPU model, cores, load average before and
after each benchmark, Python, package versions) and the command behind
every table. Timings on a shared machine vary by about 2x: compare numbers
only at similar load.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import platform
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("prr-dyn", "pin", "casadi", "numpy", "scipy", "mujoco", "dask")


# -------------------------------------------------------------------- machine
def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else ``platform``)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def load_average() -> tuple[float, float, float] | None:
    """The 1, 5 and 15 min load averages, or None where the OS has none."""
    try:
        return os.getloadavg()
    except OSError:
        return None


def machine() -> dict:
    """What the numbers were measured on."""
    versions = {}
    for p in PACKAGES:
        try:
            versions[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            versions[p] = "not installed"
    return {"cpu": cpu_model(), "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform(), "packages": versions,
            "date_utc": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")}


# ------------------------------------------------------------------ benchmarks
def commands(models: list[str], export_models: list[str] | None = None) -> list[list[str]]:
    """The benchmark command lines, relative to the repository root: the
    closed loop of every model, the anchors of all of them in one process,
    the model queries of ``export_models`` (default: ``models``) and the
    Python-side dynamics."""
    cmds = [["python", "scripts/bench_loop.py", m, "--json"] for m in models]
    if (ROOT / "scripts" / "bench_anchors.py").exists():
        cmds.append(["python", "scripts/bench_anchors.py", *models, "--json"])
    cmds += [["python", "scripts/bench_export.py", m, "--json"] for m in (export_models or models)]
    cmds.append(["python", "scripts/bench_model.py", "--json"])
    return cmds


def run_benchmark(cmd: list[str]) -> dict:
    """Run one benchmark; its JSON with the command, wall time and load."""
    before = load_average()
    t0 = time.perf_counter()
    argv = [sys.executable] + cmd[1:] if cmd[0] == "python" else cmd
    print(f"performance_report: {' '.join(cmd)}", file=sys.stderr, flush=True)
    out = subprocess.run(argv, cwd=ROOT, stdout=subprocess.PIPE, text=True, check=False)
    if out.returncode != 0:
        raise SystemExit(f"performance_report: {' '.join(cmd)} exited with status {out.returncode}")
    return {"command": " ".join(cmd), "data": json.loads(out.stdout), "wall_s": time.perf_counter() - t0,
            "load_before": before, "load_after": load_average()}


def kind(data) -> str:
    """Which benchmark printed ``data``: ``loop``, ``export``, ``model`` or ``other``."""
    if not isinstance(data, dict):
        return "other"
    if data and all(isinstance(v, dict) and {"compiled", "pinocchio"} <= set(v) for v in data.values()):
        return "model"
    if "controllers" in data and "goals" in data:
        return "loop"
    if "context" in data and "build" in data:
        return "export"
    return "other"


def command_for(data: dict, path: str) -> str:
    """The command that prints a saved file's JSON (as far as its keys say)."""
    k = kind(data)
    if k == "loop":
        return f"python scripts/bench_loop.py {data.get('model', 'prr')} --json"
    if k == "export":
        return f"python scripts/bench_export.py {data['context'].get('model', 'prr')} --json"
    if k == "model":
        return "python scripts/bench_model.py --json"
    return f"(saved JSON: {Path(path).name})"


# ------------------------------------------------------------------- rendering
def _f(x, digits: int = 3) -> str:
    if x is None:
        return "–"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        return f"{x:.{digits}g}"
    return str(x)


def _load(la) -> str:
    if la is None:
        return "not recorded"
    if len(la) == 1:
        return f"{la[0]:.2f} (1 min, as the benchmark recorded it)"
    return " / ".join(f"{v:.2f}" for v in la)


def _table(head: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(_f(c) if not isinstance(c, str) else c for c in r) + " |" for r in rows]
    return out


def render_loop(d: dict) -> list[str]:
    """The closed-loop benchmark's section."""
    lines = [f"Model `{d['model']}`, loop and step libraries compiled with: {d.get('flags')}. "
             f"Plant step alone: {_f(d['plant_step_us'])} µs CPU. "
             "RTF: simulated time over CPU (or wall) time; µs: CPU per 1 kHz sample.", ""]
    rows = [[r["controller"], r["experiment"], r["compiled_cpu_us_per_sample"],
             r["compiled_cpu_real_time_factor"], r["compiled_real_time_factor"],
             r["python_cpu_us_per_sample"], r["python_cpu_real_time_factor"], r["law_us"],
             r["law_in_motion_us"], r["plant_step_us"], r["sample_over_plant_step"]]
            for r in d["controllers"]]
    lines += _table(["controller", "path", "compiled µs", "compiled RTF (CPU)", "compiled RTF (wall)",
                     "Python µs", "Python RTF (CPU)", "law µs (rest)", "law µs (moving)", "step µs",
                     "sample / step"], rows)
    b = d.get("batch")
    if b:
        lines += ["", f"Batch: {b['runs']} runs of {b['experiment']} under `{b['controller']}` "
                  f"(`simulate_batch`, {b['threads']} threads): {_f(b['wall_total_s'])} s wall, "
                  f"{_f(b['cpu_loops_s'])} s CPU in the compiled loops + {_f(b['cpu_python_s'])} s Python; "
                  f"{_f(b['runs_per_s'])} runs/s."]
    lines += ["", "Goals (the benchmark's own; `limit`: law in motion + plant step alone, "
              "which no change around them can pass):", ""]
    lines += _table(["goal", "target", "measured", "limit", "met"],
                    [[k, g["goal"], g.get("measured"), g.get("limit"), g.get("met")]
                     for k, g in d["goals"].items()])
    return lines


NAMES = ("closure", "hcg", "Y", "Y_slotine_li", "forward_dynamics")


def render_export(d: dict) -> list[str]:
    """The model-query benchmark's section."""
    c, bd = d["context"], d["build"]
    lines = [f"Model `{c['model']}` (n = {c['n']}, nv = {c['nv']}, {c['n_pi']} inertial parameters), "
             f"back end {c['backend']}, compiler {c['compiler']}, {c['jobs']} compile jobs. "
             "Median µs per call.", ""]
    rows = [[n, d[n]["pinocchio_us"], d[n]["casadi_vm_us"], d[n]["compiled_us"], d[n]["compiled_call_us"],
             d[n]["speedup_vs_pinocchio"], f"{d[n]['max_rel_diff']:.1e}"] for n in NAMES if n in d]
    lines += _table(["query", "Pinocchio µs", "CasADi VM µs", "compiled µs", "compiled + copies µs",
                     "speed-up", "max rel. diff"], rows)
    ml, sl = bd["model_library"], bd["step_library"]
    lines += ["", f"Cold build (fresh cache): load {_f(bd['load_s'])} s, symbolic functions "
              f"{_f(bd['symbolic_s'])} s, model library {_f(ml['wall_s'])} s wall "
              f"({_f(ml['compiler_cpu_s'])} s compiler CPU), step library {_f(sl['wall_s'])} s wall "
              f"({_f(sl['compiler_cpu_s'])} s compiler CPU).",
              f"Y over {d['batch']['states']} states in one `Function.map` call: "
              f"{_f(d['batch']['median_s'])} s."]
    return lines


def render_model(d: dict) -> list[str]:
    """The Python-side query benchmark's section (µs per call, each back end)."""
    lines = ["µs per call from Python; `state` solves the closure from the neutral configuration, "
             "`state_warm` from the solved one.", ""]
    rows = []
    for model, r in d.items():
        for q in r["compiled"]:
            rows.append([model, q, r["compiled"][q], r["pinocchio"].get(q),
                         r["pinocchio"][q] / r["compiled"][q] if q in r["pinocchio"] else None])
    return lines + _table(["model", "query", "compiled µs", "Pinocchio µs", "ratio"], rows)


def _leaves(x, prefix=""):
    if isinstance(x, dict):
        for k, v in x.items():
            yield from _leaves(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _leaves(v, f"{prefix}[{i}]")
    else:
        yield prefix, x


def render_other(d) -> list[str]:
    """Any other benchmark's JSON: its leaves, one row each."""
    return _table(["name", "value"], [[k, v if isinstance(v, (int, float, bool)) or v is None else str(v)]
                                      for k, v in _leaves(d)])


RENDER = {"loop": ("Closed loop", render_loop), "export": ("Model queries and compilation", render_export),
          "model": ("Dynamics queries from Python", render_model), "other": ("Other benchmark", render_other)}


def render(results: list[dict], mach: dict, ran_here: bool) -> str:
    """The whole page, from the benchmark results and the machine record."""
    p = mach["packages"]
    lines = ["# Performance", "",
             "Written by `python scripts/performance_report.py` from the JSON the benchmark scripts "
             "print; do not edit by hand. Rerun it to measure your machine.", "",
             "## Machine", "",
             f"- CPU: {mach['cpu']}, {mach['cores']} cores",
             f"- Python {mach['python']} on {mach['platform']}",
             "- packages: " + ", ".join(f"{k} {v}" for k, v in p.items()),
             f"- written {mach['date_utc']}"
             + ("" if ran_here else " from saved JSON (machine fields: the machine that wrote the page)"),
             "- load average (1 / 5 / 15 min) before and after each benchmark: in its section. "
             "It counts the other jobs on the machine; above the core count they compete with "
             "the benchmark for the cores, and its times are longer than on an idle machine."]
    loads = [la[0] for r in results for la in (r.get("load_before"), r.get("load_after")) if la]
    if loads and mach["cores"]:
        lo, hi = min(loads), max(loads)
        lines.append(f"- this page: 1-min load average {lo:.1f} to {hi:.1f} on {mach['cores']} cores"
                     + (f", up to {hi / mach['cores']:.1f} jobs per core: a shared, busy machine"
                        if hi > mach["cores"] else ""))
    lines.append("")
    for r in results:
        title, fn = RENDER[kind(r["data"])]
        d = r["data"] if isinstance(r["data"], dict) else {}
        model = d.get("model") or (d.get("context") or {}).get("model")
        lines += [f"## {title}" + (f": `{model}`" if model else ""), "",
                  f"Command: `{r['command']}`"
                  + (f" ({_f(r['wall_s'])} s wall)" if r.get("wall_s") is not None else "") + ". "
                  f"Load average before: {_load(r.get('load_before'))}; after: {_load(r.get('load_after'))}.",
                  ""]
        lines += fn(r["data"]) + [""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("saved", nargs="*", help="saved JSON files of the benchmark scripts (default: run them)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "performance.md"))
    ap.add_argument("--models", nargs="+", default=["prr", "five_bar", "delta", "stewart"],
                    help="models of the closed-loop and anchor benchmarks")
    ap.add_argument("--export-models", nargs="+", default=["prr", "stewart"],
                    help="models of the model-query benchmark (bench_export: cold builds included)")
    ap.add_argument("--save", default=None, help="directory to keep each benchmark's JSON in")
    args = ap.parse_args(argv)
    if args.saved:
        results = []
        for f in args.saved:
            data = json.loads(Path(f).read_text())
            if isinstance(data, dict) and {"command", "data"} <= set(data):    # written by --save
                results.append(data)
                continue
            # bench_loop records its own load average; the others do not
            la = data.get("load_average_1min") if isinstance(data, dict) else None
            results.append({"command": command_for(data, f) if isinstance(data, dict) else f, "data": data,
                            "wall_s": None, "load_before": None if la is None else (la,),
                            "load_after": None})
    else:
        results = [run_benchmark(c) for c in commands(args.models, args.export_models)]
        if args.save:
            Path(args.save).mkdir(parents=True, exist_ok=True)
            for k, r in enumerate(results):
                name = Path(r["command"].split()[1]).stem + "".join(f"_{a}" for a in r["command"].split()[2:-1])
                (Path(args.save) / f"{k:02d}_{name}.json").write_text(json.dumps(r, indent=2))
    Path(args.out).write_text(render(results, machine(), ran_here=not args.saved))
    print(f"performance_report: wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
