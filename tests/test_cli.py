"""The command line: outputs of a run, exit codes, one-line errors for bad input."""

import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT

TINY = """
name = "tiny"
[time]
end = 0.05            # [s]
output_interval = 0.01
[particles]
spacing = 0.025
[tank]
length = 0.4
height = 0.3
[[fluid]]
min = [0.0, 0.0]
max = [0.15, 0.2]
[[probes]]
name = "front"
kind = "front"
[[probes]]
name = "p_corner"
kind = "pressure"
position = [0.0, 0.02]
[[probes]]
name = "gauge"
kind = "wave_gauge"
x = 0.35
"""


def run_cli(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "warpsph", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=600)


@pytest.fixture
def tiny(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY)
    return path


def test_run_writes_outputs(tiny, tmp_path):
    out = tmp_path / "out"
    r = run_cli("run", str(tiny), "--device", "cpu", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    # --quiet: the closing line alone (where the outputs are), and no CUDA-driver warning on a CPU
    said = r.stderr.strip().splitlines()
    assert len(said) == 1 and said[0].startswith("warpsph: completed, t = 0.05 s"), r.stderr
    assert str(out) in said[0] and "particles.pvd" in said[0] and "summary.json" in said[0]
    lines = (out / "probes.csv").read_text().splitlines()
    assert lines[0] == "t,front,p_corner,gauge"
    assert len(lines) == 1 + 6  # t = 0, 0.01, ..., 0.05
    last = [float(v) for v in lines[-1].split(",")]
    assert last[0] == pytest.approx(0.05)
    assert 0.15 < last[1] < 0.4  # the front has moved
    assert last[2] > 0  # pressure at the foot of the column
    assert last[3] != last[3]  # NaN: no water at x = 0.35 yet
    s = json.loads((out / "summary.json").read_text())
    for key in ("device", "particles", "steps", "sim_time", "wall_time_s", "ppe_iterations_mean",
                "ppe_iterations_max", "status"):
        assert key in s
    assert s["status"] == "completed" and s["particles"]["fluid"] == 6 * 8
    assert s["sim_time"] == pytest.approx(0.05)
    pvd = (out / "particles.pvd").read_text()
    assert pvd.count("<DataSet") == 2 * 6  # fluid and walls at every output
    from warpsph.config import load_case
    from warpsph.io.vtk import read_vtu

    assert load_case(out / "case.resolved.toml").particles.spacing == 0.025
    pts, data = read_vtu(out / "snapshots" / "particles_fluid_00005.vtu")
    assert pts.shape == (48, 3) and {"velocity", "pressure", "kind", "free_surface"} <= set(data)


def test_set_overrides_reach_the_run(tiny, tmp_path):
    out = tmp_path / "out"
    r = run_cli("run", str(tiny), "--device", "cpu", "--out", str(out), "--quiet",
                "--set", "time.end=0.02", "--set", "solver.pressure=jacobi", "--set", "output.snapshots=false")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["pressure_solver"] == "jacobi" and s["sim_time"] == pytest.approx(0.02)
    assert not (out / "particles.pvd").exists()


@pytest.mark.parametrize(
    "args, key",
    [
        (["--set", "solver.pressure=gauss"], "solver.pressure"),
        (["--set", "particles.spacing=-1"], "particles.spacing"),
        (["--set", "solver.colour=1"], "solver.colour"),
        (["--set", "fluid[0].max=[0.5, 0.2]"], "fluid[0].max"),
    ],
)
def test_bad_input_is_one_line_exit_2(tiny, tmp_path, args, key):
    r = run_cli("run", str(tiny), "--out", str(tmp_path / "o"), *args)
    assert r.returncode == 2
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and key in err[0] and "Traceback" not in r.stderr


def test_malformed_file_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[time\nend = 1\n")
    for path in (bad, tmp_path / "missing.toml"):
        r = run_cli("check", str(path))
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_guard_stops_run_with_exit_3(tiny, tmp_path):
    out = tmp_path / "out"
    r = run_cli("run", str(tiny), "--device", "cpu", "--out", str(out), "--quiet", "--set", "guards.max_speed=0.05")
    assert r.returncode == 3
    assert "max speed" in r.stderr and "Traceback" not in r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "unstable" and "max speed" in s["diagnosis"]
    assert (out / "dump.npz").exists()
    rows = (out / "probes.csv").read_text().splitlines()
    assert rows[0].startswith("t,") and len(rows) >= 2  # what was written before the stop is kept


def test_a_run_faster_than_its_line_completes_with_a_warning(tiny, tmp_path):
    """guards.speed_warning: a run whose water went faster than k sqrt(2 g H) ends as completed, but
    its summary and closing line say so. The tiny column falls at up to about 0.5 m/s in 0.05 s: over
    0.01 sqrt(2 g H) = 0.024 m/s, under the default 2 sqrt(2 g H) = 4.9 m/s."""
    out = tmp_path / "out"
    r = run_cli("run", str(tiny), "--device", "cpu", "--out", str(out), "--quiet", "--set", "guards.speed_warning=0.01")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "completed" and 0.05 < s["max_speed_peak"] < 2.0, s["max_speed_peak"]
    assert len(s["warnings"]) == 1 and "guards.speed_warning" in s["warnings"][0], s["warnings"]
    said = r.stderr.strip().splitlines()
    assert len(said) == 2 and said[1].startswith("warpsph: warning: the fluid reached"), r.stderr
    out2 = tmp_path / "out2"
    r = run_cli("run", str(tiny), "--device", "cpu", "--out", str(out2), "--quiet")
    assert r.returncode == 0 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert json.loads((out2 / "summary.json").read_text())["warnings"] == []


def test_check_prints_counts(tiny):
    r = run_cli("check", str(tiny))
    assert r.returncode == 0 and "48 fluid" in r.stdout


def test_known_unstable_setting_is_caught(tmp_path):
    """The dam break at a/20 with the paper's first-moment shifting and no collisions (the defaults
    before the Fickian shift) collapses particle pairs on the bottom by T = 1.8 (measured: 21 of
    800 nearer than dx/4 at t = 0.155 s): the guards must stop it with exit 3, a diagnosis that says
    where, and outputs that read back without NaN."""
    import numpy as np

    from warpsph.io.outputs import read_probes

    out = tmp_path / "out"
    r = run_cli("run", os.path.join(ROOT, "cases", "dam_break.toml"), "--device", "cpu", "--out", str(out), "--quiet",
                "--set", "particles.spacing=0.0073", "--set", "solver.shifting_model=paper", "--set", "solver.shifting=0.05",
                "--set", "solver.collision_distance=0", "--set", "output.snapshot_interval=0.05")
    assert r.returncode == 3, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "unstable" and "worst: fluid particle" in s["diagnosis"]
    assert "clustering" in s["diagnosis"]
    probes = read_probes(out / "probes.csv")
    assert len(probes["t"]) > 10 and np.isfinite(probes["front"]).all()
    from warpsph.io.vtk import read_vtu

    for f in sorted((out / "snapshots").glob("*.vtu")):
        pts, data = read_vtu(f)
        assert np.isfinite(pts).all() and all(np.isfinite(a).all() for a in data.values())


def test_run_reaches_an_end_between_output_times(wp, tmp_path):
    """time.end not a whole number of output intervals (0.032 s at 0.01 s): the run ends at 0.032 s,
    its last probe row there (it stopped at 0.03 s and said "completed" before)."""
    import json

    from conftest import make_case
    from warpsph.io.outputs import read_probes
    from warpsph.runner import Run

    case = make_case(time={"end": 0.032, "output_interval": 0.01},
                     probes=[{"name": "p", "kind": "pressure", "position": [0.8, 0.1]}])
    assert Run(case, str(tmp_path), device="cpu", quiet=True).execute() == 0
    t = read_probes(tmp_path / "probes.csv")["t"]
    assert abs(t[-1] - 0.032) < 1e-9 and len(t) == 5
    assert abs(json.loads((tmp_path / "summary.json").read_text())["sim_time"] - 0.032) < 1e-9
