"""Random ``prr-dyn`` command lines and input files, for the CLI contract.

The contract (:mod:`prr_dyn.cli`): every command exits 0 on success, 1 when
``check`` ran and a property failed, 2 on bad input with one line
``prr-dyn: error: ...`` (or argparse's usage message) on stderr, and never
with a traceback. A :class:`Case` is one command line and the files it
reads, drawn by hypothesis (:func:`draw`):

* ``check`` on a vendored model (the built-ins and the collection in
  tests/data/example_parallel_robots, with the prr-dyn completion and the
  published YAML side file) at a seed and a sample count, now and then an
  invalid one;
* ``run``, ``tune``, ``sweep`` and ``export`` on the shipped experiment
  files (prr_dyn/experiment_files, their paths shrunk so that a run
  simulates a fraction of a second) and a small sweep spec
  (docs/sweeps.md), each mutated by the YAML operators of
  :mod:`prr_dyn.testing.mutations`, with controller, plant, ``--set`` and
  output options drawn from valid and invalid values.

:func:`run_command` runs one case in the calling process (a child of
:func:`prr_dyn.testing.sandbox.run_payloads`, under its time limit), through
:func:`prr_dyn.cli.dispatch` (the command without the last-resort handler,
so a bug shows as the exception itself), in a fresh working directory
holding the case's files; ``{dir}`` in an argument is that directory. Its
outcome ``kind``: ``ok``, ``typed`` (exit 2, the error's class in
``error``), ``check_failed`` (exit 1 of ``check`` or ``export --check``), or a violation:
``traceback`` (an exception escaped), ``contract`` (another exit status,
or exit 2 without its one line); the sandbox adds ``hang`` (the time
limit) and ``crash``.
"""
from __future__ import annotations

import contextlib
import copy
import functools
import io
import os
import tempfile
import traceback
import warnings
from dataclasses import dataclass
from pathlib import Path

import yaml
from hypothesis import strategies as st

from prr_dyn.testing.mutations import YAML_OPS, Mutation, apply_yaml, draw_distinct
from prr_dyn.testing.sandbox import Outcome

ROOT = Path(__file__).resolve().parents[2]
COLLECTION = ROOT / "tests" / "data" / "example_parallel_robots"
EXPERIMENT_FILES = Path(__file__).resolve().parents[1] / "experiment_files"

#: Outcomes that keep the contract.
ACCEPTABLE = ("ok", "typed", "check_failed")

#: The fuzzed experiment files' paths are this fraction of the shipped ones.
PATH_SCALE = 0.1

#: Simulated seconds of a fuzzed sweep run (the spec's ``duration``).
SHORT_DURATION = 0.1

#: Controllers drawn for run/tune/sweep/export: two valid ones whose
#: compiled loops the fuzzer builds once, and invalid names.
CONTROLLERS = ("pid", "pid", "ct", "nope", "")

#: ``--set`` values: valid options, invalid values and malformed pairs.
SET_VALUES = ("bandwidth=100", "bandwidth=30", "bandwidth=0", "bandwidth=-5", "bandwidth=1e300",
              "bandwidth=NaN", "bandwidth=Infinity", "bandwidth=\"x\"", "bandwidth=[1, 2]",
              "bandwidth=null", "kp=1e5", "nope=1", "bandwidth", "=3", "bandwidth=", "1x=2",
              "gain_inertia=diagonal", "gain_inertia=\"diagonal\"", "theta_bounds=null")

COMMANDS = ("check", "run", "tune", "sweep", "export")

#: Models of ``check`` in quick mode: built-ins the test suite compiles anyway.
QUICK_MODELS = (("prr",), ("five_bar",), ("five_bar_yaml",))

#: Experiment files drawn one time in four (never in quick mode): a run of
#: the Gough-Stewart platform builds its symbolic loop for tens of seconds
#: even when the compiled library is cached.
SLOW_EXPERIMENTS = ("stewart-6dof", "stewart-tuning")

PLANTS = ("ideal", "ideal", "lab", "nope")
VARIATIONS = ("0", "0", "3", "-1", "x")
SEEDS = tuple(str(s) for s in range(10)) + ("-1", "x", "1e3", "99999999999999999999")
SAMPLES = ("1", "2", "5", "5", "20", "0", "-3", "x")

#: Strings a mutated YAML leaf may be set to besides the mutation operators' junk.
YAML_NAMES = ("five_bar", "stewart", "prr", "pid", "ct", "mm", "deg", "m", "x", "z", "rz",
              "platform", "proximal_1", "ideal", "lab", "five-bar-square", "ch5-line", "grid",
              "random", "max_joint_error_mm", "uniform")


@functools.cache
def vendored_models() -> list[tuple[str, ...]]:
    """The model arguments of ``check``/``export``: each built-in name, and
    each collection model with its YAML side file (and its published one
    where prr-dyn ships a completion)."""
    from prr_dyn.model.mechanism import BUILTIN
    out = [(name,) for name in BUILTIN]
    index = yaml.safe_load((COLLECTION / "index.yaml").read_text())
    for entry in index.values():
        for side in dict.fromkeys((entry["yaml"], entry["verbatim_yaml"])):
            out.append((str(COLLECTION / entry["urdf"]), "--yaml", str(COLLECTION / side)))
    return out


@functools.cache
def experiment_bases() -> dict[str, dict]:
    """The shipped experiment files, parsed, each path shrunk to
    :data:`PATH_SCALE` of its size about its first vertex and without
    dwells, so that a run simulates a fraction of a second."""
    out = {}
    for path in sorted(EXPERIMENT_FILES.glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        first = data["vertices"][0]
        data["vertices"] = [[a + PATH_SCALE * (b - a) for a, b in zip(first, v, strict=True)]
                            for v in data["vertices"]]
        data["dwell"] = 0.0
        out[path.stem] = data
    return out


#: The sweep spec every fuzzed sweep starts from (docs/sweeps.md's smallest
#: spec on the short experiment file ``exp.yaml`` beside it).
SWEEP_BASE = {"experiment": "exp.yaml", "controllers": ["pid"], "seeds": 1, "plant": "ideal",
              "duration": SHORT_DURATION}


@dataclass(frozen=True)
class Case:
    """One command line (``{dir}`` = the case's directory) and its files
    (name, text), plus what was mutated."""
    argv: tuple
    files: tuple = ()
    label: str = ""

    @property
    def command(self) -> str:
        """The shell command (the files' directory shown as ``{dir}``)."""
        return "prr-dyn " + " ".join(_quote(a) for a in self.argv)

    def as_dict(self) -> dict:
        return {"argv": list(self.argv), "files": dict(self.files), "label": self.label}


def _quote(arg: str) -> str:
    import shlex
    return shlex.quote(arg)


# -- strategies -------------------------------------------------------------------
def _mutated(base: dict, mutations: list) -> tuple[str, str]:
    """(YAML text, labels) of ``base`` after the YAML ``mutations``."""
    data, labels = copy.deepcopy(base), []
    for m in mutations:
        data, label = apply_yaml(data, m, list(YAML_NAMES))
        labels.append(label)
    return yaml.safe_dump(data, default_flow_style=None), "; ".join(labels)


def yaml_mutations(max_size: int = 2) -> st.SearchStrategy:
    index = st.integers(0, 2 ** 16)
    return st.lists(st.builds(Mutation, st.sampled_from(YAML_OPS), index, index), max_size=max_size)


def check_cases(quick: bool = False) -> st.SearchStrategy:
    models = QUICK_MODELS if quick else vendored_models()
    return st.builds(lambda model, samples, seed, js: Case(
        ("check", *model, "--samples", samples, "--seed", seed) + (("--json",) if js else ())),
        st.sampled_from(models), st.sampled_from(SAMPLES), st.sampled_from(SEEDS), st.booleans())


@st.composite
def experiment_file(draw, quick: bool = False) -> tuple[tuple, str]:
    """(files, label) of a mutated experiment file ``exp.yaml``."""
    bases = experiment_bases()
    slow = not quick and draw(st.integers(0, 3)) == 0
    name = draw(st.sampled_from([n for n in sorted(bases) if (n in SLOW_EXPERIMENTS) == slow]))
    text, label = _mutated(bases[name], draw(yaml_mutations()))
    return (("exp.yaml", text),), f"{name}: {label or 'unmutated'}"


@st.composite
def run_cases(draw, quick: bool = False) -> Case:
    files, label = draw(experiment_file(quick))
    argv = ["run", "{dir}/exp.yaml", "--controller", draw(st.sampled_from(CONTROLLERS)),
            "--out", draw(st.sampled_from(("{dir}/out", "{dir}/out", "{dir}/exp.yaml"))), "--json"]
    for value in draw(st.lists(st.sampled_from(SET_VALUES), max_size=2)):
        argv += ["--set", value]
    if draw(st.integers(0, 3)) == 0:
        argv += ["--plant", draw(st.sampled_from(PLANTS)),
                 "--plant-variation", draw(st.sampled_from(VARIATIONS))]
    if draw(st.integers(0, 5)) == 0:
        argv.append("--payload")
    return Case(tuple(argv), files, label)


@st.composite
def tune_cases(draw, quick: bool = False) -> Case:
    files, label = draw(experiment_file(quick))
    argv = ["tune", "{dir}/exp.yaml", "--quick", "--json", "--controllers",
            *draw(st.lists(st.sampled_from(CONTROLLERS), min_size=1, max_size=2))]
    if draw(st.integers(0, 3)) == 0:
        argv += ["--plant", draw(st.sampled_from(PLANTS)),
                 "--plant-variation", draw(st.sampled_from(VARIATIONS))]
    return Case(tuple(argv), files, label)


@st.composite
def sweep_cases(draw, quick: bool = False) -> Case:
    exp_files, exp_label = draw(experiment_file(quick))
    spec, label = _mutated(SWEEP_BASE, draw(yaml_mutations(3)))
    scheduler = draw(st.sampled_from(("synchronous",) if quick else (
        "synchronous", "synchronous", "synchronous", None, "tcp://127.0.0.1:9", "nowhere")))
    argv = ("sweep", "{dir}/spec.yaml", "--out", "{dir}/out", "--json") + (
        ("--scheduler", scheduler) if scheduler else ())
    return Case(argv, exp_files + (("spec.yaml", spec),), f"spec: {label or 'unmutated'}; {exp_label}")


@st.composite
def export_cases(draw, quick: bool = False) -> Case:
    model = draw(st.sampled_from((("prr",), ("five_bar",), ("five_bar_yaml",), ("delta",),
                                  ("{dir}/nope.urdf",), ("five_bar", "--yaml", "{dir}/exp.yaml"))))
    kind = draw(st.sampled_from((0, 3) if quick else (0, 1, 2, 3)))
    files = ()
    if len(model) == 3:
        files, _ = draw(experiment_file())               # an experiment file is no side file
    if kind == 0:
        argv = ("export", *model, "--mjcf", draw(st.sampled_from(("{dir}/m.xml", "{dir}"))))
    elif kind == 1:
        argv = ("export", *model, "--out", draw(st.sampled_from(("{dir}/c", "{dir}/c"))))
    elif kind == 2:
        argv = ("export", *model, "--controller", draw(st.sampled_from(CONTROLLERS)), "--out", "{dir}/c",
                "--samples", draw(st.sampled_from(("50", "1", "x"))))
        if len(model) == 1 and draw(st.booleans()):      # the run of a mutated experiment file, --set
            files, _ = draw(experiment_file())
            argv += ("--experiment", "{dir}/exp.yaml")
            for value in draw(st.lists(st.sampled_from(SET_VALUES), max_size=2)):
                argv += ("--set", value)
    else:
        argv = ("export", *model) + draw(st.sampled_from((("--check",), ("--compile",), ("--samples", "5"),
                                                          ("--experiment", "ch5-line"))))
    return Case(argv, files)


def cases(commands=COMMANDS, quick: bool = False) -> st.SearchStrategy:
    """A :class:`Case` of one of ``commands``; ``quick``: only what a test
    can afford (:data:`QUICK_MODELS`, no :data:`SLOW_EXPERIMENTS`, sweeps
    in-process, no C code generation)."""
    table = {"check": check_cases, "run": run_cases, "tune": tune_cases, "sweep": sweep_cases,
             "export": export_cases}
    return st.one_of(*[table[c](quick) for c in commands])


def draw(n: int, seed: int = 0, commands=COMMANDS, quick: bool = False) -> list:
    """``n`` distinct cases (reproducible for a given ``seed``; see :func:`cases`)."""
    return draw_distinct(cases(commands, quick), n, seed)


# -- one case ----------------------------------------------------------------------
def run_command(case: dict) -> Outcome:
    """Run one case (:meth:`Case.as_dict`) through :func:`prr_dyn.cli.dispatch`
    in a fresh directory; the outcome of the module docstring."""
    from prr_dyn import cli

    out, err = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        for name, text in case["files"].items():
            (Path(tmp) / name).write_text(text)
        argv = [a.replace("{dir}", tmp) for a in case["argv"]]
        os.chdir(tmp)
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
                    warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    status = cli.dispatch(argv)
                except SystemExit as exc:            # argparse
                    status = exc.code
        except Exception as exc:                     # the violation the fuzzer looks for
            return Outcome("traceback", type(exc).__name__, str(exc)[:500],
                           traceback.format_exc(limit=-8))
        finally:
            os.chdir(cwd)
    return classify(case["argv"], status, err.getvalue())


def classify(argv, status, stderr: str) -> Outcome:
    """The outcome of the command ``argv`` that returned ``status`` with ``stderr``."""
    lines = [line for line in stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("prr-dyn") and ": error: " in line]
    if status == 0:
        return Outcome("ok")
    if status == 1 and (argv[0] == "check" or argv[0] == "export" and "--check" in argv):
        return Outcome("check_failed")
    if status == 2 and len(errors) == 1 and lines[-1] == errors[0]:
        head = errors[0].split(": error: ", 1)[1]
        kind = head.split(":", 1)[0] if errors[0].startswith("prr-dyn: error: ") else "usage"
        return Outcome("typed", kind, errors[0])
    return Outcome("contract", f"exit {status}", "; ".join(lines[-3:]))
