"""Still tank: after 2 s the water is still hydrostatic and still, and no particle crossed a wall.

Test size: 0.8 m x 0.4 m tank, 0.3 m of water at dx = 0.025 m (384 fluid particles).
The discrete free surface is the top particle row, where p = 0 is imposed (half a spacing below the
water's nominal surface h); the hydrostatic reference is therefore rho g (y_top - y). Against the
nominal h the pressure is lower by rho g dx / 2 everywhere (checked too).
"""

import math

import numpy as np

from conftest import make_case

RHO, G, H = 1000.0, 9.81, 0.3


def test_still_tank_stays_hydrostatic_and_still(wp):
    from warpsph.runner import Simulation

    case = make_case(
        time={"end": 2.0, "output_interval": 0.5},
        probes=[{"name": "p_bottom", "kind": "pressure", "position": [0.4, 0.0]},
                {"name": "surface", "kind": "wave_gauge", "x": 0.4}],
    )
    sim = Simulation(case, "cpu")
    sim.advance(2.0)
    d = sim.particles()
    nf, dx = sim.model.n_fluid, sim.model.dx
    x, v, p = d["x"][:nf], d["v"][:nf], d["p"][:nf]
    y_top = sim.particles_init.x[:nf, 1].max()
    # pressure on the vertical line at mid-tank, below the top row
    line = (np.abs(x[:, 0] - 0.4) < 0.6 * dx) & (x[:, 1] < y_top - 0.5 * dx)
    assert line.sum() >= 10
    ref = RHO * G * (y_top - x[line, 1])
    assert np.all(np.abs(p[line] - ref) <= 0.02 * ref)
    ref_nominal = RHO * G * (H - x[line, 1])
    assert np.all(np.abs(p[line] - ref_nominal) <= 0.02 * ref_nominal + RHO * G * dx / 2)
    # still: max speed below 1 % of sqrt(g h)
    speed = np.linalg.norm(v, axis=1)
    assert speed.max() < 0.01 * math.sqrt(G * H)
    # no particle crossed a wall (the fluid lattice starts dx/2 inside; allow a quarter spacing)
    assert x[:, 0].min() > 0.25 * dx and x[:, 0].max() < 0.8 - 0.25 * dx and x[:, 1].min() > 0.25 * dx
    # probes: bottom pressure and surface height
    probes = sim.probe_values()
    assert abs(probes["p_bottom"] - RHO * G * (y_top - 0.0)) < 0.02 * RHO * G * H
    assert abs(probes["surface"] - H) < 0.25 * dx
