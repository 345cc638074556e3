"""Koshizuka & Oka (1996) dam break: the front Z/a against T = t sqrt(2 g / a), within 5 % over
T in [0.8, 3.0] (issue 2's criterion), at test size a / 20.

Known failure (xfail, strict so that a fix shows up): the run does not yet survive to T = 3; fluid
is driven into the bottom wall behind the toe (the wall backstop counts thousands of contacts) and
the run blows up near T = 2.3 at a / 20 (T = 1.8 at a / 40). Up to T = 2 the front runs 8-10 %
ahead of K&O's data. See the README, "Status".
"""

import os

import numpy as np
import pytest

from conftest import ROOT, SHARED

A = 0.146
G = 9.81


def _ko():
    return np.loadtxt(os.path.join(SHARED, "data", "koshizuka-oka-1996-front.csv"), delimiter=",", skiprows=2)


@pytest.mark.xfail(strict=True, reason="dam break not yet stable to T = 3 (wall penetration behind the toe)")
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
