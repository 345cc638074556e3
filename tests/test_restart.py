"""Checkpoints and restart: a run killed with SIGKILL and resumed writes the same probes as one that
ran through (bit for bit on the CPU: Warp's CPU kernels run their threads in order, so every sum and
atomic is reproducible, and the checkpoint holds every evolving number)."""

import os
import signal
import subprocess
import sys
import time

from test_cli import TINY, run_cli

from conftest import ROOT


def test_sigkill_and_resume_matches_uninterrupted(tmp_path):
    case = tmp_path / "tiny.toml"
    case.write_text(TINY.replace("end = 0.05", "end = 0.4"))
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    r = run_cli("run", str(case), "--device", "cpu", "--out", str(ref), "--quiet", "--checkpoint-interval", "0.05")
    assert r.returncode == 0, r.stderr
    env = dict(os.environ, PYTHONPATH=ROOT)
    proc = subprocess.Popen([sys.executable, "-m", "warpsph", "run", str(case), "--device", "cpu", "--out", str(cut),
                             "--quiet", "--checkpoint-interval", "0.05"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None:  # kill it after its second checkpoint
        rows = (cut / "probes.csv").read_text().count("\n") if (cut / "probes.csv").exists() else 0
        if rows >= 12:  # header + t = 0 .. 0.10
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be killed: make the case longer"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (cut / "checkpoint.npz").exists()
    r = run_cli("run", "--resume", str(cut), "--device", "cpu", "--quiet", "--checkpoint-interval", "0.05")
    assert r.returncode == 0, r.stderr
    assert (cut / "probes.csv").read_text() == (ref / "probes.csv").read_text()
    assert "<DataSet" in (cut / "particles.pvd").read_text()
    # the resumed run's figures count its own steps only (they counted every step from t = 0 before)
    import json

    s_ref, s_cut = (json.loads((d / "summary.json").read_text()) for d in (ref, cut))
    assert s_cut["steps"] == s_ref["steps"] and 0 < s_cut["steps_this_run"] < s_ref["steps"]
    assert 0 < s_cut["sim_time_this_run"] < 0.4 - 0.05 + 1e-9
    assert s_cut["steps_per_second"] == s_cut["steps_this_run"] / s_cut["wall_time_s"]


def test_ctrl_c_writes_checkpoint_and_exits(tmp_path):
    case = tmp_path / "tiny.toml"
    case.write_text(TINY.replace("end = 0.05", "end = 5.0"))
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=ROOT)
    proc = subprocess.Popen([sys.executable, "-m", "warpsph", "run", str(case), "--device", "cpu", "--out", str(out),
                             "--quiet"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and not ((out / "probes.csv").exists() and
                                          (out / "probes.csv").read_text().count("\n") >= 3):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "--resume" in err
    assert (out / "checkpoint.npz").exists()
    import json

    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"


def test_a_cut_study_run_goes_on_from_its_checkpoint(tmp_path):
    """`warpsph study --checkpoint-interval`: a run cut short (its worker killed, the study's time limit)
    resumes from its checkpoint when the study is run again, and ends as one that ran through."""
    from warpsph_studies.study import run_one

    case = tmp_path / "tiny.toml"
    case.write_text(TINY.replace("end = 0.05", "end = 0.2"))
    ref, cut = tmp_path / "ref", tmp_path / "cut"
    dx = 0.025  # the tiny case's own
    r_ref = run_one(str(case), str(ref), dx, None, "cpu", [], 0.05)
    assert r_ref["code"] == 0 and not r_ref["resumed"]
    env = dict(os.environ, PYTHONPATH=ROOT)
    proc = subprocess.Popen([sys.executable, "-m", "warpsph", "run", str(case), "--device", "cpu", "--out", str(cut),
                             "--quiet", "--set", f"particles.spacing={dx}", "--checkpoint-interval", "0.05"],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while time.time() < deadline and proc.poll() is None and not (cut / "checkpoint.npz").exists():
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be killed: make the case longer"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    r = run_one(str(case), str(cut), dx, None, "cpu", [], 0.05)
    assert r["code"] == 0 and r["resumed"]
    assert (cut / "probes.csv").read_text() == (ref / "probes.csv").read_text()
