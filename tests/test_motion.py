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
    from warpsph.runner import Simulation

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
        assert int(sim.solver.wall_contacts.numpy()[0]) == 0
    a, b = result["inertial"], result["tank"]
    swing = np.ptp(a[:, 0])
    assert swing > 100.0  # the sway is felt at the wall
    diff = a[:, 0] - b[:, 0]
    assert np.sqrt(np.mean(diff**2)) <= 0.02 * swing
    assert np.abs(diff).max() <= 0.10 * swing
    assert np.abs(a[:, 1] - b[:, 1]).max() <= 0.1 * 0.025
