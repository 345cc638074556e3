"""Run a matrix of cases, each as ``warpsph run`` in its own process, as tasks of a Dask cluster
(``warpsph_studies.sweeps``: N local workers, or a running scheduler); one JSON record each.

A run is the command line a user would type (``warpsph run CASE --device D --out DIR --set ...``),
so that a run stopped by a guard is a result (exit 3, diagnosis in summary.json), a crash is a
result too (its exit code and the tail of its stderr), and the record says how to repeat it.
Records already in the folder are kept and not run again: an interrupted study resumes where it
stopped. numpy and the standard library only: no Warp in this process.
"""

from __future__ import annotations

import functools
import json
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

from warpsph import __version__
from .. import sweeps
from warpsph.io.outputs import write_json_atomic

import warpsph

# the folder holding the warpsph and warpsph_studies packages that run here: the runs' processes import the same
CODE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(warpsph.__file__)))


def repo_path(rel: str) -> str:
    """A shipped case file (``cases/...``) of the charts, from the folder the command runs in (the
    repository's root, where ``cases/`` is); a one-line error when it is not there."""
    path = os.path.abspath(rel)
    if not os.path.exists(path):
        from warpsph.config import CaseError

        raise CaseError(f"{rel}: not found here ({os.getcwd()}); run the charts from the folder holding cases/")
    return path

# the guards of warpsph/runner.py, by the words of their diagnosis (the first that matches)
GUARDS = [
    ("non-finite", "non-finite"),
    ("max speed", "max speed"),
    ("left the tank", "left the tank"),
    ("nearer than", "clustering"),
    ("neighbours (particles.max_neighbors)", "neighbour overflow"),
    ("did not converge", "PPE not converged"),
]


@dataclass
class Spec:
    """One run: ``case`` a TOML path, ``overrides`` --set items, ``labels`` its place in the matrix."""
    id: str                      # unique, also the record's file name (slashes become "__")
    study: str                   # "accuracy" | "stability"
    case_name: str               # the validation / stressing case this run belongs to
    case: str                    # path of the case file
    overrides: list = field(default_factory=list)
    labels: dict = field(default_factory=dict)
    device: str = "cpu"
    cost: float = 1.0            # a rough relative cost, to start the longest first
    end: float = 0.0             # [s] the run's simulated end time

    @property
    def file_name(self) -> str:
        return re.sub(r"[^A-Za-z0-9_.=+-]", "_", self.id.replace("/", "__")) + ".json"


def guard_of(diagnosis: str) -> str:
    """The guard that stopped a run, from its diagnosis ('' when none or not recognised)."""
    for words, name in GUARDS:
        if words in diagnosis:
            return name
    return "other" if diagnosis else ""


def command_line(spec: Spec, out_dir: str) -> list[str]:
    args = ["run", spec.case, "--device", spec.device, "--out", out_dir, "--quiet"]
    for item in spec.overrides:
        args += ["--set", item]
    return args


def _shown(args) -> str:
    def q(a):
        a = _relative(a) if os.path.isabs(a) else a
        return a if re.fullmatch(r"[A-Za-z0-9_./=+:,-]+", a) else "'" + a.replace("'", "'\\''") + "'"
    return "warpsph " + " ".join(q(a) for a in args)


def _spec_dict(spec: Spec) -> dict:
    return {"id": spec.id, "case": spec.case, "overrides": spec.overrides, "device": spec.device}


def _run_process(args, timeout: float | None) -> tuple[int | None, str]:
    """Run ``warpsph ARGS``; at the timeout send Ctrl-C (the run checkpoints and exits 130), and kill
    it 60 s later if it is still there. Returns (exit code or None when killed, stderr)."""
    env = dict(os.environ, PYTHONPATH=CODE_DIR + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "warpsph", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env=env, preexec_fn=sweeps.child_setup())
    try:
        _, err = proc.communicate(timeout=timeout)
        return proc.returncode, err
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=60)
            return (None if proc.returncode == 130 else proc.returncode), err
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
            return None, err


def run_one(spec: Spec, work_dir: str, timeout: float | None, jobs: int, checkpoint_interval: float = 0.0,
            fresh: bool = False) -> dict:
    """Run one spec to its end and return its record (no metrics yet); status "timeout" when it was
    stopped at the timeout. A run of the same spec that finished before (its summary.json says so)
    is read, not run again; one stopped at a timeout is resumed from its checkpoint when
    ``checkpoint_interval`` > 0 (stability runs; accuracy runs start again, for their wall time).
    ``fresh``: run it from the start whatever is there."""
    out = os.path.join(work_dir, spec.file_name[:-5])
    spec_path, summary_path = os.path.join(out, "spec.json"), os.path.join(out, "summary.json")
    same = not fresh and _read_json(spec_path) == _spec_dict(spec)
    summary = _read_json(summary_path) if same else None
    resume = bool(same and checkpoint_interval > 0 and os.path.exists(os.path.join(out, "checkpoint.npz"))
                  and (summary is None or summary.get("status") == "interrupted"))
    t0, load0 = time.perf_counter(), _load()
    if summary is not None and summary.get("status") in ("completed", "unstable"):
        args, code, err = command_line(spec, out), (0 if summary["status"] == "completed" else 3), ""
    else:
        if not resume:
            shutil.rmtree(out, ignore_errors=True)
            os.makedirs(out)
            write_json_atomic(spec_path, _spec_dict(spec))
            args = command_line(spec, out)
            if checkpoint_interval > 0:
                args += ["--checkpoint-interval", f"{checkpoint_interval:g}"]
        else:
            args = ["run", "--resume", out, "--device", spec.device, "--quiet",
                    "--checkpoint-interval", f"{checkpoint_interval:g}"]
        if os.path.exists(summary_path):
            os.remove(summary_path)
        code, err = _run_process(args, timeout)
        args = command_line(spec, out)
    elapsed = time.perf_counter() - t0
    summary = _read_json(summary_path) or {}
    if code is None or summary.get("status") == "interrupted":
        status = "timeout"
    elif code in (0, 3) and summary:
        status = summary.get("status", "error")
    else:
        status = "error"
    diagnosis = summary.get("diagnosis", "")
    tail = [line for line in (err or "").splitlines() if "CUDA driver" not in line][-5:]
    m = re.match(r"t = ([0-9.eE+-]+) s", diagnosis)
    return {
        "id": spec.id, "study": spec.study, "case_name": spec.case_name, "labels": spec.labels,
        "case": _relative(spec.case),
        "overrides": spec.overrides, "command": _shown(args), "run_dir": out,
        "repeat": _shown(command_line(spec, os.path.join("runs", spec.file_name[:-5]))),
        "device": spec.device, "device_name": summary.get("device_name", ""), "jobs": jobs,
        "exit_code": code, "status": status, "diagnosis": diagnosis, "guard": guard_of(diagnosis),
        "t_fail": float(m.group(1)) if m and status == "unstable" else None,
        "stderr_tail": "" if code == 0 else "\n".join(tail),
        "particles": summary.get("particles", {}), "steps": summary.get("steps"),
        "sim_time": summary.get("sim_time"), "wall_time_s": summary.get("wall_time_s"),
        "process_time_s": elapsed, "resumed": resume, "load_average": [load0, _load()],
        "ppe_iterations_mean": summary.get("ppe_iterations_mean"),
        "ppe_iterations_max": summary.get("ppe_iterations_max"),
        "wall_contacts": summary.get("wall_contacts"),
        "wall_escapes": summary.get("wall_escapes"),
        "host": platform.node(), "host_cpus": os.cpu_count(), "warpsph_version": __version__,
        "code": code_hash(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def _load() -> float | None:
    """The host's 1-minute load average (how shared the machine was while a run was timed)."""
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def _read_json(path: str):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def read_meta(folder: str) -> dict:
    """The study's own file in a records folder (_study.json: its layout and notes), or {}."""
    return _read_json(os.path.join(folder, "_study.json")) or {}


def load_records(folder: str) -> list[dict]:
    """All run records (*.json but _study.json) in a folder, in name order."""
    if not os.path.isdir(folder):
        return []
    out = []
    for name in sorted(os.listdir(folder)):
        if name.endswith(".json") and not name.startswith("_"):
            with open(os.path.join(folder, name)) as f:
                out.append(json.load(f))
    return out


def _run_task(spec: Spec, work_dir: str, deadline: float | None, jobs: int, interval: float, fresh: bool):
    """One spec in a Dask worker: its record (no metrics yet), or None when the time limit left no room."""
    left = None if deadline is None else deadline - time.time()
    if left is not None and left < 5:
        return None
    return run_one(spec, work_dir, left, jobs, interval, fresh=fresh)


def run_matrix(specs: list[Spec], records_dir: str, work_dir: str, measure, jobs: int = 1,
               time_limit: float | None = None, force: bool = False, checkpoints: bool = False,
               remeasure: bool = False, log=print, scheduler: str | None = None) -> list[dict]:
    """Run the specs without a record in records_dir and write a record for each: run_one's fields plus
    ``metrics`` = measure(spec, record), measured here as each run finishes. The smallest run of each
    device goes first and alone, here (Warp compiles and caches its kernels once), then the others,
    longest first, as tasks of a Dask cluster (``jobs`` local workers, or the one at ``scheduler``).

    ``time_limit`` [s]: the study stops by then; runs still going are stopped (with ``checkpoints``,
    at a checkpoint they resume from next time), runs not started are left, and neither gets a
    record: the same command later goes on from there. Returns the records of the specs there are."""
    os.makedirs(records_dir, exist_ok=True)
    todo = [s for s in specs if force or not os.path.exists(os.path.join(records_dir, s.file_name))]
    if remeasure:  # the measures again, from the run folders the records name (after a change of metrics)
        for spec in (s for s in specs if s not in todo):
            path = os.path.join(records_dir, spec.file_name)
            rec = _read_json(path)
            if rec and os.path.isdir(rec["run_dir"]):
                _measure(spec, rec, measure)
                write_json_atomic(path, rec)
    if len(todo) < len(specs):
        log(f"{len(specs) - len(todo)} of {len(specs)} runs already have a record in {records_dir} (kept)")
    deadline = None if time_limit is None else time.time() + time_limit

    def interval(spec):
        return spec.end / 10 if checkpoints and spec.end else 0.0

    def finish(spec, rec, k):
        n = f"[{k}/{len(todo)}] {spec.id}"
        if rec is None:
            log(f"{n}: not started; run the same command again to go on")
            return
        if rec["status"] == "timeout":
            log(f"{n}: stopped at the time limit after {rec['process_time_s']:.0f} s, no record; run the same "
                "command again to " + ("resume it" if checkpoints else "run it again"))
            return
        _measure(spec, rec, measure)
        write_json_atomic(os.path.join(records_dir, spec.file_name), rec)
        t = f" ({rec['guard']} at t = {rec['t_fail']:g} s)" if rec["t_fail"] is not None else ""
        log(f"{n}: {rec['status']}{t}, {rec['process_time_s']:.1f} s")

    if todo:
        todo.sort(key=lambda s: s.cost)
        first = [next(s for s in todo if s.device == d) for d in dict.fromkeys(s.device for s in todo)]
        rest = sorted((s for s in todo if s not in first), key=lambda s: -s.cost)
        for k, spec in enumerate(first, start=1):  # alone: Warp builds its kernel cache once per device
            finish(spec, _run_task(spec, work_dir, deadline, jobs, interval(spec), force), k)
        if rest:
            from distributed import as_completed

            client, cluster = sweeps.client(jobs, scheduler, log, "warpsph chart")
            try:
                futures = {client.submit(_run_task, s, work_dir, deadline, jobs, interval(s), force, pure=False,
                                         key=f"warpsph-chart-{s.file_name}"): s for s in rest}
                try:
                    for k, fut in enumerate(as_completed(futures), start=len(first) + 1):
                        finish(futures[fut], fut.result(), k)
                except KeyboardInterrupt:
                    client.cancel(list(futures))
                    log("interrupted: the runs in flight are stopped; run the same command again to go on")
                    raise
            finally:
                sweeps.close(client, cluster)
    wanted = {s.file_name for s in specs}
    return [r for r in load_records(records_dir) if _file_name(r["id"]) in wanted]


def _measure(spec: Spec, rec: dict, measure) -> None:
    rec.pop("measure_error", None)
    try:
        rec["metrics"] = measure(spec, rec)
    except Exception as err:  # noqa: BLE001 - a broken output is a finding, recorded as such
        rec["metrics"] = {}
        rec["measure_error"] = f"{type(err).__name__}: {err}"


def _relative(path: str) -> str:
    """A path under the folder the command runs in, relative to it; any other as given."""
    here = os.getcwd()
    return os.path.relpath(path, here) if os.path.isabs(path) and path.startswith(here + os.sep) else path


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """The simulator that ran, as a content hash: the first 12 hex digits of SHA-256 over the
    warpsph package's Python files (their paths and bytes, sorted). Two records with the same hash
    ran the same core, whatever the checkout or installation."""
    import hashlib

    root = os.path.dirname(os.path.abspath(warpsph.__file__))
    h = hashlib.sha256()
    for folder, dirs, files in os.walk(root):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(f for f in files if f.endswith(".py")):
            path = os.path.join(folder, name)
            h.update(os.path.relpath(path, root).encode() + b"\0")
            with open(path, "rb") as f:
                h.update(f.read())
    return h.hexdigest()[:12]


def _file_name(run_id: str) -> str:
    return Spec(run_id, "", "", "").file_name
