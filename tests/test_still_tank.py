"""Still tank: the water stays hydrostatic and still, against the depth the case asked for.

The reference is rho g (H - y) with H the fluid block's top (0.3 m), the water's surface: p = 0
there, half a spacing above the top particle row (``[solver] surface_pressure = "depth"``). Checked at
every particle row from 0.1 H to 0.9 H, at three spacings, in an open and a closed tank; the wall
probes from 0.1 H to 0.8 H (higher up a probe's support is cut by the surface).
Measured (CPU, 1 s): particles within 0.9 % (dx = 25 mm, at 0.9 H) and 0.6 % (12.5 mm); probes
within 0.7 % up to 0.8 H. With p = 0 on the surface particles' centres ("zero") the same rows read
5 % low at 0.1 H and 33 % low at 0.9 H (dx = 25 mm).
"""

import math

import numpy as np
import pytest

from conftest import make_case

RHO, G, H = 1000.0, 9.81, 0.3
HEIGHTS = (0.1, 0.3, 0.5, 0.7, 0.8)


@pytest.mark.parametrize("dx, closed", [(0.025, False), (0.02, True), (0.0125, False)])
def test_still_tank_stays_hydrostatic_and_still(wp, dx, closed):
    from warpsph.simulation import Simulation

    case = make_case(
        time={"end": 1.0, "output_interval": 0.5},
        particles={"spacing": dx},
        tank={"length": 0.8, "height": 0.4, "closed": closed},
        probes=[{"name": f"p{k}", "kind": "pressure", "position": [0.8, f * H]} for k, f in enumerate(HEIGHTS)]
        + [{"name": "surface", "kind": "wave_gauge", "x": 0.4}],
    )
    sim = Simulation(case, "cpu")
    sim.advance(1.0)
    d = sim.particles()
    nf = sim.model.n_fluid
    x, v, p = d["x"][:nf], d["v"][:nf], d["p"][:nf]
    # every particle from 0.1 H to 0.9 H, against the water's nominal surface H
    band = (x[:, 1] >= 0.1 * H - 0.5 * dx) & (x[:, 1] <= 0.9 * H + 0.5 * dx)
    assert band.sum() >= 50
    ref = RHO * G * (H - x[band, 1])
    err = np.abs(p[band] - ref) / ref
    assert err.max() <= 0.01, f"worst {err.max():.4f} at y = {x[band, 1][np.argmax(err)]:.4f} m"
    # still: max speed below 1 % of sqrt(g h)
    speed = np.linalg.norm(v, axis=1)
    assert speed.max() < 0.01 * math.sqrt(G * H)
    # no particle crossed a wall (the fluid lattice starts dx/2 inside; allow a quarter spacing)
    assert x[:, 0].min() > 0.25 * dx and x[:, 0].max() < 0.8 - 0.25 * dx and x[:, 1].min() > 0.25 * dx
    assert int(sim.state.wall_contacts.numpy()[0]) == 0
    # the right wall's probes and the surface gauge
    probes = sim.probe_values()
    for k, f in enumerate(HEIGHTS):
        expected = RHO * G * H * (1.0 - f)
        assert abs(probes[f"p{k}"] - expected) <= 0.01 * expected, (f, probes[f"p{k}"], expected)
    assert abs(probes["surface"] - H) < 0.25 * dx



@pytest.mark.parametrize("extra", [0.4, 0.6, 0.85])
def test_a_tank_of_no_whole_spacings_holds_still_water_without_the_backstop(wp, extra):
    """A tank 0.8 m + 0.4, 0.6 or 0.85 spacings long, its water as long: the lattice holds whole
    spacings (32, 33, 33), so the right wall's face stands at 0.8 or 0.825 m, not at the length asked
    for. The backstop and the wall spring keep the fluid off that face: in 0.3 s of still water
    nothing is put back or sprung, and the clip (at half a spacing, where a lattice's first row
    stands: it acts on still water, rounding decides) acts no more than in the 0.8 m tank. Measured
    with the nominal face: at 0.6 the last column stood 0.1 spacings off it and 2,703 particle-steps
    were put back; at 0.85 it stands 0.35 spacings off, inside the spring's reach (a random case of
    CI's seed 0 at 10.85 mm: 0.38 spacings, the spring acting from the first step)."""
    from warpsph.simulation import Simulation

    dx = 0.025
    clips = {}
    for length in (0.8, 0.8 + extra * dx):
        for spring in (0.0, 1000.0):
            solver = {"wall_clip_distance": 0.25, "wall_spring_frequency": spring} if spring else {}
            case = make_case(tank={"length": length, "height": 0.5}, fluid=[{"min": [0.0, 0.0], "max": [length, 0.3]}],
                             particles={"spacing": dx}, solver=solver, time={"end": 0.3, "output_interval": 0.1})
            sim = Simulation(case, "cpu")
            assert sim.model.face_length == pytest.approx(round(length / dx) * dx)
            sim.advance(0.3)
            crutches = sim._crutch_scalars()
            assert int(sim.state.wall_contacts.numpy()[0]) == 0, (length, solver)
            assert crutches["wall_springs"] == 0, (length, solver, crutches)
            if not spring:
                clips[length] = crutches["wall_clips"]
    assert clips[0.8 + extra * dx] <= 1.1 * clips[0.8] + 10, clips
