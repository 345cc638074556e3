"""The Dask cluster that studies and charts run their cases on (``warpsph study``, ``warpsph chart``).

A case is a Dask task that runs ``warpsph run`` in a subprocess; the cluster is a ``LocalCluster`` of
single-threaded worker processes by default (one case at a time each), or a running scheduler given by
its address (``dask scheduler`` / ``dask worker``, or dask-jobqueue on a batch system). Dask gives the
task of a worker that dies to another worker; the run's subprocess dies with its worker
(``die_with_parent``), so the rerun never shares its folder with an orphan. Nothing here imports Warp.
"""

from __future__ import annotations

import ctypes
import logging
import signal
import sys


def die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Linux: the calling process gets SIGKILL when its parent dies (prctl PR_SET_PDEATHSIG)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except OSError:
        pass


def child_setup():
    """``preexec_fn`` for a run's subprocess: die_with_parent on Linux, nothing elsewhere."""
    return die_with_parent if sys.platform.startswith("linux") else None


def client(jobs: int, scheduler: str | None, log, what: str = "warpsph"):
    """A Dask client of the scheduler at ``scheduler``, or of a new LocalCluster of ``jobs`` worker
    processes of one thread each; returns (client, cluster or None). The dashboard's address is logged."""
    from distributed import Client, LocalCluster

    if scheduler:
        c = Client(scheduler)
        log(f"{what}: Dask scheduler {scheduler}, dashboard {c.dashboard_link}")
        return c, None
    cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR)
    c = Client(cluster)
    log(f"{what}: {max(1, jobs)} local Dask workers, dashboard {c.dashboard_link}")
    return c, cluster


def close(c, cluster) -> None:
    c.close()
    if cluster is not None:
        cluster.close()
