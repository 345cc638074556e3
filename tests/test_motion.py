"""Forced tank motion: the sine with a smooth start and its derivatives, and the two frames (moving
walls, or fixed walls with the body force -x'') giving the same probe pressure."""

import numpy as np
import pytest

from conftest import make_case


def test_sine_motion_derivatives():
    from warpsph.config import case_from_dict
    from warpsph.motion import TankMotion

    from conftest import BASE_CASE

    d = dict(BASE_CASE, motion={"kind": "sine", "amplitude": 0.015, "period": 1.404, "phase": 0.3, "ramp": 0.7})
    m = TankMotion(case_from_dict(d).motion)
    t = np.linspace(0.0, 3.0, 3001)
    x, v, a = np.array([m.state(float(s)) for s in t]).T
    h = t[1] - t[0]
    assert np.allclose(np.gradient(x, h)[1:-1], v[1:-1], atol=2e-4 * 0.015 * 2 * np.pi / 1.404 * 10)
    assert np.allclose(np.gradient(v, h)[2:-2], a[2:-2], atol=0.01 * 0.015 * (2 * np.pi / 1.404) ** 2)
    assert x[0] == 0.0 and v[0] == 0.0  # a smooth start: no jump in velocity
    w = 2 * np.pi / 1.404
    late = t > 0.7
    assert np.allclose(x[late], 0.015 * np.sin(w * t[late] + 0.3))


def test_tank_frame_matches_inertial_frame(wp):
    """Sway A = 10 mm, T = 1 s (far from the 0.8 m tank's mode-1 period, 1.55 s at 0.2 m depth),
    0.5 s ramp, 2 s: right-wall pressure and a wave gauge, the two frames side by side, every 0.05 s.
    Measured (CPU): rms 1.2 % of the 305 Pa swing apart; single samples differ by up to 7 % where the
    pressure noise of one run spikes; gauges 0.1 mm apart. Bounds: rms 2 %, max 10 %, gauges dx / 10."""
    from warpsph.simulation import Simulation

    result = {}
    for frame in ("inertial", "tank"):
        case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.2]}],
                         motion={"kind": "sine", "amplitude": 0.01, "period": 1.0, "ramp": 0.5, "frame": frame},
                         probes=[{"name": "p", "kind": "pressure", "position": [0.8, 0.1]},
                                 {"name": "g", "kind": "wave_gauge", "x": 0.7}])
        sim = Simulation(case, "cpu")
        rows = []
        for t in np.arange(0.05, 2.0001, 0.05):
            sim.advance(float(t))
            rows.append(list(sim.probe_values().values()))
        result[frame] = np.array(rows)
        assert int(sim.state.wall_contacts.numpy()[0]) == 0
    a, b = result["inertial"], result["tank"]
    swing = np.ptp(a[:, 0])
    assert swing > 100.0  # the sway is felt at the wall
    diff = a[:, 0] - b[:, 0]
    assert np.sqrt(np.mean(diff**2)) <= 0.02 * swing
    assert np.abs(diff).max() <= 0.10 * swing
    assert np.abs(a[:, 1] - b[:, 1]).max() <= 0.1 * 0.025


def _run_displaced(motion, end=0.5, table_rows=None, tmp_path=None):
    from warpsph.simulation import Simulation

    if table_rows is not None:
        path = tmp_path / "motion.csv"
        np.savetxt(path, table_rows, delimiter=",", header="t [s], x [m]")
        motion = dict(motion, table=str(path))
    case = make_case(fluid=[{"min": [0.0, 0.0], "max": [0.8, 0.2]}], motion=motion,
                     probes=[{"name": "p", "kind": "pressure", "position": [0.8, 0.1]}])
    sim = Simulation(case, "cpu")
    nf = sim.model.n_fluid
    x0 = np.array(sim.particles()["x"], copy=True)  # (a CPU array's numpy() is a view)
    rows = []
    for t in np.arange(0.05, end + 1e-9, 0.05):
        sim.advance(float(t))  # raises Unstable if a guard trips
        rows.append(sim.probe_values()["p"])
    return sim, x0, nf, np.array(rows)


@pytest.mark.parametrize("kind", ["sine", "table"])
def test_tank_that_starts_displaced(wp, tmp_path, kind):
    """x(0) != 0: a sine with phase pi/2 and no ramp (x = A cos(w t), the tank at rest at x = A) and
    a table giving the same motion. The case is built where the tank is at t = 0: the fluid sits in the
    displaced tank (the walls do not jump into it), no guard trips, and the two motions give the
    same wall pressure. Before the fix the walls jumped 1.6 spacings into the water and the run
    stopped at step 10 (particle clustering)."""
    a, period = 0.04, 1.0  # x(0) = 1.6 dx
    w = 2.0 * np.pi / period
    if kind == "sine":
        motion = {"kind": "sine", "amplitude": a, "period": period, "phase": np.pi / 2}
        rows = None
    else:
        motion = {"kind": "table"}
        t = np.linspace(0.0, 1.0, 2001)
        rows = np.column_stack([t, a * np.cos(w * t)])
    sim, x0, nf, p = _run_displaced(motion, table_rows=rows, tmp_path=tmp_path)
    rest = sim.particles_init.x
    # every particle, fluid and wall alike, starts displaced by x(0)
    assert np.allclose(x0[:, 0] - rest[:, 0], a, atol=1e-6)
    assert np.allclose(x0[:, 1], rest[:, 1], atol=1e-6)
    assert int(sim.state.wall_contacts.numpy()[0]) == 0
    assert np.all(np.isfinite(p))
    _test_tank_that_starts_displaced_probes[kind] = p
    if len(_test_tank_that_starts_displaced_probes) == 2:
        s, tb = _test_tank_that_starts_displaced_probes["sine"], _test_tank_that_starts_displaced_probes["table"]
        assert np.abs(s - tb).max() <= 0.03 * np.ptp(s) + 5.0


_test_tank_that_starts_displaced_probes: dict = {}


def test_tank_held_displaced_is_still(wp, tmp_path):
    """A table whose x stays at 30 mm: the same still tank, displaced. Hydrostatic wall pressure (the
    reading a tank at rest gives) and no wall contact."""
    rows = np.array([[0.0, 0.03], [1.0, 0.03]])
    sim, x0, nf, p = _run_displaced({"kind": "table"}, end=0.3, table_rows=rows, tmp_path=tmp_path)
    ref = _run_displaced({"kind": "none"}, end=0.3)[3]
    assert int(sim.state.wall_contacts.numpy()[0]) == 0
    assert np.abs(p - ref).max() <= 0.01 * ref.max()
