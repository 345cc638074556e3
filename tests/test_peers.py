"""The peers' driver (benchmarks/peers): a tiny SPlisHSPlasH dam break and swayed tank, when the extra
is installed (``pip install -e ".[peers]"``; skipped otherwise), and the sway's theory and our side of it."""

import importlib.util
import math

import pytest

needs_peer = pytest.mark.skipif(importlib.util.find_spec("pysplishsplash") is None,
                                reason="pysplishsplash not installed (the peers extra)")


@needs_peer
def test_splishsplash_dam_break_record():
    from benchmarks.peers import splishsplash

    rec = splishsplash.run("dfsph", ratio=10, end=0.06, max_error=0.1, threads=1)
    assert rec["status"] == "completed", rec.get("stderr_tail")
    assert rec["particles"]["fluid"] > 150 and rec["steps"] > 5 and rec["wall_s"] > 0
    t, front = rec["t"], rec["front"]
    assert len(t) == len(front) >= 5
    assert 0.9 * 0.146 < front[0] < 1.1 * 0.146  # the column's edge (its seeding stops short of a by up to dx)
    assert front[-1] > front[0]  # the column collapses and the front moves out
    assert math.isnan(rec["ko_front_error"]["mean_abs"])  # 0.06 s does not reach K&O's T = 3


@needs_peer
def test_splishsplash_sway_record():
    """The swayed tank at 40 mm for 0.2 s of motion (after the 1 s of settling): our lattice (30 x 9),
    the box where our motion puts the tank at each sample (SPlisHSPlasH's own position read back), the
    wall elevations near the rest level and DFSPH's pressure near the probe about hydrostatic."""
    from benchmarks.peers import splishsplash

    rec = splishsplash.run("dfsph", 0, 0.2, 0.1, threads=1, problem="sway", spacing=0.04, period=2.0)
    assert rec["status"] == "completed", rec.get("stderr_tail")
    assert rec["case"] == "sway" and rec["particles"]["fluid"] == 270
    assert rec["steps"] > 5 and rec["wall_s"] > 0 and rec["settle_steps"] > 5
    t = rec["t"]
    assert len(t) >= 9 and all(len(rec[k]) == len(t) for k in ("tank_x", "eta_right", "eta_left", "p_probe"))
    tank = rec["tank"]
    for tt, x in zip(t, rec["tank_x"]):  # the box moved (float32 positions: 1e-6 m)
        assert x == pytest.approx(splishsplash.sway_motion(tt, tank["amplitude"], 2.0, 2.0)[0], abs=2e-6)
    assert rec["tank_x"][-1] > 1e-5
    assert all(abs(e) < 0.04 for e in rec["eta_right"] + rec["eta_left"])
    p = [v for v in rec["p_probe"] if v is not None]
    hydro = 1000 * 9.81 * (tank["depth"] - tank["probe_z"])
    assert len(p) == len(t) and 0.5 * hydro < sum(p) / len(p) < 1.5 * hydro
    assert math.isnan(rec["fit"]["eta_right"]["amplitude"])  # 0.2 s: no period to fit
    assert rec["theory"]["wall_elevation_m"] == pytest.approx(0.01723, rel=1e-3)


def test_ours_sway_record():
    """Our side of the sway: cases/sloshing.toml at 40 mm, T = 2 s, 0.2 s, sampled as the peer is."""
    from benchmarks.peers import splishsplash

    rec = splishsplash.run_ours_sway(0.2, spacing=0.04)
    assert rec["status"] == "completed" and rec["particles"]["fluid"] == 270 and rec["steps"] > 5
    assert len(rec["t"]) == 11 and rec["t"][-1] == pytest.approx(0.2)
    assert rec["tank_x"][-1] == pytest.approx(splishsplash.sway_motion(0.2, 0.015, 2.0, 2.0)[0], abs=1e-7)
    assert all(abs(e) < 0.01 for e in rec["eta_right"] + rec["eta_left"])  # still at rest (x = 0.01 mm)
    assert rec["p_wall_probe"][0] == pytest.approx(1000 * 9.81 * 0.06, rel=0.05)


def test_sway_pressure_series_meets_the_walls():
    """The pressure at any x (the peers' read point, two spacings in) is the wall series on the walls
    (-it on the left, +it on the right) and, slow, the rigid tank's rho A s^2 (x - L/2)."""
    from benchmarks.peers.splishsplash import pressure_amplitude
    from warpsph_studies.linear_sloshing import wall_pressure_amplitude

    s, a, L, h = math.pi, 0.015, 1.2, 0.36
    wall = wall_pressure_amplitude(0.3, s, a, L, h)
    assert pressure_amplitude(L, 0.3, s, a, L, h) == pytest.approx(wall, rel=1e-6)
    assert pressure_amplitude(0.0, 0.3, s, a, L, h) == pytest.approx(-wall, rel=1e-6)
    assert pressure_amplitude(L / 2, 0.1, s, a, L, h) == pytest.approx(0.0, abs=1e-9)
    slow = 1e-3
    assert pressure_amplitude(1.0, 0.2, slow, a, L, h) == pytest.approx(1000 * a * slow**2 * 0.4, rel=1e-5)


def test_linear_transient_meets_the_steady_elevation():
    """Linear theory from rest under our smooth start: after the ramp, the fit of the forced part is the
    steady series (the free mode 1 fitted beside it, at T_1), the left wall the right's negative."""
    import numpy as np

    from benchmarks.peers.splishsplash import linear_wall_elevation, sway_fit, sway_tank, sway_theory

    tank = sway_tank()
    t = np.arange(0.0, 6.0 + 1e-9, 0.02)
    eta = linear_wall_elevation(t, 2.0, tank)
    th = sway_theory(2.0, tank, 0.02)
    f = sway_fit(t, eta, 2.0, (2.0, 6.0), tank)
    assert f["sin_coefficient"] == pytest.approx(th["wall_elevation_m"], rel=0.01)
    assert abs(f["cos_coefficient"]) < 0.01 * th["wall_elevation_m"]
    assert f["free_mode_period_s"] == pytest.approx(th["mode1_period_s"], rel=0.01)
    assert f["fit_rms"] < 1e-4 and eta[0] == 0.0


def test_set_only_with_our_swayed_tank(capsys):
    """--set overrides our swayed tank's case for a second run; anywhere else it is a usage error
    (exit 2 with one line), not silently ignored."""
    from benchmarks.peers import splishsplash

    for argv in (["--set", "time.dt_max=0.005"], ["--problem", "sway", "--set", "time.dt_max=0.005"],
                 ["--problem", "dam_break", "--ours", "--set", "time.dt_max=0.005"]):
        with pytest.raises(SystemExit) as e:
            splishsplash.main(argv)
        assert e.value.code == 2
        assert "--set: only with --ours --problem sway" in capsys.readouterr().err
