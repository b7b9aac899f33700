"""Running the runs of a sweep on Dask.

:func:`execute` splits the runs (:func:`prr_dyn.sweep.keys.expand`) into
groups of one experiment and one controller, each at most
:data:`GROUP_SIZE` runs, and maps :func:`prr_dyn.sweep.execute.run_group`
over them:

* by default on a ``distributed.LocalCluster`` in this process (one worker,
  one task at a time, each batch on every CPU: nothing to set up, the
  compiled libraries loaded once);
* with ``scheduler="tcp://host:port"`` on a running Dask cluster, each
  task's batch on one thread (the cluster's workers are the parallelism);
  the connection must succeed within :data:`CONNECT_TIMEOUT_S` or
  :class:`~prr_dyn.errors.SchedulerUnreachable` is raised;
* with ``client=`` on an existing ``distributed.Client`` (e.g. of a
  ``LocalCluster(n_workers=2)``);
* with ``scheduler="synchronous"`` in this process without Dask (a
  debugging aid, and the reference the distributed result equals).

The rows come back in the order of the runs whatever the order of
completion; every number of a run derives from its key
(:mod:`prr_dyn.sweep.keys`), so all four give the same table bit for bit.
A progress bar (:func:`prr_dyn.progress.bar`) counts finished runs.
"""
from __future__ import annotations

import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from prr_dyn.errors import InputValueError, SchedulerUnreachable
from prr_dyn.progress import bar as progress_bar

if TYPE_CHECKING:
    from distributed import Client, LocalCluster

    from prr_dyn.sweep.keys import RunSpec

__all__ = ["execute", "groups", "connect", "GROUP_SIZE", "CONNECT_TIMEOUT_S"]

#: Largest group (runs per task): large enough for the batch's threads,
#: small enough to spread a sweep over a cluster's workers.
GROUP_SIZE = 64
#: Seconds to wait for a scheduler before giving up.
CONNECT_TIMEOUT_S = 3


def groups(runs: list[RunSpec], size: int = GROUP_SIZE) -> list[list[int]]:
    """Lists of indices into ``runs``: runs of one (experiment, controller,
    duration) in their order, cut into pieces of at most ``size``."""
    by: dict[tuple, list[int]] = {}
    for i, r in enumerate(runs):
        by.setdefault((r.experiment, r.controller, r.duration), []).append(i)
    return [idx[k:k + size] for idx in by.values() for k in range(0, len(idx), size)]


def connect(address: str | None) -> Client:
    """A ``distributed.Client`` of the scheduler at ``address``
    ("tcp://host:port" or "host:port"), or :class:`SchedulerUnreachable`
    after :data:`CONNECT_TIMEOUT_S` s."""
    from distributed import Client
    if not isinstance(address, str) or not address.strip():
        raise InputValueError(f"--scheduler: an address is tcp://host:port, got {address!r}")
    try:
        return Client(address, timeout=CONNECT_TIMEOUT_S)
    except Exception as exc:          # OSError/TimeoutError, or garbage from a non-Dask server
        raise SchedulerUnreachable(f"cannot reach the Dask scheduler at {address!r} within "
                                   f"{CONNECT_TIMEOUT_S} s ({type(exc).__name__}: {exc})") from None


def _local_client() -> tuple[Client, LocalCluster]:
    from distributed import Client, LocalCluster
    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                           dashboard_address=None)
    return Client(cluster), cluster


def execute(runs: list[RunSpec], *, base: str = ".", scheduler: str | None = None, client: Client | None = None,
            progress: bool = True, check: Callable[[list[dict]], None] | None = None,
            bar: Any = None) -> list:
    """The rows of ``runs`` (:func:`prr_dyn.sweep.execute.run_group`), in
    their order (module docstring). ``check(rows)`` is called on the first
    finished group (e.g. to refuse a metric the runs do not have before the
    rest has run); what it raises cancels the remaining tasks. ``bar``: a
    progress bar of the caller to update (default a new one, if ``progress``)."""
    import contextlib

    from prr_dyn.sweep.execute import run_group
    parts = groups(runs)
    rows: list[Any] = [None] * len(runs)
    with (contextlib.nullcontext(bar) if bar is not None else
          progress_bar(len(runs), "sweep", enabled=progress, unit="run")) as bar:
        def take(idx: list[int], got: list[dict], first: bool) -> None:
            if first and check is not None:
                check(got)
            for i, row in zip(idx, got, strict=True):
                rows[i] = row
            bar.update(len(idx))

        if scheduler == "synchronous":
            for n, idx in enumerate(parts):
                take(idx, run_group([runs[i] for i in idx], base, os.cpu_count()), n == 0)
            return rows
        owned: list[Any] = []         # what this call opened, closed at the end
        if client is None and scheduler is None:
            client, cluster = _local_client()
            owned = [client, cluster]
            threads = os.cpu_count()
        else:
            if client is None:
                client = connect(scheduler)
                owned = [client]
            threads = 1
        try:
            from distributed import as_completed
            futures = {client.submit(run_group, [runs[i] for i in idx], base, threads, pure=False): idx
                       for idx in parts}
            try:
                for n, fut in enumerate(as_completed(futures)):
                    take(futures[fut], fut.result(), n == 0)
            except BaseException:
                client.cancel(list(futures))
                raise
        finally:
            for x in owned:
                x.close()
    return rows
