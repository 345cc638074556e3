"""Volume kept: the fluid's area (where its kernel sum is 1/2 or more), its packing (inner kernel
sums) and mean level against t = 0, reported in the progress line and summary.json (warpsph/volume.py)."""

import json

import numpy as np

from conftest import make_case


def test_still_tank_keeps_its_volume_and_the_measure_sees_a_squeeze(wp):
    """Still water for 1 s: both drifts under 0.1 % (measured: 1e-7 and 0). Then the fluid squeezed
    by 2 % in height: the measures read it (-1.8 %, -1.9 %), so they can fail."""
    from warpsph.simulation import Simulation

    sim = Simulation(make_case(time={"end": 1.0, "output_interval": 0.5}), "cpu")
    assert sim.volume_last["area_drift"] == 0.0 and sim.volume_last["level_drift"] == 0.0
    sim.advance(1.0)
    v = sim.measure_volume()
    assert abs(v["area_drift"]) < 1e-3 and abs(v["level_drift"]) < 1e-3
    assert abs(v["mean_level"] - 0.3) < 0.01 * 0.3  # the depth asked for (gauges read the kernel-sum half level)
    x = sim.state.x.numpy().copy()
    nf = sim.model.n_fluid
    x[:nf, 1] *= 0.98
    sim.state.x.assign(x)
    v = sim.measure_volume()
    assert -0.025 < v["area_drift"] < -0.015 and -0.025 < v["level_drift"] < -0.015
    assert -0.025 < v["kernel_sum_drift"] < -0.015
    assert sim.volume_worst["area_drift"] == v["area_drift"]


def test_volume_in_summary_and_progress(wp, tmp_path, capsys):
    from warpsph.runner import Run

    case = make_case(time={"end": 0.05, "output_interval": 0.025})
    assert Run(case, str(tmp_path), device="cpu").execute() == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    vol = summary["volume"]
    assert set(vol) == {"area_drift", "area_drift_max", "kernel_sum_drift", "kernel_sum_drift_max",
                        "level_drift", "level_drift_max"}
    assert all(np.isfinite(list(vol.values()))) and abs(vol["area_drift_max"]) < 1e-3


def test_the_area_does_not_read_disorder_but_the_kernel_sum_does(wp):
    """The same particles jittered by +-0.25 spacings (the same number in the same tank, so the same
    volume): the wet area moves by under 1 % and a third of what the inner kernel sums read (measured
    at this 20 mm, 600 particles: -0.58 % against -2.3 %; at 10 mm -0.19 % against -2.4 %: the area's
    error is at the edges and halves with the spacing, the kernel sum's stays). Then the fluid
    stretched by 3 % in height: the area reads it."""
    from warpsph.simulation import Simulation

    sim = Simulation(make_case(time={"end": 1.0, "output_interval": 0.5}), "cpu")
    nf = sim.model.n_fluid
    x0 = sim.state.x.numpy().copy()
    x = x0.copy()
    rng = np.random.default_rng(3)
    x[:nf] += rng.uniform(-0.25, 0.25, (nf, 2)) * sim.model.dx
    x[:nf, 1] = np.maximum(x[:nf, 1], 0.5 * sim.model.dx)  # not into the floor
    sim.state.x.assign(x)
    v = sim.measure_volume()
    assert -0.04 < v["kernel_sum_drift"] < -0.01, v
    assert abs(v["area_drift"]) < 0.01 and abs(v["area_drift"]) < abs(v["kernel_sum_drift"]) / 3, v
    x = x0.copy()
    x[:nf, 1] *= 1.03
    sim.state.x.assign(x)
    v = sim.measure_volume()
    assert 0.025 < v["area_drift"] < 0.035, v


def test_the_volume_term_gives_a_squeezed_tank_its_area_back(wp):
    """Still water squeezed to 97 % of its height, then 0.6 s: with `volume_relaxation_time = 0.1`
    the wet area comes back to within 1 % of the start; without it, the squeeze stays (no term
    restores a volume the divergence-free projection was handed)."""
    from warpsph.simulation import Simulation

    def run(tau):
        sim = Simulation(make_case(time={"end": 1.0, "output_interval": 0.5},
                                   solver={"volume_relaxation_time": tau}), "cpu")
        x = sim.state.x.numpy().copy()
        nf = sim.model.n_fluid
        x[:nf, 1] = 0.5 * sim.model.dx + (x[:nf, 1] - 0.5 * sim.model.dx) * 0.97
        sim.state.x.assign(x)
        start = sim.measure_volume()["area_drift"]
        sim.advance(0.6)
        return start, sim.measure_volume()["area_drift"]

    start, with_term = run(0.1)
    _, without = run(0.0)
    assert start < -0.025
    assert abs(with_term) < 0.01, (start, with_term, without)
    assert without < -0.02, (start, with_term, without)


def test_a_restart_with_the_volume_term_continues_bit_for_bit(wp):
    """The volume term's input is measured again when a checkpoint is put back, so a resumed run
    steps exactly as one that ran through (CPU)."""
    from warpsph.simulation import Simulation

    case = make_case(time={"end": 1.0, "output_interval": 0.5}, solver={"volume_relaxation_time": 0.1},
                     motion={"kind": "sine", "amplitude": 0.01, "period": 0.8})
    ref = Simulation(case, "cpu")
    ref.advance(0.2)
    first = Simulation(case, "cpu")
    first.advance(0.1)
    arrays, scalars = first.checkpoint_state()  # what a checkpoint holds
    resumed = Simulation(case, "cpu")
    resumed.restore_state(arrays, scalars)
    resumed.advance(0.2)
    np.testing.assert_array_equal(resumed.state.x.numpy(), ref.state.x.numpy())


def test_area_guard_stops_a_fluid_that_grew(wp):
    """guards.max_area_gain: the fluid stretched by 3 % in height reads +3 % area and trips a guard of
    2 % (Unstable, naming the guard) at the next reading; squeezed by 3 % (a loss) it trips nothing,
    and the default (0.15) lets the stretched fluid be."""
    import pytest

    from warpsph.simulation import Simulation, Unstable

    def scaled(factor, **guards):
        sim = Simulation(make_case(time={"end": 1.0, "output_interval": 0.5}, guards=guards), "cpu")
        x = sim.state.x.numpy().copy()
        nf = sim.model.n_fluid
        x[:nf, 1] *= factor
        sim.state.x.assign(x)
        return sim

    with pytest.raises(Unstable, match="guards.max_area_gain = 0.02"):
        scaled(1.03, max_area_gain=0.02).measure_volume()
    assert scaled(0.97, max_area_gain=0.02).measure_volume()["area_drift"] < -0.02
    assert 0.025 < scaled(1.03).measure_volume()["area_drift"] < 0.035


def test_a_plate_one_spacing_thick_reads_no_area_in_still_water(wp):
    """Still water beside a vertical plate one spacing thick (25 mm): the area measure stays within
    0.1 % over 0.4 s. A station line along the plate's face reads the kernel sum 1/2, the wet
    threshold itself (measured: +0.46 % at 0.4 s, +2.4 % at 1 s, which the volume term then took out
    of the fluid); the stations stand a quarter spacing off every baffle's face."""
    from warpsph.simulation import Simulation
    from warpsph.volume import station_lines

    dx = 0.025
    case = make_case(baffles=[{"kind": "vertical", "x": 0.4 + dx / 2, "height": 0.15, "thickness": dx}])
    sim = Simulation(case, "cpu")
    xs = sim.volume.station_x.numpy()
    faces = np.array([f for r in sim.model.baffle_rectangles for f in (r[0], r[2])])
    assert np.abs(xs[:, None] - faces[None]).min() >= 0.25 * dx * (1 - 1e-6)
    assert np.any(np.isclose(faces, 0.425))  # the nominal line x = 0.425 is the plate's face
    assert np.allclose(station_lines(0.8, 16, [], dx), (np.arange(16) + 0.5) * 0.05)  # no baffle: as even
    for t in (0.1, 0.2, 0.3, 0.4):
        sim.advance(t)
        assert abs(sim.measure_volume()["area_drift"]) < 1e-3, t
