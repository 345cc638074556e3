"""Koshizuka & Oka (1996) dam break: the front must converge as the time step falls.

The criterion (the projection issue, decided against a peer): not "within 5 % of K&O" (an independent
incompressible solver, SPlisHSPlasH DFSPH at 0.1 % density error, runs +4.9 to +19.9 % ahead of K&O
over T in [0.8, 2.7] on the same idealised problem: data/splishsplash-dfsph-dam-front.csv), but a
front that converges: cfl 0.1 against 0.4 within 3 % over K&O's points with T in [0.8, 2.7]
(and a/40 against a/80 within 2 %, measured in docs/time_step.md, too long for the suite).

Measured at a/40 (the test's size, CPU, `python -m benchmarks.front_convergence`), the front probe
(`min_neighbors = 2`: the water's edge, spray shed ahead of it not read) at K&O's T = 1.15, 1.54,
1.94, 2.32 with the pair collisions elastic (`collision_restitution = 1`, the default since
2026-12-25): 1.645, 2.030, 2.481, 2.966 a at cfl 0.4 and 1.633, 2.031, 2.484, 3.000 a at cfl 0.1
(largest change 1.2 %). With restitution 0.2 this failed (strict xfail until 2026-12-25): 2.945 against
3.075 a at T = 2.32 (4.4 %; the same runs on an H200 2.1 %: the late front moves with rounding by
about 2 %, so the 3 % bound has about 2 points of room). At a/20 the coarse size hides the defect,
so the test runs at a/40, about 80 s.
"""

import os

import numpy as np
import pytest

from conftest import DATA, ROOT

A = 0.146
G = 9.81


def _ko():
    return np.loadtxt(os.path.join(DATA, "koshizuka-oka-1996-front.csv"), delimiter=",", skiprows=2)


def _front(cfl: float, t_end: float):
    from warpsph.config import load_case
    from warpsph.simulation import Simulation

    case = load_case(os.path.join(ROOT, "cases", "dam_break.toml"),
                     ["particles.spacing=0.00365", "output.snapshots=false", f"time.cfl={cfl}"])
    sim = Simulation(case, "cpu")
    ts = np.arange(0.0, t_end + 1e-9, 0.005)
    fronts = []
    for t in ts:
        sim.advance(float(t))
        fronts.append(sim.probe_values()["front"])
    return ts * np.sqrt(2 * G / A), np.array(fronts) / A


def test_front_converges_as_the_time_step_falls(wp):
    ref = _ko()
    sel = (ref[:, 0] >= 0.8) & (ref[:, 0] <= 2.7)
    t_end = 2.75 / np.sqrt(2 * G / A)
    T4, Z4 = _front(0.4, t_end)
    T1, Z1 = _front(0.1, t_end)
    z4 = np.interp(ref[sel, 0], T4, Z4)
    z1 = np.interp(ref[sel, 0], T1, Z1)
    assert np.all(np.abs(z1 / z4 - 1.0) <= 0.03), z1 / z4 - 1.0


def test_the_dam_break_runs_through_the_impact_at_the_smallest_cfl(wp):
    """cfl 0.05 (the smallest the projection issue asks for), a/40, past the right wall's impact at
    t = 0.26 s: with the full correction at every step the run stopped on the speed guard at t = 0.270 s
    (inner rows among the sheets' surface particles meet the sheets' convergence as a pressure
    rho div / dt: a kick a step whatever dt, docs/time_step.md); `divergence_relaxation_time` with
    `divergence_relaxation_cfl` (the leftover removed over the default cfl's step) bounds it. About 3
    minutes on a CPU core."""
    from warpsph.config import load_case
    from warpsph.simulation import Simulation

    case = load_case(os.path.join(ROOT, "cases", "dam_break.toml"),
                     ["particles.spacing=0.00365", "output.snapshots=false", "time.cfl=0.05"])
    assert case.solver.divergence_relaxation_time > 0  # the default under test
    sim = Simulation(case, "cpu")
    sim.advance(0.285)  # raises Unstable if a guard trips
    assert sim.max_speed < 0.5 * sim.max_speed_guard, sim.max_speed
