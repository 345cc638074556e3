"""The baffle study's pieces: case inheritance (base = ...), the fluctuation measure, the report."""

import math
import os

import msgspec
import numpy as np
import pytest

from warpsph.config import CaseError, load_case
from warpsph_studies.study import discover, spacing_tag
from warpsph_studies.study_report import PERIOD, collect, fluctuation_amplitude, low_pass, table_markdown

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PAPER = os.path.join(ROOT, "cases", "paper")


def test_paper_cases_inherit_the_sloshing_case():
    base = load_case(os.path.join(ROOT, "cases", "sloshing.toml"))
    for f in discover(PAPER):
        c = load_case(f)
        # the sloshing case's tank and motion, with the paper's impulsive start
        assert c.tank == base.tank and c.motion == msgspec.structs.replace(base.motion, ramp=0.0)
        assert c.fluid == base.fluid
        assert all(b.thickness == 0.0 for b in c.baffles)  # plates of no thickness
        assert c.time.output_interval == pytest.approx(PERIOD / 100)  # the study's own cadence
        assert c.probes == base.probes
    names = [os.path.basename(f)[:-5] for f in discover(PAPER)]
    assert names[0] == "no_baffle" and len(names) == 7
    v50 = load_case(os.path.join(PAPER, "vertical_D050.toml"))
    assert v50.baffles[0].height == pytest.approx(0.5 * 0.6)  # D/L = 0.5 with L = 0.6 m
    h = load_case(os.path.join(PAPER, "horizontal_D025_hb060.toml"))
    assert [b.side for b in h.baffles] == ["left", "right"]
    assert h.baffles[0].y == pytest.approx(0.6 * 0.6) and h.baffles[0].length == pytest.approx(0.25 * 0.6)


def test_base_chain_errors_name_the_key(tmp_path):
    a = tmp_path / "a.toml"
    a.write_text('base = "b.toml"\n')
    (tmp_path / "b.toml").write_text('base = "a.toml"\n')
    with pytest.raises(CaseError, match="base"):
        load_case(a)
    c = tmp_path / "c.toml"
    c.write_text('base = "missing.toml"\n')
    with pytest.raises(CaseError, match=r"base = \"missing.toml\": no such file"):
        load_case(c)


def test_child_tables_merge_and_arrays_replace(tmp_path):
    child = tmp_path / "child.toml"
    child.write_text(f'base = "{os.path.join(ROOT, "cases", "sloshing.toml")}"\n'
                     '[solver]\ntolerance = 1e-5\n[[probes]]\nname = "only"\nkind = "front"\n')
    c = load_case(child)
    assert c.solver.tolerance == 1e-5 and c.solver.turbulence == "sps"  # merged key by key
    assert [p.name for p in c.probes] == ["only"]  # the array replaced


def test_fluctuation_amplitude_of_a_sine_with_spikes():
    t = np.arange(0.0, 20 * PERIOD, PERIOD / 100)
    p = 1500.0 + 800.0 * np.sin(2 * np.pi * t / PERIOD)
    p[::37] += 5000.0  # single-sample impact spikes: the T/10 running median must take them out
    for k in (1, 2):  # and slams three samples long (0.04 s), one a period, as under a plate at the surface
        p[50 + k::100] += 4000.0 - 1500.0 * k
    p[50::100] += 4000.0
    fl = fluctuation_amplitude(t, p)
    assert fl["periods"] == 14  # whole periods from 5 T to the last sample, 20 T - T/100
    # the median of 11 samples at a crest is the 6th highest, the pair 3/100 T off it: cos(6 pi / 100) = 0.982
    assert fl["amplitude"] == pytest.approx(800.0 * np.cos(0.06 * np.pi), rel=0.005)
    assert fl["spread"] < 10.0
    p[-1] += 5000.0  # a spike on the last sample: the median's window there is shorter, not padded with it
    assert fluctuation_amplitude(t, p)["spread"] < 10.0
    noisy = p + np.random.default_rng(0).normal(0.0, 100.0, p.shape)
    assert fluctuation_amplitude(t, noisy)["amplitude"] == pytest.approx(800.0, rel=0.1)
    assert low_pass(t, np.full_like(t, np.nan), 0.1).shape == t.shape


def _fake_run(d, amp, status="completed"):
    os.makedirs(d, exist_ok=True)
    t = np.arange(0.0, 10 * PERIOD, PERIOD / 100)
    with open(os.path.join(d, "probes.csv"), "w") as f:
        f.write("t,p_wall\n")
        for ti in t:
            f.write(f"{ti},{1000 + amp * math.sin(2 * math.pi * ti / PERIOD)}\n")
    with open(os.path.join(d, "summary.json"), "w") as f:
        f.write(f'{{"status": "{status}"}}')


def test_reduction_against_no_baffle(tmp_path):
    tag = spacing_tag(0.01)
    assert tag == "dx10mm"
    _fake_run(tmp_path / tag / "no_baffle", 1000.0)
    _fake_run(tmp_path / tag / "vertical_D050", 100.0)
    recs = {r["case"]: r for r in collect(str(tmp_path))}
    assert recs["vertical_D050"]["reduction"] == pytest.approx(0.9, abs=1e-3)
    md = table_markdown(list(recs.values()))
    assert "90 %" in md and "more than 85 %" in md


def _wall_fluctuation(name: str, dx: float = 0.015, periods: int = 2) -> float:
    """The paper's case ``name`` run for ``periods`` periods at dx (its impulsive start): the wall
    probe's fluctuation amplitude after the first [Pa] (the study's measure: samples with no fluid
    at the probe, NaN, are left out; at most a tenth of them)."""
    from warpsph.simulation import Simulation

    case = load_case(os.path.join(PAPER, f"{name}.toml"),
                     [f"particles.spacing={dx}", "output.snapshots=false", f"time.end={periods * PERIOD}"])
    sim = Simulation(case, "cpu")
    t, p = [], []
    for t_out in np.arange(PERIOD / 100, periods * PERIOD + 1e-9, PERIOD / 100):
        sim.advance(float(t_out))
        t.append(sim.state.t)
        p.append(sim.probe_values()["p_wall"])
    assert np.isfinite(p).mean() >= 0.9
    return fluctuation_amplitude(np.array(t), np.array(p), window_start=PERIOD)["amplitude"]


def test_baffles_damp_the_wall_pressure_in_real_runs(wp):
    """Real runs of the study's cases at 15 mm (about 1,900 fluid particles), two periods, the
    paper's impulsive start, a plate of no thickness: the vertical baffle of D/L = 0.5 takes at least
    40 % of the wall probe's fluctuation off (measured over the second period, CPU, 2026-12-23: 520 Pa
    without a baffle, 140 Pa with it, -73 %; 2026-12-24, with the thin plates' smooth sight share
    fading over a spacing past the plate's top, `plate_sight_band = 1`, not the default: 250 Pa, -52 %; over the second and third, 2026-12-20: 653 against 252 Pa,
    -61 %; at 10 mm 649 against 139 Pa, -79 %).
    At 20 mm the 6 cm of water over the plate's top are three particles: -27 % with the walls'
    wet/dry band, -49 % with the hard switch before it, which at 15 and 10 mm gave -54 and -79 %."""
    none = _wall_fluctuation("no_baffle")
    tall = _wall_fluctuation("vertical_D050")
    assert none > 200.0  # the tank sloshes near resonance
    assert tall < 0.6 * none, (tall, none)
