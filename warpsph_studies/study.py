"""``warpsph study CASES_DIR``: run a folder of cases (the paper's baffle study) at one or more particle
spacings on a Dask cluster, then write its figures and table (``study_report``).

Each case is one Dask task whose result is its record; the task runs
``warpsph run CASE --out RUNS/<spacing>/<case> --quiet`` in a subprocess, so a run that a guard stops
(exit 3) is a result of the study, not its end, and the run's own files (summary.json) are written as
it finishes. A run already completed in RUNS (its summary.json says so, for the same spacing and end
time) is not run again: an interrupted study resumes where it stopped, and ``--report-only``
re-plots from the runs alone. The cluster: on CUDA with several GPUs, one worker per GPU pinned to
it by CUDA_VISIBLE_DEVICES (each record names it); else a ``LocalCluster`` of ``jobs`` single-threaded
worker processes, or a running one (``--scheduler ADDRESS``: ``dask scheduler`` and ``dask worker``
started by hand, or by dask-jobqueue on a batch system). A worker that dies takes only its case with
it: Dask gives the task to another worker (the run's subprocess dies with its worker). Nothing here
imports Warp: the runs do.
"""

from __future__ import annotations

import glob
import json
import os
import subprocess
import sys
import time

from . import sweeps
from warpsph.config import CaseError, load_case, tomllib


def spacing_tag(dx: float) -> str:
    """Folder name of a spacing: 0.01 -> 'dx10mm', 0.0075 -> 'dx7.5mm'."""
    return f"dx{dx * 1000:g}mm"


def discover(cases_dir: str) -> list[str]:
    """The case files of a study folder, sorted (no_baffle first when there is one)."""
    files = sorted(glob.glob(os.path.join(cases_dir, "*.toml")))
    if not files:
        raise CaseError(f"{cases_dir}: no case files (*.toml) in this folder")
    return sorted(files, key=lambda f: (os.path.basename(f) != "no_baffle.toml", f))


def _done(out: str, end: float) -> bool:
    """A finished run (completed, or stopped by a guard) of the same end time is in ``out``."""
    try:
        with open(os.path.join(out, "summary.json")) as f:
            status = json.load(f).get("status")
        with open(os.path.join(out, "case.resolved.toml"), "rb") as f:
            resolved_end = tomllib.load(f)["time"]["end"]
    except (OSError, ValueError, KeyError):
        return False
    return status in ("completed", "unstable") and abs(resolved_end - end) < 1e-9


def run_one(case_file: str, out: str, dx: float, end: float | None, device: str, extra: list[str],
            checkpoint_interval: float = 0.0) -> dict:
    """Run one case in a subprocess; returns its record {case, spacing, out, code, wall_s, worker,
    resumed}. A run that left a checkpoint in ``out`` (cut by a time limit, a killed worker) goes on
    from it; ``checkpoint_interval`` > 0 [s of simulated time] makes the run write one that often."""
    resumed = os.path.exists(os.path.join(out, "checkpoint.npz")) and \
        os.path.exists(os.path.join(out, "case.resolved.toml"))
    if resumed:
        cmd = [sys.executable, "-m", "warpsph", "run", "--resume", out, "--quiet", "--device", device]
    else:
        sets = [f"particles.spacing={dx}"] + ([f"time.end={end}"] if end else []) + list(extra)
        cmd = [sys.executable, "-m", "warpsph", "run", case_file, "--out", out, "--quiet", "--device", device]
        for s in sets:
            cmd += ["--set", s]
    if checkpoint_interval > 0:
        cmd += ["--checkpoint-interval", f"{checkpoint_interval:g}"]
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    with open(os.path.join(out, "run.log"), "w") as log:
        code = subprocess.call(cmd, stdout=log, stderr=subprocess.STDOUT,
                               preexec_fn=sweeps.child_setup())
    return {"case": os.path.basename(case_file)[:-5], "spacing": dx, "out": out, "code": code,
            "wall_s": time.perf_counter() - t0, "worker": f"{os.uname().nodename}:{os.getpid()}",
            "cuda_visible_devices": os.environ.get("CUDA_VISIBLE_DEVICES"), "resumed": resumed}


def run_study(cases_dir: str, runs_dir: str, spacings: list[float], end: float | None, device: str,
              jobs: int, extra: list[str], log=print, scheduler: str | None = None,
              gpus: list[str] | None = None, checkpoint_interval: float = 0.0) -> list[dict]:
    """Run every case at every spacing as Dask tasks: on the cluster at ``scheduler``; on CUDA with
    several GPUs (``gpus``, default ``sweeps.visible_gpus()``) one local worker per GPU, pinned to it;
    else ``jobs`` local workers. Skip those already completed; return the records of the runs made."""
    files = discover(cases_dir)
    for f in files:  # bad input stops the study before anything runs
        load_case(f, [f"particles.spacing={dx}" for dx in spacings[:1]] + ([f"time.end={end}"] if end else []) + extra)
    todo = []
    for dx in spacings:
        for f in files:
            out = os.path.join(runs_dir, spacing_tag(dx), os.path.basename(f)[:-5])
            t_end = end or load_case(f).time.end
            if _done(out, t_end):
                log(f"warpsph study: {out} already done")
                continue
            todo.append((os.path.abspath(f), os.path.abspath(out), dx))
    if not todo:
        return []
    from distributed import as_completed

    os.makedirs(runs_dir, exist_ok=True)
    if gpus is None and device == "cuda" and not scheduler:
        gpus = sweeps.visible_gpus()
    client, cluster = sweeps.client(jobs, scheduler, log, "warpsph study", gpus=gpus)
    results = []
    try:
        tasks = [client.submit(run_one, f, out, dx, end, device, list(extra), checkpoint_interval,
                               pure=False, key=f"warpsph-run-{out}")
                 for f, out, dx in todo]
        for fut in as_completed(tasks):
            r = fut.result()
            results.append(r)
            with open(os.path.join(runs_dir, "study_records.jsonl"), "a") as rec:  # as each finishes
                rec.write(json.dumps(r) + "\n")
            what = {0: "completed", 3: "unstable (guard stop)"}.get(r["code"], f"failed (exit {r['code']})")
            log(f"warpsph study: {r['out']}: {what} in {r['wall_s']:.0f} s")
    finally:
        sweeps.close(client, cluster)
    return results
