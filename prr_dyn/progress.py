"""Progress of the long commands: the one progress module of prr-dyn.

Everything goes to stderr, so stdout stays clean for ``--json`` and pipes.

* On a terminal: a tqdm bar (:func:`bar`), as it always was.
* When stderr is not a terminal (a log file, CI, a pipe): plain lines,
  ``[prr-dyn] WHAT: DONE/TOTAL UNITs, ELAPSED s elapsed (STAGE)``: one when
  the task's stage changes, at least one every :data:`INTERVAL` seconds
  while it runs (from a background ticker, so even one step that takes
  minutes, a compile or one long run, is not silent), and a last one,
  ``(done)``, if it printed any; nothing before its ``delay`` is over.

Three entry points:

* :func:`bar` ``(total, desc)``: a counted task (runs, grid points,
  samples); ``update(k)``, ``set_postfix_str(stage)``, ``close()`` or use as
  a context manager;
* :func:`activity` ``(desc)``: an uncounted task with stages
  (``stage("loading")``), e.g. ``prr-dyn check``;
* :func:`building` ``(what, files)``: a compile, ``file_done()`` per
  finished file: "building X, k/n files, elapsed" (for a compile hook).

Tasks nest: the ticker reports the innermost open task only. ``enabled=False``
silences a task (a caller that reports progress its own way).
"""
from __future__ import annotations

import os
import sys
import threading
import time

__all__ = ["INTERVAL", "PREFIX", "bar", "activity", "building", "LineProgress"]

#: Longest silence (s) of an open task when stderr is not a terminal
#: (``$PRR_DYN_PROGRESS_INTERVAL`` if set).
INTERVAL = float(os.environ.get("PRR_DYN_PROGRESS_INTERVAL", "10"))
#: Start of every progress line (to find them in a log).
PREFIX = "[prr-dyn]"

_lock = threading.RLock()
_open: list = []                 # open line tasks, innermost last
_ticker_running = False
_wake = threading.Event()


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):     # no isatty, or a closed stream
        return False


class LineProgress:
    """A task reported as plain lines on ``stream`` (module docstring).

    Parameters
    ----------
    total : int or None
        Number of steps, None for an uncounted task.
    desc : str
        What the task is (the line's first word).
    unit : str
        Name of one step (``run``, ``sample``, ``file``).
    delay : float
        Seconds (wall) before the first line: shorter tasks print nothing.
    interval : float
        Longest silence (s) while the task is open.
    stream : file
        Where the lines go (default ``sys.stderr`` at creation).
    """

    def __init__(self, total, desc: str, *, unit: str = "it", delay: float = 0.0,
                 interval: float | None = None, stream=None):
        self.total, self.desc, self.unit = total, desc, unit
        self.delay = float(delay)
        self.interval = INTERVAL if interval is None else float(interval)
        self.stream = sys.stderr if stream is None else stream
        self.n = 0
        self.stage_name = ""
        self.t0 = time.monotonic()
        self.last = None                 # monotonic time of the last line, None: none yet
        self.closed = False
        with _lock:
            _open.append(self)
        _ensure_ticker()

    # -- the tqdm subset the callers use
    def update(self, k: int = 1) -> None:
        """Count ``k`` more steps done (a line only if the interval is over)."""
        with _lock:                      # the ticker thread reads n and last
            self.n += k
            self._maybe_emit(force=False)

    def set_postfix_str(self, s: str = "", refresh: bool = True) -> None:
        """Enter stage ``s``: one line per stage."""
        s = str(s)
        with _lock:                      # else the ticker may print the new stage too
            if s != self.stage_name:
                self.stage_name = s
                self._maybe_emit(force=True)

    def set_description(self, desc: str = "", refresh: bool = True) -> None:
        self.desc = desc

    def close(self, final: bool = True) -> None:
        """End the task: a last line "(done)" if it printed any and ``final``."""
        if self.closed:
            return
        if self.last is not None and final:
            self.emit(done=True)
        self.closed = True
        with _lock:
            if self in _open:
                _open.remove(self)

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        self.close(final=exc_type is None)       # an error says so itself: no "(done)"
        return False

    # -- lines
    def line(self, done: bool = False) -> str:
        """The task's status line."""
        el = time.monotonic() - self.t0
        count = (f": {self.n}/{self.total} {self.unit}s" if self.total is not None else
                 (f": {self.n} {self.unit}s" if self.n else ""))
        stage = "done" if done else self.stage_name
        return f"{PREFIX} {self.desc}{count}, {el:.0f} s elapsed" + (f" ({stage})" if stage else "")

    def emit(self, done: bool = False) -> None:
        with _lock:
            try:
                print(self.line(done), file=self.stream, flush=True)
            except (ValueError, OSError):    # the stream went away: stay silent, never fail the work
                pass
            self.last = time.monotonic()

    def _maybe_emit(self, force: bool) -> None:
        if self.closed:
            return
        now = time.monotonic()
        if now - self.t0 < self.delay:
            return
        if force or self.last is None or now - self.last >= self.interval:
            self.emit()

    def _tick(self) -> None:
        """The ticker's call: a line if the task has been silent for the
        interval, or if its delay is over and a stage has not been shown."""
        now = time.monotonic()
        if self.closed or now - self.t0 < self.delay:
            return
        if (self.last is None and self.stage_name) or \
                now - (self.last if self.last is not None else self.t0) >= self.interval:
            self.emit()


class Activity(LineProgress):
    """An uncounted task with stages (:func:`activity`)."""

    def stage(self, s: str) -> None:            # noqa: D102  (LineProgress.set_postfix_str)
        self.set_postfix_str(s)


def _ensure_ticker() -> None:
    global _ticker_running
    with _lock:
        if _ticker_running:
            _wake.set()
            return
        _ticker_running = True
        threading.Thread(target=_tick_loop, name="prr-dyn-progress", daemon=True).start()


def _tick_loop() -> None:
    global _ticker_running
    while True:
        with _lock:
            if not _open:
                _ticker_running = False
                return
            top = _open[-1]
            wait = min(t.interval for t in _open)
            top._tick()
        _wake.wait(min(max(wait / 4, 0.05), 1.0))
        _wake.clear()


class _Silent:
    """A disabled task: accepts the calls, prints nothing."""
    n = 0

    def update(self, k=1):
        self.n += k

    def set_postfix_str(self, s="", refresh=True):
        pass

    def stage(self, s):
        pass

    def set_description(self, desc="", refresh=True):
        pass

    def file_done(self, name=""):
        self.n += 1

    def close(self):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def bar(total: int | None, desc: str, *, enabled: bool = True, delay: float = 0.0, unit: str = "it",
        stream=None, interval: float | None = None):
    """Progress of a counted task on stderr (module docstring).

    Parameters
    ----------
    total : int or None
        Number of steps.
    desc : str
        What the task is.
    enabled : bool
        False: report nothing.
    delay : float
        Seconds (wall) of silence at the start: short tasks stay silent.
    unit : str
        Name of one step.
    stream : file, optional
        Where to write (default ``sys.stderr``); a terminal gets a tqdm bar,
        anything else :class:`LineProgress` lines.
    interval : float, optional
        Longest silence (s) of the line form (default :data:`INTERVAL`).

    Returns
    -------
    object
        A tqdm bar or a :class:`LineProgress` (``update``, ``set_postfix_str``,
        ``close``, context manager).
    """
    stream = sys.stderr if stream is None else stream
    if not enabled:
        return _Silent()
    if _is_terminal(stream):
        from tqdm import tqdm
        return tqdm(total=total, desc=desc, file=stream, delay=delay, unit=unit, leave=False,
                    dynamic_ncols=True)
    return LineProgress(total, desc, unit=unit, delay=delay, interval=interval, stream=stream)


def activity(desc: str, *, enabled: bool = True, delay: float = 0.0, stream=None,
             interval: float | None = None):
    """Progress of an uncounted task with stages (``stage("loading")``).

    On a terminal it prints nothing; elsewhere, a line per stage and one at
    least every ``interval`` s (:class:`LineProgress`).

    Parameters
    ----------
    desc : str
        What the task is.
    enabled : bool
        False: report nothing.
    delay : float
        Seconds (wall) of silence at the start: short tasks stay silent.
    stream : file, optional
        Where to write (default ``sys.stderr``).
    interval : float, optional
        Longest silence (s) (default :data:`INTERVAL`).

    Returns
    -------
    object
        ``stage(str)``, ``close()``; a context manager.
    """
    stream = sys.stderr if stream is None else stream
    if not enabled or _is_terminal(stream):
        return _Silent()
    return Activity(None, desc, unit="step", delay=delay, interval=interval, stream=stream)


class _Building:
    """A compile reported per finished file (:func:`building`)."""

    def __init__(self, inner):
        self.inner = inner

    def file_done(self, name: str = "") -> None:
        """One more file compiled (``name``: the stage shown)."""
        if name:
            self.inner.set_postfix_str(name)
        self.inner.update(1)

    def stage(self, name: str) -> None:
        """What the build does now (before or between files: "deriving", "linking")."""
        self.inner.set_postfix_str(name)

    def close(self) -> None:
        self.inner.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def building(what: str, files: int, *, enabled: bool = True, delay: float = 0.0, stream=None,
             interval: float | None = None):
    """Progress of a build: "building WHAT: k/n files, elapsed".

    Parameters
    ----------
    what : str
        What is built (e.g. a library's name).
    files : int
        Number of files to compile.
    enabled, delay, stream, interval
        As :func:`bar`.

    Returns
    -------
    object
        ``file_done(name="")`` after each file, ``stage(name)``, ``close()``;
        a context manager.
    """
    return _Building(bar(files, f"building {what}", enabled=enabled, delay=delay, unit="file",
                         stream=stream, interval=interval))
