"""Baffles: built of wall and dummy particles, no fluid inside, water at rest beside them stays at rest
and hydrostatic; a baffle that does not fit the tank is an error naming it."""

import math

import numpy as np
import pytest

from conftest import make_case

RHO, G, H = 1000.0, 9.81, 0.3


def test_layout_around_a_vertical_baffle(wp):
    from warpsph.builder import build_particles

    case = make_case(baffles=[{"kind": "vertical", "x": 0.4, "height": 0.15}])
    ps = build_particles(case)
    dx = case.particles.spacing
    x = ps.x
    fluid = x[: ps.n_fluid]
    inside = (np.abs(fluid[:, 0] - 0.4) < 0.05) & (fluid[:, 1] < 0.15)
    assert not inside.any()  # no fluid seeded in the solid
    solid = x[ps.n_fluid:]
    in_baffle = (np.abs(solid[:, 0] - 0.4) < 0.05) & (solid[:, 1] > 0) & (solid[:, 1] < 0.15)
    assert in_baffle.sum() == 4 * 6  # four cells thick (the default, 4 dx = 0.1 m), six high (0.15 m)
    # every dummy's wall particle is a neighbour on the lattice
    d = x[ps.n_fluid + ps.n_wall:] - x[ps.dummy_wall]
    assert np.all(np.abs(d).max(axis=1) <= ps.dummy_rows * dx + 1e-9)
    # normals of the baffle's walls point into the fluid
    walls = x[ps.n_fluid: ps.n_fluid + ps.n_wall]
    left = (np.abs(walls[:, 0] - 0.3625) < 1e-9) & (walls[:, 1] > 0) & (walls[:, 1] < 0.12)
    assert np.allclose(ps.wall_normal[left], [-1.0, 0.0])


def test_still_water_beside_baffles(wp):
    from warpsph.runner import Simulation

    case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.3]}],
                     baffles=[{"kind": "vertical", "x": 0.4, "height": 0.15},
                              {"kind": "horizontal", "side": "right", "y": 0.1, "length": 0.2}])
    sim = Simulation(case, "cpu")
    sim.advance(1.0)
    d = sim.particles()
    nf, dx = sim.model.n_fluid, sim.model.dx
    x, v, p = d["x"][:nf], d["v"][:nf], d["p"][:nf]
    assert np.linalg.norm(v, axis=1).max() < 0.01 * math.sqrt(G * 0.3)
    # the reference is the depth the case asked for: the fluid block's top, H = 0.3 m (p = 0 on the
    # water's surface, dx / 2 above the top row). Beside the vertical baffle, and above and below the
    # horizontal one (its underside is a ceiling: the pressure there is still rho g (H - y)).
    # Measured (CPU): 0.2 % at most.
    for x_line in (0.3375, 0.7125):
        line = (np.abs(x[:, 0] - x_line) < 0.6 * dx) & (x[:, 1] < H - dx)
        ref = RHO * G * (H - x[line, 1])
        err = np.abs(p[line] - ref) / ref
        assert line.sum() > 5 and err.max() <= 0.01, (x_line, err.max())
    assert int(sim.solver.wall_contacts.numpy()[0]) == 0


@pytest.mark.parametrize("baffle, key", [
    ({"kind": "vertical", "x": 0.4, "height": 0.5}, "baffles[0]"),
    ({"kind": "horizontal", "side": "left", "y": 0.2, "length": 0.9}, "baffles[0]"),
    ({"kind": "vertical", "x": 0.4, "height": 0.1, "thickness": 0.01}, "baffles[0].thickness"),
])
def test_baffle_that_does_not_fit(baffle, key):
    from warpsph.config import CaseError

    with pytest.raises(CaseError) as err:
        make_case(baffles=[baffle])
    assert key in str(err.value)


def test_fluid_inside_a_baffle_is_an_error():
    from warpsph.config import CaseError

    with pytest.raises(CaseError) as err:
        make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.3]}, {"min": [0.36, 0.02], "max": [0.44, 0.1]}],
                  baffles=[{"kind": "plate", "min": [0.35, 0.0], "max": [0.45, 0.12]}])
    assert "fluid[1].min" in str(err.value) and "baffles[0]" in str(err.value)


def test_closed_tank_has_a_lid(wp):
    from warpsph.builder import build_particles

    case = make_case(tank={"length": 0.8, "height": 0.4, "closed": True})
    ps = build_particles(case)
    solid = ps.x[ps.n_fluid:]
    lid = solid[:, 1] > 0.4
    assert lid.sum() == (32 + 2 * 3) * 3  # three rows above the lid line, across the tank and its side walls
    walls = ps.x[ps.n_fluid: ps.n_fluid + ps.n_wall]
    row = np.isclose(walls[:, 1], 0.4125) & (walls[:, 0] > 0) & (walls[:, 0] < 0.8)
    assert np.allclose(ps.wall_normal[row], [0.0, -1.0])


def test_a_baffle_holds_two_levels_apart(wp):
    """Still water 0.2 m deep left of a tall vertical baffle of the default thickness (4 dx), 0.1 m
    right: each face carries its own side's hydrostatic pressure and the fluid stays at rest. Net
    horizontal force on the baffle: rho g (h_l^2 - h_r^2) / 2 with h the depth asked for on each side
    (p = 0 on the water's surface, as in the still tank); 2 %. (A two-row baffle let the far face's
    pressure through: config.baffle_min_rows.)"""
    from warpsph.runner import Simulation

    dx = 0.0125
    case = make_case(particles={"spacing": dx}, tank={"length": 0.4, "height": 0.35},
                     fluid=[{"min": [0.0, 0.0], "max": [0.175, 0.2]}, {"min": [0.225, 0.0], "max": [0.4, 0.1]}],
                     baffles=[{"kind": "vertical", "x": 0.2, "height": 0.3}],
                     probes=[{"name": "baffle", "kind": "force", "group": "baffle:0"}])
    sim = Simulation(case, "cpu")
    x0 = sim.particles_init.x[: sim.model.n_fluid]
    left = x0[:, 0] < 0.2
    y_l, y_r = 0.2, 0.1
    sim.advance(0.5)
    d = sim.particles()
    nf = sim.model.n_fluid
    x, v = d["x"][:nf], d["v"][:nf]
    assert (x[:, 0] < 0.2).sum() == left.sum()  # nothing went through or over
    assert np.linalg.norm(v, axis=1).max() < 0.01 * math.sqrt(G * 0.2)
    fx = sim.probe_values()["baffle_fx"]
    assert fx == pytest.approx(RHO * G * (y_l**2 - y_r**2) / 2, rel=0.02)


def test_a_two_row_baffle_is_too_thin():
    from warpsph.config import CaseError

    with pytest.raises(CaseError, match=r"baffles\[0\]\.thickness = 0\.05: .*thinner than 4 particle spacings"):
        make_case(baffles=[{"kind": "vertical", "x": 0.4, "height": 0.15, "thickness": 0.05}])
