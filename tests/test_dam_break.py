"""Koshizuka & Oka (1996) dam break: the front Z/a against T = t sqrt(2 g / a), within 5 % over
T in [0.8, 3.0] (issue 2's criterion), at test size a / 20.

Known failure (xfail, strict so that a fix shows up): with the case's cfl = 1 the run completes, but
the front runs ahead of K&O's data (measured at a/20, SPS: +5 % at T = 0.77, +10 % at 1.15, +8 % at
1.94, +16 % at 2.72; at a/40 +6 to +17 %), like an inviscid front. See docs/dam_break.md.
"""

import os

import numpy as np
import pytest

from conftest import ROOT, SHARED

A = 0.146
G = 9.81


def _ko():
    return np.loadtxt(os.path.join(SHARED, "data", "koshizuka-oka-1996-front.csv"), delimiter=",", skiprows=2)


@pytest.mark.xfail(strict=True, reason="front 5-17 % ahead of Koshizuka & Oka (docs/dam_break.md)")
def test_front_matches_koshizuka_oka(wp):
    from warpsph.config import load_case
    from warpsph.runner import Simulation

    case = load_case(os.path.join(ROOT, "cases", "dam_break.toml"),
                     ["particles.spacing=0.0073", "output.snapshots=false"])
    sim = Simulation(case, "cpu")
    ts = np.arange(0.0, 3.05 / np.sqrt(2 * G / A), 0.005)
    fronts = []
    for t in ts:
        sim.advance(float(t))
        fronts.append(sim.probe_values()["front"])
    T = ts * np.sqrt(2 * G / A)
    Z = np.array(fronts) / A
    ref = _ko()
    sel = (ref[:, 0] >= 0.8) & (ref[:, 0] <= 3.0)
    err = np.interp(ref[sel, 0], T, Z) / ref[sel, 1] - 1.0
    assert np.all(np.abs(err) <= 0.05), err
