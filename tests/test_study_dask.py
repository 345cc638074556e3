"""The study's sweep on a real Dask LocalCluster (2 worker processes, tiny cases on the CPU): records
as runs finish, resume, a guard stop recorded, bad input before anything runs, a worker killed
mid-sweep costing only its case."""

import json
import logging
import os
import threading
import time

import pytest

from warpsph.config import CaseError
from warpsph_studies.study import run_study
from warpsph_studies.study_report import collect

TINY = """name = "{name}"
[time]
end = {end}
output_interval = 0.1
[particles]
spacing = 0.01
[tank]
length = 0.2
height = 0.2
[[fluid]]
min = [0.0, 0.0]
max = [{width}, 0.1]
[output]
snapshots = false
[guards]
max_speed = {max_speed}
"""


def _cases(folder, n=3, end=0.3, unstable=False):
    os.makedirs(folder, exist_ok=True)
    for k in range(n):
        (folder / f"case{k}.toml").write_text(TINY.format(name=f"case{k}", end=end, width=0.2, max_speed=0))
    if unstable:  # a dam break whose speed guard trips at once: exit 3
        (folder / "falls.toml").write_text(TINY.format(name="falls", end=end, width=0.1, max_speed=0.05))
    return folder


def _summaries(runs):
    out = {}
    for root, _, files in os.walk(runs):
        if "summary.json" in files:
            with open(os.path.join(root, "summary.json")) as f:
                out[os.path.basename(root)] = json.load(f)["status"]
    return out


def test_sweep_records_resume_and_guard_stop(tmp_path):
    cases = _cases(tmp_path / "cases", n=2, unstable=True)
    runs = tmp_path / "runs"
    lines = []
    res = run_study(str(cases), str(runs), [0.01], None, "cpu", 2, [], log=lines.append)
    codes = {r["case"]: r["code"] for r in res}
    assert codes == {"case0": 0, "case1": 0, "falls": 3}, codes  # the guard stop is a result, not a crash
    assert any("dashboard" in m for m in lines)
    recs = [json.loads(x) for x in (runs / "study_records.jsonl").read_text().splitlines()]
    assert sorted(r["case"] for r in recs) == ["case0", "case1", "falls"]
    assert _summaries(runs) == {"case0": "completed", "case1": "completed", "falls": "unstable"}
    # the report reads the runs folder with the records file beside the spacing folders
    assert sorted(r["case"] for r in collect(str(runs))) == ["case0", "case1", "falls"]
    # a second sweep finds every run done and runs nothing
    again = []
    assert run_study(str(cases), str(runs), [0.01], None, "cpu", 2, [], log=again.append) == []
    assert sum("already done" in m for m in again) == 3


def test_bad_case_fails_before_anything_runs(tmp_path):
    cases = _cases(tmp_path / "cases", n=1)
    (cases / "bad.toml").write_text(TINY.format(name="bad", end=0.3, width=0.2, max_speed=0).replace(
        "spacing = 0.01", "spacing = -1"))
    with pytest.raises(CaseError, match="spacing"):
        run_study(str(cases), str(tmp_path / "runs"), [0.01], None, "cpu", 2, ["particles.spacing=-1"])
    assert not (tmp_path / "runs").exists()


def test_a_killed_worker_costs_only_its_case(tmp_path):
    """Kill one of the two workers of a real LocalCluster while it runs a case: Dask gives that case to
    the other worker, and every case completes."""
    from distributed import Client, LocalCluster

    cases = _cases(tmp_path / "cases", n=3, end=2.0)
    runs = tmp_path / "runs"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        pids = client.run(os.getpid)
        result = {}
        t = threading.Thread(target=lambda: result.update(
            res=run_study(str(cases), str(runs), [0.01], None, "cpu", 2, [], log=lambda m: None,
                          scheduler=cluster.scheduler_address)))
        t.start()
        deadline = time.time() + 120
        while time.time() < deadline and not list(runs.glob("*/*/run.log")):
            time.sleep(0.2)
        time.sleep(2.0)  # the runs are under way in their workers
        busy = {w: list(ts) for w, ts in client.processing().items() if ts}
        assert busy, "no worker is running a case"
        address, (killed_task, *_) = next(iter(busy.items()))
        victim = pids[address]
        os.kill(victim, 9)
        t.join(timeout=600)
        assert not t.is_alive()
    res = result["res"]
    assert sorted(r["case"] for r in res) == ["case0", "case1", "case2"]
    assert all(r["code"] == 0 for r in res), res
    assert all(str(victim) not in r["worker"] for r in res)  # none finished on the dead worker
    assert any(killed_task.endswith(r["out"]) for r in res)  # its case was run again elsewhere
    assert _summaries(runs) == {f"case{k}": "completed" for k in range(3)}


def test_one_worker_per_gpu_each_pinned(tmp_path):
    """The several-GPU path with two CPU workers standing in for two GPUs: each worker sees its own
    CUDA_VISIBLE_DEVICES, the cases spread over both, and each record names the card it ran on."""
    cases = _cases(tmp_path / "cases", n=4, end=0.5)
    res = run_study(str(cases), str(tmp_path / "runs"), [0.01], None, "cpu", 1, [], log=lambda m: None,
                    gpus=["0", "1"])
    assert all(r["code"] == 0 for r in res)
    cards = {r["cuda_visible_devices"] for r in res}
    assert cards <= {"0", "1"} and len(res) == 4
    assert cards == {"0", "1"}, "both workers ran cases"


def test_unreachable_scheduler_is_a_one_line_error(tmp_path):
    """--scheduler where nobody answers: exit 2 and one line naming the option and the address."""
    import socket
    import subprocess
    import sys

    cases = _cases(tmp_path / "cases", n=1)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # free again once closed: nothing listens there
    addr = f"tcp://127.0.0.1:{port}"
    r = subprocess.run([sys.executable, "-m", "warpsph", "study", str(cases), "--device", "cpu", "--scheduler", addr,
                        "--runs", str(tmp_path / "runs"), "--out", str(tmp_path / "report")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = [x for x in r.stderr.splitlines() if x.startswith("warpsph:")]
    assert lines and f"--scheduler = {addr}" in lines[-1] and "Traceback" not in r.stderr, r.stderr
