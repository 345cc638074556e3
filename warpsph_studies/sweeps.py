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
import os
import shutil
import signal
import subprocess
import sys


CONNECT_TIMEOUT = 10  # [s] to reach a scheduler given by --scheduler


class SchedulerUnreachable(Exception):
    """--scheduler names an address where no Dask scheduler answers; str() is one line naming it."""


def die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    """Linux: the calling process gets SIGKILL when its parent dies (prctl PR_SET_PDEATHSIG)."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)
    except OSError:
        pass


def child_setup():
    """``preexec_fn`` for a run's subprocess: die_with_parent on Linux, nothing elsewhere."""
    return die_with_parent if sys.platform.startswith("linux") else None


def visible_gpus() -> list[str]:
    """The CUDA devices this process may use, as CUDA_VISIBLE_DEVICES entries: that variable's list
    when it is set, else one per GPU ``nvidia-smi -L`` lists; [] without either."""
    env = os.environ.get("CUDA_VISIBLE_DEVICES")
    if env is not None:
        return [g for g in (x.strip() for x in env.split(",")) if g and g != "-1"]
    smi = shutil.which("nvidia-smi")
    if not smi:
        return []
    try:
        out = subprocess.run([smi, "-L"], capture_output=True, text=True, timeout=20).stdout
    except (OSError, subprocess.SubprocessError):
        return []
    return [str(k) for k, line in enumerate(out.splitlines()) if line.startswith("GPU ")]


def gpu_cluster(gpus: list[str]):
    """A local cluster of one single-threaded worker per GPU, each pinned to its card by
    CUDA_VISIBLE_DEVICES (its runs see that card alone, as cuda:0)."""
    from distributed import Nanny, Scheduler, SpecCluster

    workers = {f"gpu-{g}": {"cls": Nanny, "options": {"nthreads": 1, "env": {"CUDA_VISIBLE_DEVICES": g},
                                                      "silence_logs": logging.ERROR}} for g in gpus}
    scheduler = {"cls": Scheduler, "options": {"dashboard_address": ":0"}}
    return SpecCluster(workers=workers, scheduler=scheduler, silence_logs=logging.ERROR)


def client(jobs: int, scheduler: str | None, log, what: str = "warpsph", gpus: list[str] | None = None):
    """A Dask client of the scheduler at ``scheduler``; or of a local cluster of one worker per GPU in
    ``gpus`` (more than one: ``gpu_cluster``); or of a LocalCluster of ``jobs`` worker processes of one
    thread each. Returns (client, cluster or None); the dashboard's address is logged."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            c = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as err:
            raise SchedulerUnreachable(f"--scheduler = {scheduler}: no Dask scheduler answers there "
                                       f"({type(err).__name__}: {' '.join(str(err).split())[:120]})") from None
        log(f"{what}: Dask scheduler {scheduler}, dashboard {c.dashboard_link}")
        return c, None
    if gpus and len(gpus) > 1:
        cluster = gpu_cluster(gpus)
        c = Client(cluster)
        log(f"{what}: one Dask worker per GPU ({', '.join(gpus)}), dashboard {c.dashboard_link}")
        return c, cluster
    cluster = LocalCluster(n_workers=max(1, jobs), threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR)
    c = Client(cluster)
    log(f"{what}: {max(1, jobs)} local Dask workers, dashboard {c.dashboard_link}")
    return c, cluster


def close(c, cluster) -> None:
    c.close()
    if cluster is not None:
        cluster.close()
