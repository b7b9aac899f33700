"""Progress bars of the long commands (``prr-dyn run``, ``prr-dyn reproduce``,
the tuning script): one policy, on tqdm.

A bar is written to stderr, so stdout stays clean for ``--json`` and for
pipes. It is silent when the caller says so (``enabled=False``, e.g. with
``--json``) and when stderr is not a terminal (tqdm's ``disable=None``), so
logs, CI and the test suite never see carriage returns.
"""
from __future__ import annotations

import sys


def bar(total: int, desc: str, *, enabled: bool = True, delay: float = 0.0, unit: str = "it"):
    """A ``tqdm`` progress bar over ``total`` steps on stderr.

    ``enabled=False`` disables it; otherwise it shows only on a terminal.
    ``delay`` (s): show nothing until the task has run that long (short runs
    stay silent). Use as a context manager or call ``close()``."""
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, file=sys.stderr, disable=None if enabled else True,
                delay=delay, unit=unit, leave=False, dynamic_ncols=True)
