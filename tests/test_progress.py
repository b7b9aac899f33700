"""The progress bars of the long commands (prr_dyn.progress): on stderr,
only on a terminal, never when the caller disables them (``--json``)."""
from __future__ import annotations

import io
import sys

from prr_dyn.progress import bar


class Terminal(io.StringIO):
    """A stderr that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def run_bar(**kw) -> None:
    with bar(3, "demo", **kw) as b:
        for _ in range(3):
            b.update(1)


def test_bar_is_drawn_on_a_terminal(monkeypatch):
    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    run_bar()
    assert "demo: " in term.getvalue() and "/3" in term.getvalue()


def test_bar_is_silent_when_disabled_even_on_a_terminal(monkeypatch):
    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    run_bar(enabled=False)
    assert term.getvalue() == ""


def test_bar_is_silent_when_stderr_is_not_a_terminal(monkeypatch):
    pipe = io.StringIO()
    monkeypatch.setattr(sys, "stderr", pipe)
    run_bar()
    assert pipe.getvalue() == ""


def test_delay_keeps_short_tasks_silent(monkeypatch):
    term = Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    run_bar(delay=60.0)
    assert term.getvalue() == ""
