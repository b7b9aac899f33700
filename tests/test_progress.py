"""prr_dyn.progress off a terminal: plain lines (what, done/total, elapsed),
a line per stage and at least one per interval while a step runs; none on
stdout, nothing from a disabled task."""
from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
import time

from prr_dyn import progress

LINE = re.compile(r"^\[prr-dyn\] (?P<what>[^:,]+)(?:: (?P<done>\d+)(?:/(?P<total>\d+))? \w+)?, "
                  r"(?P<elapsed>\d+) s elapsed(?: \((?P<stage>.*)\))?$")


def _lines(stream):
    out = stream.getvalue().splitlines()
    bad = [s for s in out if not LINE.match(s)]
    assert not bad, bad
    return [LINE.match(s) for s in out]


def test_counted_task_reports_stages_counts_and_end():
    s = io.StringIO()                          # not a terminal
    with progress.bar(3, "demo", unit="run", stream=s, interval=60.0) as b:
        b.set_postfix_str("first")
        b.update(1)                            # inside the interval: no line
        b.set_postfix_str("second")
        b.update(2)
    m = _lines(s)
    assert [x["stage"] for x in m] == ["first", "second", "done"]
    assert [(x["done"], x["total"]) for x in m] == [("0", "3"), ("1", "3"), ("3", "3")]
    assert all(x["what"] == "demo" for x in m)


def test_a_long_silent_step_still_gets_lines():
    """One step that takes 6 intervals: the ticker writes about one line per
    interval (at least 3 of the 6: the ticker wakes every interval/4, and a
    loaded machine may delay it by a few intervals)."""
    s = io.StringIO()
    interval = 0.1
    with progress.activity("long", stream=s, interval=interval) as a:
        a.stage("compiling")
        time.sleep(6 * interval)
    m = _lines(s)
    assert m[0]["stage"] == "compiling" and m[-1]["stage"] == "done"
    assert len(m) - 2 >= 3, s.getvalue()


def test_delay_silences_short_tasks_and_disabled_tasks_print_nothing():
    s = io.StringIO()
    with progress.activity("short", stream=s, delay=30.0) as a:
        a.stage("quick")
    with progress.bar(2, "off", enabled=False, stream=s) as b:
        b.update(2)
        b.set_postfix_str("x")
    with progress.building("lib", 2, stream=s, enabled=False) as k:
        k.file_done("a.c")
    assert s.getvalue() == ""


def test_building_reports_files():
    s = io.StringIO()
    with progress.building("libdemo", 2, stream=s, interval=60.0) as k:
        k.file_done("a.c")
        k.file_done("b.c")
    m = _lines(s)
    assert m[0]["what"] == "building libdemo" and m[0]["stage"] == "a.c"
    assert (m[-1]["done"], m[-1]["total"], m[-1]["stage"]) == ("2", "2", "done")


def test_cli_json_stays_clean_and_the_log_shows_progress(tmp_path):
    """``prr-dyn check --json`` with stderr in a log file: stdout is the JSON
    alone, the log has the check's stage lines (interval shortened)."""
    env = dict(os.environ, PRR_DYN_PROGRESS_INTERVAL="0.05")
    log = tmp_path / "log.txt"
    with open(log, "w") as err:
        proc = subprocess.run([sys.executable, "-m", "prr_dyn.cli", "check", "prr", "--samples", "1",
                               "--json"], stdout=subprocess.PIPE, stderr=err, text=True, env=env,
                              timeout=300)
    assert proc.returncode == 0
    json.loads(proc.stdout)
    lines = log.read_text().splitlines()
    stages = [m["stage"] for m in map(LINE.match, lines) if m and m["what"] == "check"]
    assert "property suite, 1 samples" in stages and stages[-1] == "done", lines


class Terminal(io.StringIO):
    """A stderr that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def test_bar_is_drawn_on_a_terminal_and_silent_when_disabled(monkeypatch):
    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    with progress.bar(3, "demo") as b:
        b.update(3)
    assert "demo: " in term.getvalue() and "/3" in term.getvalue() and "[prr-dyn]" not in term.getvalue()
    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    with progress.bar(3, "demo", enabled=False) as b:
        b.update(3)
    with progress.bar(3, "demo", delay=60.0) as b:      # a short task stays silent
        b.update(3)
    assert term.getvalue() == ""


def test_a_slow_first_compile_shows_its_progress_in_a_log(tmp_path):
    """A compile of more than PROGRESS_DELAY (2 s) prints what it builds, files
    done out of the total and the time elapsed, into a log (stderr not a
    terminal). The compiler is made slow (2.5 s per object, longer than the
    delay) so that a one-function library takes a few seconds."""
    slow = tmp_path / "slow-cc"
    slow.write_text('#!/bin/sh\ncase " $* " in *" -c "*) sleep 2.5;; esac\nexec cc "$@"\n')
    slow.chmod(0o755)
    code = ("import casadi as ca\n"
            "from prr_dyn.model.mechanism import load\n"
            "from prr_dyn.symbolic import build\n"
            "x = ca.SX.sym('x')\n"
            "lib = build.load_library(load('prr'), {'f': ca.Function('f', [x], [2 * x])}, 'demo', 'demo_lib',\n"
            "                         what='a demo library')\n"
            "assert lib.backend == 'compiled' and lib.f(3.0)[0] == 6.0\n")
    env = dict(os.environ, CC=str(slow), PRR_DYN_CACHE=str(tmp_path / "cache"), PRR_DYN_PROGRESS_INTERVAL="60")
    log = tmp_path / "log.txt"
    with open(log, "w") as err:
        subprocess.run([sys.executable, "-c", code], env=env, stderr=err, check=True, timeout=120)
    m = _lines(io.StringIO(log.read_text()))
    assert m and m[0]["what"] == "building a demo library of prr"
    assert m[0]["total"] == "1" and int(m[-1]["elapsed"]) >= 2
    assert (m[-1]["done"], m[-1]["stage"]) == ("1", "done")
    # warm: the same library loads from the cache, silently
    with open(log, "w") as err:
        subprocess.run([sys.executable, "-c", code], env=env, stderr=err, check=True, timeout=120)
    assert not log.read_text().strip()
