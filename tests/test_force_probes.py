"""Force probes: the fluid's pressure force on a wall group, against hydrostatics.

On the lattice each wall particle carries its wetted faces (dx each), so the force is the midpoint
sum of -p n dx along the wall. The references are the physical ones:
- p = 0 on the water's surface H (as in tests/test_still_tank.py), so a vertical wall's force is
  rho g H^2 / 2: the midpoint sum of the linear profile over the wall's wetted rows is exact;
- a horizontal face's wall particles sit half a spacing inside the solid, where the hydrostatic
  extension reads rho g (H - y_face): the bottom's force is -rho g H L.
The bounds are 1 % of the force. (With p = 0 on the top row's centres, the old condition, a vertical
wall read rho g H (H - dx) / 2, 8 % low at dx / H = 1 / 12: these tests fail on it.)
"""

import numpy as np
import pytest

from conftest import make_case

RHO, G, H, L, DX = 1000.0, 9.81, 0.3, 0.8, 0.025


@pytest.mark.parametrize("t", [0.0, DX, 4 * DX])  # thin plates (no thickness, one spacing), four spacings
def test_wall_faces_tile_the_wetted_outline(t):
    """Each wetted face once: a thin plate's two sides have their own walls, and only the plate's
    own faces carry area (half its end face from each side)."""
    from warpsph.builder import BAFFLE0, TANK_BOTTOM, TANK_LEFT, TANK_LID, TANK_RIGHT, build_particles

    x = 0.4 + (DX / 2 if round(t / DX) % 2 else 0.0)
    case = make_case(tank={"length": L, "height": 0.4, "closed": True},
                     baffles=[{"kind": "vertical", "x": x, "height": 0.15, "thickness": t}])
    ps = build_particles(case)
    face, group = ps.wall_face, ps.wall_group
    length = {g: np.abs(face[group == g]).sum() for g in (TANK_LEFT, TANK_RIGHT, TANK_BOTTOM, TANK_LID, BAFFLE0)}
    assert length[TANK_LEFT] == pytest.approx(0.4) and length[TANK_RIGHT] == pytest.approx(0.4)
    assert length[TANK_BOTTOM] == pytest.approx(L - t) and length[TANK_LID] == pytest.approx(L)
    assert length[BAFFLE0] == pytest.approx(2 * 0.15 + t)
    # faces point into the fluid: the sides towards the middle, the bottom up, the lid down
    assert np.all(face[group == TANK_LEFT, 0] >= 0) and np.all(face[group == TANK_RIGHT, 0] <= 0)
    assert np.all(face[group == TANK_BOTTOM, 1] >= 0) and np.all(face[group == TANK_LID, 1] <= 0)
    # a closed outline: the faces of all solids sum to zero
    assert np.allclose(face.sum(axis=0), 0.0, atol=1e-12)


def _forces(sim):
    v = sim.probe_values()
    return {k[:-3]: np.array([v[k], v[k[:-3] + "_fy"]]) for k in v if k.endswith("_fx")}


def test_hydrostatic_forces_on_the_tank(wp):
    from warpsph.simulation import Simulation

    case = make_case(time={"end": 1.0, "output_interval": 0.5}, probes=[
        {"name": "tank", "kind": "force"},
        {"name": "right", "kind": "force", "group": "tank:right"},
        {"name": "left", "kind": "force", "group": "tank:left"},
        {"name": "bottom", "kind": "force", "group": "tank:bottom"}])
    sim = Simulation(case, "cpu")
    assert sim.probes.names == ["tank_fx", "tank_fy", "right_fx", "right_fy", "left_fx", "left_fy",
                                "bottom_fx", "bottom_fy"]
    assert set(sim.probes.units) == {"N/m"}
    sim.advance(1.0)
    f = _forces(sim)
    side = RHO * G * H**2 / 2  # 441 N/m
    assert f["right"][0] == pytest.approx(RHO * G * H * H / 2, rel=0.01)  # the wall pushed outwards (+x)
    assert abs(f["right"][0] - side) <= (DX / H + 0.01) * side  # against the nominal depth
    assert f["left"][0] == pytest.approx(-f["right"][0], rel=0.01)
    assert f["bottom"][1] == pytest.approx(-RHO * G * H * L, rel=0.01)  # the fluid pushes the bottom down
    assert abs(f["right"][1]) < 1e-6 * side and abs(f["bottom"][0]) < 1e-6 * side
    assert abs(f["tank"][0]) <= 0.01 * side  # the sides balance
    assert f["tank"][1] == pytest.approx(-RHO * G * sim.model.n_fluid * DX**2, rel=0.01)  # the weight


@pytest.mark.parametrize("t", [0.0, DX, 4 * DX])
def test_vertical_baffle_in_still_water(wp, t):
    """Equal depths both sides: no net horizontal force. On top of it (y = D), rho g (H - D) t."""
    from warpsph.simulation import Simulation

    D = 0.15
    case = make_case(time={"end": 1.0, "output_interval": 0.5},
                     baffles=[{"kind": "vertical", "x": 0.4 + (DX / 2 if round(t / DX) % 2 else 0.0), "height": D,
                               "thickness": t}],
                     probes=[{"name": "baffle", "kind": "force", "group": "baffle:0"}])
    sim = Simulation(case, "cpu")
    sim.advance(1.0)
    fx, fy = _forces(sim)["baffle"]
    face = RHO * G * (H * D - D**2 / 2)  # one face's push, 331 N/m
    assert abs(fx) <= 0.01 * face
    assert fy == pytest.approx(-RHO * G * (H - D) * t, rel=0.01, abs=1e-3)


def test_force_columns_in_the_run_outputs(wp, tmp_path):
    import json

    from warpsph.io.outputs import read_probes
    from warpsph.runner import Run

    case = make_case(time={"end": 0.02, "output_interval": 0.01},
                     probes=[{"name": "p", "kind": "pressure", "position": [0.8, 0.1]},
                             {"name": "F", "kind": "force", "group": "tank:right"}])
    assert Run(case, str(tmp_path), device="cpu", quiet=True).execute() == 0
    table = read_probes(tmp_path / "probes.csv")
    assert list(table) == ["t", "p", "F_fx", "F_fy"] and len(table["t"]) == 3
    assert table["F_fx"][-1] == pytest.approx(RHO * G * H * H / 2, rel=0.01)
    meta = json.loads((tmp_path / "probes.meta.json").read_text())
    assert meta == {"t": "s", "p": "Pa", "F_fx": "N/m", "F_fy": "N/m"}


@pytest.mark.parametrize("probes, baffles, tank, expect", [
    ([{"name": "F", "kind": "force", "group": "wall"}], [], {}, 'probes[0].group = "wall": expected "tank"'),
    ([{"name": "F", "kind": "force", "group": "baffle:1"}], [{"kind": "vertical", "x": 0.4, "height": 0.1}], {},
     'probes[0].group = "baffle:1": no such baffle (the case has 1)'),
    ([{"name": "F", "kind": "force", "group": "tank:lid"}], [], {}, 'probes[0].group = "tank:lid": the tank has no lid'),
    ([{"name": "F", "kind": "force"}, {"name": "F_fy", "kind": "front"}], [], {},
     'probes[1].name = "F_fy": duplicate probe name (also probes[0])'),
    ([{"name": "F_fx", "kind": "front"}, {"name": "F", "kind": "force"}], [], {},
     "probes[1].name = \"F\": duplicate probe name (its column 'F_fx') (also probes[0])"),
])
def test_force_probe_errors(probes, baffles, tank, expect):
    from warpsph.config import CaseError

    with pytest.raises(CaseError) as ei:
        make_case(probes=probes, baffles=baffles, **({"tank": tank} if tank else {}))
    assert expect in str(ei.value) and "\n" not in str(ei.value)
