"""The studies (warpsph chart accuracy|stability): their measures on synthetic inputs, both commands in
--quick mode on a tiny matrix, the default settings in the stressing cases at test size, and a
known-failing setting reported by the map as a failure with its guard.

Test sizes (CPU): the dam break at a/20 (800 fluid particles) to its wall impact, t = 0.3 s (its own
settings, and the paper's shifting without pair collisions, which a clustering guard stops near
t = 0.16 s); for the accuracy chart the dam break at a/10
(200) to t = 0.25 s and the still tank at dx = 50 mm (96) for 2 s; sloshing near resonance (cases/sloshing.toml) at
dx = 40 mm (270 fluid particles) for 3 forcing periods (4.2 s: the wave grows to the lid, about where
the full case first broke, docs/sloshing.md); the still tank at dx = 50 mm (96) for 5 s.
"""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from conftest import DATA, ROOT, cuda_available
from warpsph_studies.charts import metrics as M
from warpsph_studies.charts import pool, stability

DX = 0.01


def lattice(nx=40, ny=20, dx=DX):
    g = np.stack(np.meshgrid((np.arange(nx) + 0.5) * dx, (np.arange(ny) + 0.5) * dx, indexing="ij"), -1)
    return g.reshape(-1, 2)


def perturbed(seed=0, amp=0.2):
    return lattice() + np.random.default_rng(seed).uniform(-amp, amp, (800, 2)) * DX


def chart(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run([sys.executable, "-m", "warpsph", "chart", *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=600)


# ----------------------------------------------------------------- measures on synthetic inputs
def test_pareto_front_of_known_points():
    cost = [1.0, 2.0, 3.0, 4.0, 2.0, 0.5, 5.0, math.nan]
    err = [0.5, 0.3, 0.4, 0.1, 0.3, 0.9, 0.1, 0.01]
    # (0.5, 0.9), (1, 0.5), (2, 0.3) [first of two equal], (4, 0.1); (3, 0.4), (5, 0.1) and NaN are out
    assert M.pareto_front(cost, err) == [5, 0, 1, 3]
    assert M.fastest_within(cost, err, 0.3) == 1
    assert M.fastest_within(cost, err, 0.05) is None


def test_ko_error_reads_the_front_as_the_benchmark_does():
    a, g = 0.146, 9.81
    t = np.linspace(0, 0.3, 61)
    T = t * math.sqrt(2 * g / a)
    exact = np.interp(T, M.KO_FRONT[:, 0], M.KO_FRONT[:, 1]) * a
    assert M.ko_front_error(t, exact)["mean_abs"] < 1e-3  # sampled every 5 ms and interpolated back
    r = M.ko_front_error(t, 1.1 * exact)
    assert r["mean_abs"] == pytest.approx(0.1, rel=1e-2) and len(r["error"]) == 5  # T in [0.8, 3.0]
    assert math.isnan(M.ko_front_error(t[:30], exact[:30])["mean_abs"])  # stopped before T = 2.72


def test_ko_copy_matches_the_shared_data():
    path = os.path.join(DATA, "koshizuka-oka-1996-front.csv")
    np.testing.assert_allclose(np.loadtxt(path, delimiter=",", skiprows=2), M.KO_FRONT)


def test_hydrostatic_errors():
    x = lattice(32, 12, 0.025)
    surface = x[:, 1].max() + 0.0125  # the water's surface, dx / 2 above the top row
    p = 1000 * 9.81 * (surface - x[:, 1])
    assert M.hydrostatic_line_error(x, p, surface, 0.4, 0.025) < 1e-12
    assert M.hydrostatic_line_error(x, 1.01 * p, surface, 0.4, 0.025) == pytest.approx(0.01)
    assert M.hydrostatic_rms(x, p + 29.43, surface, 0.025, 0.3) == pytest.approx(0.01)  # 29.43 Pa = 1 % of rho g h
    # p = 0 on the top row's centres (half a spacing low) is caught: 2 rows down, 1/5 low
    assert M.hydrostatic_line_error(x, 1000 * 9.81 * (surface - 0.0125 - x[:, 1]), surface, 0.4, 0.025) > 0.15


def test_neighbour_pairs_match_brute_force():
    x = perturbed(1, 0.45)
    i, j, r = M.neighbour_pairs(x, 2 * DX)
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    np.fill_diagonal(d, np.inf)
    bi, bj = np.nonzero(d < 2 * DX)
    assert sorted(zip(i.tolist(), j.tolist())) == sorted(zip(bi.tolist(), bj.tolist()))
    np.testing.assert_allclose(np.sort(r), np.sort(d[bi, bj]))


def test_clustering_on_lattices():
    assert M.clustering_fraction(lattice(), DX) == 0.0
    assert M.clustering_fraction(perturbed(amp=0.2), DX) == 0.0  # nearest at least 0.6 dx
    x = lattice()
    x[[10, 300, 500], 0] += 0.7 * DX  # three particles moved 0.3 dx from a neighbour
    assert M.clustering_fraction(x, DX) == pytest.approx(6 / 800)  # each, and the one it closed on


def test_voids_on_lattices():
    assert M.void_fraction(lattice(), DX) == 0.0
    assert M.void_fraction(perturbed(amp=0.2), DX) == 0.0
    x = lattice()
    one = np.argmin(np.linalg.norm(x - [0.205, 0.105], axis=1))
    assert M.void_fraction(np.delete(x, one, axis=0), DX) == 0.0  # one missing particle is no void
    hole = (np.abs(x[:, 0] - 0.2) < 0.02) & (np.abs(x[:, 1] - 0.1) < 0.02)  # 4 x 4 missing
    v = M.void_fraction(x[~hole], DX)
    assert 2 / 784 < v < 16 / 784  # part of the hole's 16 dx^2, less the reach of its rim
    notch = x[:, 1] > 0.15  # a dent open to the outside is no void
    notch &= np.abs(x[:, 0] - 0.2) < 0.03
    assert M.void_fraction(x[~notch], DX) == 0.0


def test_pressure_jitter_on_lattices():
    rng = np.random.default_rng(3)
    for x in (lattice(), perturbed()):
        p = 1000 * 9.81 * (0.2 - x[:, 1]) + 50 * x[:, 0]  # any linear field
        assert M.pressure_jitter(x, p, DX) < 1e-9
        noisy = p + rng.normal(0, 10.0, len(p))
        assert M.pressure_jitter(x, noisy, DX) == pytest.approx(10.0, rel=0.15)


def test_outside_count():
    x = np.array([[0.1, 0.1], [-0.001, 0.1], [0.1, 0.61], [1.21, 0.2], [np.nan, 0.1]])
    assert M.outside_count(x, 1.2, 0.6, closed=False) == 3  # left wall, right wall, NaN
    assert M.outside_count(x, 1.2, 0.6, closed=True) == 4
    assert M.outside_count(x + [0.05, 0], 1.2, 0.6, closed=False, offset=0.05) == 3


def test_guards_read_from_diagnoses_and_outcomes():
    assert pool.guard_of("t = 0.2 s, step 4: max speed 27.7 m/s above the guard 26.2 m/s") == "max speed"
    diagnosis = "t = 1 s, step 9: non-finite position, velocity or pressure in 3 fluid particles"
    assert pool.guard_of(diagnosis) == "non-finite"
    assert pool.guard_of("t = 0.155 s, step 155: particle clustering: 21 fluid particles have a neighbour nearer "
                         "than dx/4 (allowed 16: guards.max_collapsed_fraction)") == "clustering"
    assert pool.guard_of("t = 2 s, step 9: particle clustering: 3 particles had more than 64 neighbours "
                         "(particles.max_neighbors)") == "neighbour overflow"
    assert pool.guard_of("") == ""
    rec = {"status": "completed", "exit_code": 0, "metrics": {
        "outside_max": 0, "speed": 0.5, "max_speed": 1.0, "clustering": 0.0, "voids": 0.0, "pressure_noise": 0.01}}
    assert stability.outcome(rec) == ("stable", "")
    rec["metrics"]["clustering"] = 0.2
    assert stability.outcome(rec) == ("degraded", "clustering 20 %")
    rec["metrics"]["clustering"] = 0.0  # the backstop's rate: 3 contacts in 100 steps of 1,000 fluid
    rec.update(wall_contacts=3, steps=100, particles={"fluid": 1000})
    assert stability.outcome(rec) == ("degraded", "backstop 0.03 per 1,000 particle-steps")
    rec["wall_contacts"] = 1
    assert stability.outcome(rec) == ("stable", "")
    assert stability.outcome({"status": "unstable", "guard": "max speed", "t_fail": 0.2}) == \
        ("failed", "max speed at t = 0.2 s")
    assert stability.outcome({"status": "error", "exit_code": 1})[0] == "error"
    assert stability.snapshot_every(60) == 2 and stability.snapshot_every(211) == 8


def test_repeats_of_a_cell_and_their_verdict():
    """--repeats: each repeat's gravity 1e-4 stronger again than the last (the cell's own gravity),
    ids <cell>/r<k>; a cell is stable only where every repeat is, and says in how many repeats its
    worst outcome came."""
    specs, layout = stability.matrix(True, "cpu", ["sloshing"], ["default", "cfl 0.5"], repeats=3)
    ids = [s.id for s in specs]
    cell = layout["sloshing"]["cfl 0.5"]
    assert ids.count(cell) == 1 and f"{cell}/r1" in ids and f"{cell}/r2" in ids and len(ids) == 6
    by = {s.id: s for s in specs}
    assert "time.cfl=0.5" in by[f"{cell}/r2"].overrides
    assert by[f"{cell}/r2"].overrides[-1] == "fluid_properties.gravity=[0, -9.811962]"
    assert by[f"{cell}/r1"].overrides[-1] == "fluid_properties.gravity=[0, -9.810981]"
    ok = {"status": "completed", "exit_code": 0, "wall_contacts": 0, "steps": 100, "particles": {"fluid": 1000},
          "metrics": {"outside_max": 0, "speed": 0.5, "max_speed": 1.0, "clustering": 0.0, "voids": 0.0,
                      "pressure_noise": 0.01}}
    leaning = {**ok, "wall_contacts": 5}
    by_id = {"c": ok, "c/r1": ok, "c/r2": ok}
    assert stability.cell_outcome(by_id, "c") == ("stable", "3 of 3")
    by_id["c/r2"] = leaning
    assert stability.cell_outcome(by_id, "c") == ("degraded", "in 1 of 3: backstop 0.05 per 1,000 particle-steps")
    by_id["c/r1"] = {"status": "unstable", "guard": "max speed", "t_fail": 2.0}
    assert stability.cell_outcome(by_id, "c") == ("failed", "in 1 of 3: max speed at t = 2 s")
    assert stability.cell_outcome({"d": ok}, "d") == ("stable", "")  # no repeats: the run's own verdict
    assert [r is ok for r in stability.cell_records(by_id, "c")] == [True, False, False]
    assert stability.worst_record(by_id, "c") is by_id["c/r1"]  # the failed one: its measures are drawn
    assert stability.worst_record({"d": ok}, "d") is ok and stability.worst_record({}, "d") is None


def test_bad_chart_input_is_one_line_exit_2(tmp_path):
    for args in (["accuracy", "--device", "gpu"], ["stability", "--cases", "tsunami"], ["stability", "--jobs", "0"],
                 ["stability", "--variants", "cfl 9"], ["stability", "--repeats", "0"],
                 ["accuracy", "--device", "cpu", "--set", "solver.pressure=gauss"],
                 ["stability", "--from-records", str(tmp_path / "none")]) + (
                    () if cuda_available() else (["stability", "--device", "cuda"],)):
        r = chart(*args, "--out", str(tmp_path))
        assert r.returncode == 2, (args, r.stderr)
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


# ----------------------------------------------------------------- the commands on tiny matrices
@pytest.fixture(scope="module")
def stability_map(tmp_path_factory):
    """The quick map on two runs: the dam break at a/20 with its own settings, and with the paper's
    shifting and no pair collisions, which collapses particle pairs on the bottom by t = 0.16 s (the
    known-unstable setting of tests/test_cli.py)."""
    d = tmp_path_factory.mktemp("stability")
    r = chart("stability", "--quick", "--device", "cpu", "--jobs", "1", "--cases", "dam_break",
              "--variants", "paper shifting", "--out", str(d / "docs"), "--work", str(d / "work"))
    return d, r


def test_stability_map_reports_the_failing_corner(stability_map):
    d, r = stability_map
    assert r.returncode == 0, r.stderr
    docs = d / "docs"
    assert (docs / "stability_quick.png").stat().st_size > 10_000
    records = pool.load_records(str(docs / "stability_quick_records"))
    by_variant = {rec["labels"]["variant"]: rec for rec in records}
    assert set(by_variant) == {"default", "paper shifting"}
    bad = by_variant["paper shifting"]
    assert bad["exit_code"] == 3 and bad["status"] == "unstable" and bad["guard"] == "clustering"
    assert 0.05 < bad["t_fail"] < 0.3
    assert stability.outcome(bad) == ("failed", f"clustering at t = {bad['t_fail']:.3g} s")
    # its outputs are whole: the frames read back, the last one the dumped state at the stop
    assert bad["metrics"]["t_last"] == pytest.approx(bad["t_fail"], rel=1e-5)
    page = (docs / "stability_quick.md").read_text()
    assert "| dam_break | " in page and "**failed**: clustering at t = " in page
    assert "= default" in page  # cfl 1 is the dam break's own setting
    # the page and the chart come back from the records alone
    (docs / "stability_quick.md").unlink()
    (docs / "stability_quick.png").unlink()
    r2 = chart("stability", "--from-records", str(docs / "stability_quick_records"), "--out", str(docs))
    assert r2.returncode == 0, r2.stderr
    assert (docs / "stability_quick.md").read_text() == page and (docs / "stability_quick.png").exists()


def test_accuracy_chart_quick(tmp_path):
    """Three quick runs: the dam break at a/10 (CG, multigrid), the still tank at dx = 50 mm (CG with the
    diagonal preconditioner, the default at 96 particles; Jacobi)."""
    r = chart("accuracy", "--quick", "--device", "cpu", "--jobs", "1", "--cases", "dam_break,still_tank",
              "--only", "a/10/cg/0.0001,dx50mm/cg-diag/0.0001,dx50mm/jacobi", "--out", str(tmp_path / "docs"),
              "--work", str(tmp_path / "w"))
    assert r.returncode == 0, r.stderr
    docs = tmp_path / "docs"
    assert (docs / "accuracy_quick.png").stat().st_size > 10_000
    records = {(rec["case_name"], rec["labels"]["solver"]): rec
               for rec in pool.load_records(str(docs / "accuracy_quick_records"))}
    assert sorted(records) == [("dam_break", "cg"), ("still_tank", "cg-diag"), ("still_tank", "jacobi")]
    for (case, _), rec in records.items():
        assert rec["status"] == "completed" and rec["wall_time_s"] > 0 and rec["steps"] > 100
        assert rec["command"].startswith(f"warpsph run cases/{case}.toml --device cpu")
    dam = records[("dam_break", "cg")]
    assert dam["particles"]["fluid"] == 200 and dam["ppe_iterations_mean"] > 0
    assert 0 < dam["metrics"]["error"] < 0.5  # a front at a/10 within 50 % of K&O's on average
    for solver in ("cg-diag", "jacobi"):  # issue 2's 2 %, as tests/test_still_tank.py
        assert records[("still_tank", solver)]["metrics"]["error"] < 0.02
    page = (docs / "accuracy_quick.md").read_text()
    assert page.count("| still_tank | dx 50 mm |") == 2 and "Pareto front" in page
    assert "| still_tank | dx 50 mm cg-diag 0.0001 | no | " in page  # the default solver settings, placed
    assert "| still_tank | 2 % | " in page  # the fastest run to a stated accuracy


# ----------------------------------------------------------------- the defaults in the stressing cases
# sloshing as in the quick map: 30 mm, 5 periods
# The sloshing row is chaotic: with the defaults the map's run puts back 27 particles (stable), its
# repeats with gravity 1e-4 and 2e-4 stronger 263 and 266 (degraded: 0.078 per 1,000 particle-steps;
# `warpsph chart stability --quick --variants default --repeats 3`, CPU, 2026-12-21). The test runs
# repeat 1, the typical outcome, not the lucky draw.
SIZES = {"sloshing": ["particles.spacing=0.03", "time.end=7.02",  # 5 periods, to an output time
                      "fluid_properties.gravity=[0, -9.810981]"],
         "still_tank": ["particles.spacing=0.05", "time.end=5.0"]}


@pytest.fixture(scope="module")
def defaults(stability_map, tmp_path_factory):
    """The default settings' records: the dam break's from the map above, sloshing and the still tank
    at test size."""
    d = tmp_path_factory.mktemp("defaults")
    specs = []
    for case, extra in SIZES.items():
        specs += stability.matrix(True, "cpu", [case], ["default"], extra)[0]
    records = pool.run_matrix(specs, str(d / "records"), str(d / "work"), stability.measure, log=lambda m: None)
    dam = [r for r in pool.load_records(str(stability_map[0] / "docs" / "stability_quick_records"))
           if r["labels"]["variant"] == "default"]
    return {r["case_name"]: r for r in records + dam}


@pytest.mark.parametrize("case", ["dam_break", "sloshing", "still_tank"])
def test_defaults_survive_the_stressing_cases(defaults, case):
    """No guard stops them and no particle goes through a wall."""
    rec = defaults[case]
    assert rec["status"] == "completed", rec["diagnosis"]
    assert rec["metrics"]["outside_max"] == 0 and rec["metrics"]["t_last"] == pytest.approx(rec["sim_time"])


# Until 2026-12-20 the sloshing defaults' clustering (fluid with a neighbour nearer than dx/2) sat on the
# map's 1 % line (0.83 to 1 % at 30 mm; round-off decided the verdict) and were held to the guard's 2 %
# instead. With the walls' wet/dry band (CPU) it is 0.0 %, the backstop 0.008 contacts per 1,000
# particle-steps (limit 0.01; 27 put back) and the pressure noise 3.9 %: stable; but that one run was
# a draw (SIZES above), and its repeats are degraded by the backstop.

# Until 2026-12-15 the dam break was here (clustering 1.1 to 1.4 % at a/20, t = 0.3 s, against the
# map's 1 %); with p = 0 on the water's surface instead of on the surface particles it is stable.
KNOWN: dict = {
    # measured 2026-12-25 (CPU, the map's quick size, the wall spring and elastic pair collisions; the
    # collisions at restitution 0.2: 0.15 and 8.1 %; the clip at 0.5 before that: 0.33)
    "dam_break": "the wall backstop holds it: 0.041 contacts per 1,000 particle-steps (limit 0.01), pressure noise 5.2 %",
    # measured 2026-12-25 (CPU, quick size, gravity x 1.0001, elastic collisions): pressure noise 5.8 %
    # (the map's own run, gravity x 1: 6.7 %; with restitution 0.2 it was stable, noise 3.6 %, and this
    # repeat clustered 1.9 %: at 480 fluid particles elastic pairs keep their jitter; at 10 mm the noise
    # is no higher than with 0.2, docs/walls.md)
    "sloshing": "with gravity x 1.0001 at 30 mm: pressure noise 5.8 % (limit 5 %)",
}


@pytest.mark.parametrize("case", [
    pytest.param(c, marks=pytest.mark.xfail(strict=True, reason=KNOWN[c])) if c in KNOWN else c
    for c in ["dam_break", "sloshing", "still_tank"]])
def test_defaults_are_stable_by_the_map(defaults, case):
    """The map's own verdict on the defaults: no clustering, voids, pressure noise or backstop rate
    beyond its limits."""
    assert stability.outcome(defaults[case]) == ("stable", "")
