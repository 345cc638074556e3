"""Baffles: built of wall and dummy particles, no fluid inside, water at rest beside them stays at rest
and hydrostatic; a thin plate (down to no thickness) holds two levels apart and no fluid goes through
it; a baffle that does not fit the tank is an error naming it."""

import math

import numpy as np
import pytest

from conftest import make_case

RHO, G, H = 1000.0, 9.81, 0.3


def test_layout_around_a_vertical_baffle(wp):
    from warpsph.builder import build_particles

    case = make_case(baffles=[{"kind": "vertical", "x": 0.4, "height": 0.15, "thickness": 0.1}])
    ps = build_particles(case)
    dx = case.particles.spacing
    x = ps.x
    fluid = x[: ps.n_fluid]
    inside = (np.abs(fluid[:, 0] - 0.4) < 0.05) & (fluid[:, 1] < 0.15)
    assert not inside.any()  # no fluid seeded in the solid
    solid = x[ps.n_fluid:]
    in_baffle = (np.abs(solid[:, 0] - 0.4) < 0.05) & (solid[:, 1] > 0) & (solid[:, 1] < 0.15)
    assert in_baffle.sum() == 4 * 6  # four cells thick (4 dx = 0.1 m: no thin plate), six high (0.15 m)
    # every dummy's wall particle is a neighbour on the lattice
    d = x[ps.n_fluid + ps.n_wall:] - x[ps.dummy_wall]
    assert np.all(np.abs(d).max(axis=1) <= ps.dummy_rows * dx + 1e-9)
    # normals of the baffle's walls point into the fluid
    walls = x[ps.n_fluid: ps.n_fluid + ps.n_wall]
    left = (np.abs(walls[:, 0] - 0.3625) < 1e-9) & (walls[:, 1] > 0) & (walls[:, 1] < 0.12)
    assert np.allclose(ps.wall_normal[left], [-1.0, 0.0])


@pytest.mark.parametrize("t", [0.0, 0.1])  # thin plates (the default), four spacings
def test_still_water_beside_baffles(wp, t):
    from warpsph.simulation import Simulation

    case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.3]}],
                     baffles=[{"kind": "vertical", "x": 0.4, "height": 0.15, "thickness": t},
                              {"kind": "horizontal", "side": "right", "y": 0.1, "length": 0.2, "thickness": t}])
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
    assert int(sim.state.wall_contacts.numpy()[0]) == 0


def test_still_water_beside_thin_plates_with_the_wall_spring(wp):
    """The same two plates of no thickness with the backstop's clip at a quarter spacing and the
    damped wall spring in its place (with the correction floor and the volume term): the water stays
    at rest for 1 s and nothing is put back. Measured (CPU): 1.2e-5 m/s; before the floor worked on
    the singular values and the sight lines through a plate's end were freed of round-off,
    0.28 m/s (the particles flanking the horizontal plate's end crept to it and jumped)."""
    from warpsph.simulation import Simulation

    case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.3]}],
                     baffles=[{"kind": "vertical", "x": 0.4, "height": 0.15, "thickness": 0.0},
                              {"kind": "horizontal", "side": "right", "y": 0.1, "length": 0.2, "thickness": 0.0}],
                     solver={"wall_clip_distance": 0.25, "wall_spring_frequency": 1000.0, "wall_spring_damping": 3.0,
                             "correction_floor": 0.6, "volume_relaxation_time": 0.5})
    sim = Simulation(case, "cpu")
    x0 = sim.particles()["x"][: sim.model.n_fluid].copy()
    sim.advance(1.0)
    d = sim.particles()
    nf, dx = sim.model.n_fluid, sim.model.dx
    assert np.linalg.norm(d["v"][:nf], axis=1).max() < 1e-3 * math.sqrt(G * 0.3)
    assert np.abs(d["x"][:nf] - x0).max() < 0.01 * dx
    assert int(sim.state.wall_contacts.numpy()[0]) == 0


@pytest.mark.parametrize("baffle, key", [
    ({"kind": "vertical", "x": 0.4, "height": 0.5}, "baffles[0]"),
    ({"kind": "horizontal", "side": "left", "y": 0.2, "length": 0.9}, "baffles[0]"),
    ({"kind": "vertical", "x": 0.4, "height": 0.01}, "baffles[0]"),  # shorter than one spacing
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


@pytest.mark.parametrize("rows", [0, 1, 4])  # a plate of no thickness, one spacing (thin plates), four
def test_a_baffle_holds_two_levels_apart(wp, rows):
    """Still water 0.2 m deep left of a tall vertical baffle, 0.1 m right: each face carries its own
    side's hydrostatic pressure and the fluid stays at rest. Net horizontal force on the baffle:
    rho g (h_l^2 - h_r^2) / 2 with h the depth asked for on each side (p = 0 on the water's surface,
    as in the still tank); 2 %. A baffle thinner than four spacings is a thin plate, each side
    seeing its own walls: with both sides' walls in sight the far face's pressure reaches through
    (measured: the fluid crosses a plate of no thickness and the force falls from 147 to -102 N/m
    in 0.2 s)."""
    from warpsph.simulation import Simulation

    dx = 0.0125
    x_b = 0.2 + (dx / 2 if rows % 2 else 0.0)  # an odd count of spacings: the centre on a cell's
    case = make_case(particles={"spacing": dx}, tank={"length": 0.4, "height": 0.35},
                     fluid=[{"min": [0.0, 0.0], "max": [0.2, 0.2]}, {"min": [0.2, 0.0], "max": [0.4, 0.1]}],
                     baffles=[{"kind": "vertical", "x": x_b, "height": 0.3, "thickness": rows * dx}],
                     probes=[{"name": "baffle", "kind": "force", "group": "baffle:0"},
                             {"name": "p_l", "kind": "pressure", "position": [0.2 - (1e-3 if rows == 0 else 0.0), 0.05]},
                             {"name": "p_r", "kind": "pressure", "position": [0.2 + rows * dx, 0.05]}])  # faces
    sim = Simulation(case, "cpu")
    assert len(sim.model.thin_plates) == (1 if rows < 4 else 0)
    x0 = sim.particles_init.x[: sim.model.n_fluid]
    left = x0[:, 0] < 0.2
    assert left.sum() == 16 * 16 - (2 * 16 if rows == 4 else 0)  # the four-spacing one takes two columns
    y_l, y_r = 0.2, 0.1
    sim.advance(0.5)
    d = sim.particles()
    nf = sim.model.n_fluid
    x, v = d["x"][:nf], d["v"][:nf]
    assert (x[:, 0] < 0.2).sum() == left.sum()  # nothing went through or over
    assert np.linalg.norm(v, axis=1).max() < 0.01 * math.sqrt(G * 0.2)
    pv = sim.probe_values()
    assert pv["baffle_fx"] == pytest.approx(RHO * G * (y_l**2 - y_r**2) / 2, rel=0.02)
    if rows < 4:  # a point on a thin plate's face reads its own side (on a plate of no thickness: +x)
        assert pv["p_r"] == pytest.approx(RHO * G * (y_r - 0.05), rel=0.02)
        assert pv["p_l"] == pytest.approx(RHO * G * (y_l - 0.05), rel=0.02)


def test_thin_plate_layout(wp):
    """A plate of no thickness takes no fluid cell and gives each side a full set of wall and dummy
    particles (those of a four-spacing baffle whose face is the plate), tagged with its side; one of
    one spacing takes one column of fluid cells."""
    from warpsph.builder import build_particles

    dx = 0.025
    plain = build_particles(make_case())
    for rows, lost in ((0, 0), (1, 6)):
        case = make_case(baffles=[{"kind": "vertical", "x": 0.4 + (dx / 2 if rows else 0.0), "height": 0.15,
                                   "thickness": rows * dx}])
        ps = build_particles(case)
        assert plain.n_fluid - ps.n_fluid == lost  # the plate's 0.15 m: 6 cells of the column
        tags = ps.side_tag
        for side in (0, 1):
            mine = ps.x[tags == 1 + side]
            assert len(mine) > 0
            face = 0.4 if side == 0 else 0.4 + rows * dx  # walls on the face, dummies behind it
            assert np.all(np.abs(mine[:, 0] - face) < 4 * dx)
            assert np.all(mine[:, 1] < 0.15 + 3 * dx)  # past the free end as far as the support reaches
        walls = ps.x[ps.n_fluid: ps.n_fluid + ps.n_wall]
        wt = tags[ps.n_fluid: ps.n_fluid + ps.n_wall]
        face0 = (wt == 1) & np.isclose(walls[:, 0], 0.4 + dx / 2) & (walls[:, 1] > 0) & (walls[:, 1] < 0.125)
        assert face0.sum() == 5 and np.allclose(ps.wall_normal[face0], [-1.0, 0.0])
        past = (wt > 0) & (walls[:, 1] > 0.15)  # the plate's shadow past its top: wet whatever the height
        assert past.any() and np.all(ps.wall_wet[past] == 1) and not np.any(ps.wall_wet[(wt > 0) & ~past])
        assert np.all(tags[ps.dummy_wall] == tags[ps.n_fluid + ps.n_wall:])  # a dummy's wall: its own set


def test_no_fluid_through_a_thin_plate_in_a_sloshing_run(wp):
    """The paper's tank at 30 mm with its vertical baffle of D/L = 0.5 as a plate of no thickness,
    swayed near resonance for two periods: no particle's step takes it through the plate (the
    backstop's count of steps that end past the plate's mid-line), and the fluid stays on its side
    of the plate unless it went over the top (checked each 0.1 s)."""
    import os

    from warpsph.config import load_case
    from warpsph.simulation import Simulation

    here = os.path.dirname(__file__)
    case = load_case(os.path.join(here, "..", "cases", "paper", "vertical_D050.toml"),
                     overrides=["particles.spacing=0.03", "time.end=2.808"])
    assert case.baffles[0].thickness == 0.0
    sim = Simulation(case, "cpu")
    nf = sim.model.n_fluid
    side = sim.particles_init.x[:nf, 0] < 0.6
    over = np.zeros(nf, dtype=bool)
    t = 0.0
    while t < 2.808 - 1e-9:
        t = min(2.808, t + 0.1)
        sim.advance(t)
        x = sim.particles()["x"][:nf]
        off = float(sim.state.tank_offset.numpy()[0][0])
        over |= x[:, 1] > 0.3
        crossed = ((x[:, 0] - off < 0.6) != side) & ~over
        assert not crossed.any(), (t, int(crossed.sum()))
    assert int(sim.state.wall_contacts.numpy()[2]) == 0
