"""Linear sloshing theory (../shared/method.md): the standing-wave start, the mode-1 period of a free
standing wave, and the wall-pressure amplitude under sway far from resonance.

Tank 0.4 m long, water 0.2 m deep, dx = 10 mm (800 fluid particles), dt = 1 ms, CPU. The runs are
the functions of benchmarks/linear_sloshing.py; docs/linear_sloshing.md has the measured figures
at two resolutions and the reading of the gaps.
"""

import math

import numpy as np
import pytest

from conftest import make_case

from warpsph_studies.linear_sloshing import (
    DEPTH, G, L_TANK, RHO, free_wave, natural_frequency, sway, wall_elevation_amplitude,
    wall_pressure_amplitude,
)


# ----------------------------------------------------------------- the theory itself
def test_series_meets_the_wall_elevation():
    """At the surface (z = h) the dynamic pressure is rho g eta (p = 0 on the moving surface): the two
    series of method.md are independent, and must agree; far below resonance the pressure tends to
    the rigid tilt rho A s^2 L / 2."""
    s, a = 0.45 * natural_frequency(1), 0.01
    p_top = wall_pressure_amplitude(DEPTH, s, a)
    # (the elevation's series converges as 1/n^2: many terms)
    assert p_top == pytest.approx(RHO * G * wall_elevation_amplitude(s, a, terms=100000), rel=1e-5)
    assert wall_pressure_amplitude(0.1, s, a, terms=400) == pytest.approx(wall_pressure_amplitude(0.1, s, a), rel=1e-9)
    slow = 1e-3 * natural_frequency(1)
    assert wall_pressure_amplitude(0.1, slow, a) == pytest.approx(RHO * a * slow**2 * L_TANK / 2, rel=1e-5)
    assert 2 * math.pi / natural_frequency(1) == pytest.approx(0.74745, abs=1e-5)


def test_viscous_decay_and_its_fit():
    """The boundary-layer decay of mode 1 in this tank: 5.25e-3 1/s for water (the bulk's 2 nu k^2 is
    1.2e-4 of it), growing as sqrt(nu); fit_decay reads a damped cosine's rate back, and a grow."""
    from warpsph_studies.linear_sloshing import fit_decay, viscous_decay_rate

    k = math.pi / L_TANK
    assert viscous_decay_rate(1e-6) == pytest.approx(5.25e-3, rel=0.01)
    layers = lambda nu: viscous_decay_rate(nu) - 2 * nu * k * k  # noqa: E731
    assert layers(4e-6) == pytest.approx(2 * layers(1e-6), rel=1e-9)
    w = natural_frequency(1)
    t = np.arange(0.0, 2.2 * 2 * math.pi / w, 0.01)
    for gamma in (0.05, -0.03):
        y = 0.2 + 0.005 * np.exp(-gamma * t) * np.cos(w * t + 0.3)
        g, a0 = fit_decay(t, y, w)
        assert g == pytest.approx(gamma, abs=1e-4) and a0 == pytest.approx(0.005, rel=1e-3)


# ----------------------------------------------------------------- the standing-wave start
def _case(**surface):
    return make_case(particles={"spacing": 0.01}, tank={"length": L_TANK, "height": 0.3},
                     fluid=[{"min": [0.0, 0.0], "max": [L_TANK, DEPTH]}], initial_surface=surface)


@pytest.mark.parametrize("seeding", ["stretched", "lattice"])
def test_standing_wave_start_layout(seeding):
    from warpsph.builder import build_particles

    a, dx = 0.02, 0.01
    ps = build_particles(_case(mode=1, amplitude=a, seeding=seeding))
    x, p = ps.x[: ps.n_fluid], ps.p[: ps.n_fluid]
    eta = DEPTH + a * np.cos(np.pi * x[:, 0] / L_TANK)
    assert np.all(x[:, 1] < eta)  # nothing above the curve
    # the water's volume is the flat block's: the cosine has zero mean over the tank
    assert ps.n_fluid * dx * dx == pytest.approx(L_TANK * DEPTH, rel=0.02)
    cols = np.round(x[:, 0] / dx - 0.5).astype(int)
    top = np.array([x[cols == i, 1].max() for i in range(40)])
    xc = (np.arange(40) + 0.5) * dx
    eta_c = DEPTH + a * np.cos(np.pi * xc / L_TANK)
    if seeding == "lattice":  # every lattice cell under the curve: the top cell is the last centre below it
        assert np.all((top < eta_c) & (top + dx >= eta_c))
    else:  # the top row follows the curve, half a (stretched) spacing below it
        assert np.allclose(top, eta_c - 0.5 * dx * eta_c / DEPTH, atol=1e-9)
    # warm start: hydrostatic below the curve (p = 0 on the water's surface, above the top row)
    col0 = np.nonzero(cols == 0)[0]
    surface0 = DEPTH + a * np.cos(np.pi * x[col0, 0] / L_TANK)
    np.testing.assert_allclose(p[col0], RHO * G * (surface0 - x[col0, 1]), rtol=1e-6)


def test_flat_start_unchanged():
    from warpsph.builder import build_particles

    flat = build_particles(_case())
    assert np.array_equal(flat.x, build_particles(_case(mode=3, amplitude=0.0)).x)


@pytest.mark.parametrize("surface, expect", [
    ({"mode": 1, "amplitude": 0.195}, "initial_surface.amplitude = 0.195: the trough"),
    ({"mode": 1, "amplitude": -0.12}, "initial_surface.amplitude = -0.12: the crest"),
    ({"mode": 0, "amplitude": 0.01}, "initial_surface.mode = 0: expected int >= 1"),
    ({"mode": 1.5, "amplitude": 0.01}, "initial_surface.mode = 1.5: expected int"),
    ({"mode": 30, "amplitude": 0.01}, "initial_surface.mode = 30: wavelength"),
    ({"mode": 1, "amplitude": 0.01, "seeding": "smooth"}, 'initial_surface.seeding = "smooth": expected one of'),
])
def test_initial_surface_errors(surface, expect):
    from warpsph.config import CaseError

    with pytest.raises(CaseError) as ei:
        _case(**surface)
    assert expect in str(ei.value) and "\n" not in str(ei.value)


def test_crest_into_a_baffle_is_an_error():
    from warpsph.config import CaseError

    with pytest.raises(CaseError, match=r"initial_surface.amplitude = 0.02: the crest .* runs into baffles\[0\]"):
        make_case(particles={"spacing": 0.01}, tank={"length": L_TANK, "height": 0.3},
                  fluid=[{"min": [0.0, 0.0], "max": [L_TANK, DEPTH]}], initial_surface={"amplitude": 0.02},
                  baffles=[{"kind": "horizontal", "side": "left", "y": 0.21, "length": 0.1}])


# ----------------------------------------------------------------- free standing wave
def test_free_standing_wave_period(wp):
    """Mode 1, a = 5 mm (a/h = 0.025), released from rest; gauge 30 mm from the left wall, 2.2 periods.
    The fitted cosine's period within 2 % of w_1^2 = g k tanh(k h) (the issue's bound). Measured
    (CPU): +1.5 % at dx = 10 mm, +0.9 % at 5 mm (docs/linear_sloshing.md)."""
    r = free_wave(0.01, 0.005)
    assert not r["stopped"]
    assert r["period_fit"] == pytest.approx(r["period_theory"], rel=0.02)
    # the gauge reads the wave it was given, a cos(k x_gauge), to a few %: it neither grew nor died
    assert r["fitted_amplitude"] == pytest.approx(0.005 * math.cos(math.pi * 0.03 / L_TANK), rel=0.1)
    # no numerical damping: the amplitude loses at most 2 % a period more than viscosity takes (the
    # boundary layers and the bulk: 0.4 % a period here). Measured: it grows, -5.0 % (2.2 periods)
    assert r["decay_per_period"] < r["decay_per_period_viscous"] + 0.02, r["decay_per_period"]


def test_free_standing_wave_six_periods(wp):
    """The same wave for 6 periods: it runs, and loses what viscosity takes, within 1.5 % a period.
    Measured (CPU, 2026-12-20): the amplitude grows 1.0 % a period against viscosity's 0.4 % loss, 1.4
    of the 1.5 % allowed: the backstop's clip within half a spacing of a wall pumps it (narrowed to
    0.25, the wave's energy gains 1.4 % a period with no crutch acting; docs/walls.md). Until the walls'
    wet/dry band it broke up in its fifth period (a = dx/2 put the wall column's top particle at the
    hard switch). The clip makes this wave chaotic: with gravity x 1.0001 and x 1.0002 it loses -0.25
    and +1.8 % a period (2026-12-23), so this bound holds over that spread but not by a margin."""
    r = free_wave(0.01, 0.005, periods=6.0)
    assert not r["stopped"], r["stopped"]
    assert abs(r["decay_per_period"] - r["decay_per_period_viscous"]) < 0.015, r["decay_per_period"]
    assert r["period_fit"] == pytest.approx(r["period_theory"], rel=0.02)


def test_free_standing_wave_half_step(wp):
    """The six-period wave's first five periods at half the step: a smaller step must not break what
    the default step runs. Each period's half peak-to-peak swing at the gauge stays within 10 % of the
    first period's (viscosity takes 2 % over the five).

    With the full correction every step (the leftover divergence over 0.1 ms, the defaults until
    2026-12-24) the wave held four periods and broke in the fifth (half-swing 5.1-5.3 mm, then 28.6
    and 51.9 mm; with gravity x 1.0001 and x 1.0002 the same). Removed over the default cfl's step
    (`divergence_relaxation_time` 1 ms, `divergence_relaxation_cfl` 0.2): 5.17, 5.11, 5.21, 5.23,
    5.43 mm, and 5.165-5.424 / 5.165-5.427 mm with gravity x 1.0001 / x 1.0002 (CPU, docs/time_step.md)."""
    r = free_wave(0.01, 0.005, periods=5.0, dt_max=5e-4)
    assert not r["stopped"], r["stopped"]
    t, eta, period = np.array(r["t"]), np.array(r["eta"]), r["period_theory"]
    swings = [0.5 * np.ptp(eta[(t >= k * period) & (t < (k + 1) * period)]) for k in range(5)]
    assert max(abs(s / swings[0] - 1.0) for s in swings) < 0.10, swings


@pytest.mark.xfail(strict=True, reason="solver: the lattice (staircase) start of a/h = 0.05 blows up within two "
                   "periods (max-speed guard; jets from the steps of the surface, 0.2 m/s at t = 0.05 s against "
                   "0.08 m/s of linear theory): at t = 0.59 s at dx = 10 mm (0.45 s at 5 mm) on 379952a, "
                   "at t = 1.02 s on ea73be8")
def test_free_standing_wave_period_lattice_start(wp):
    r = free_wave(0.01, 0.01, seeding="lattice")
    assert not r["stopped"], r["stopped"]
    assert r["period_fit"] == pytest.approx(r["period_theory"], rel=0.02)


# ----------------------------------------------------------------- forced sway
def test_sway_wall_pressure_far_from_resonance(wp):
    """x = A sin(s t), A = 10 mm, T = 2.2 T_1 (s = 0.45 w_1), one period of C2 ramp; pressure probes on
    both walls at z = h/2. Amplitude of the fit c + d t + a sin + b cos (s) + the free mode 1 over the
    two periods after the ramp, within 10 % of the linear series (the issue's bound), in phase with
    the forcing (left wall -sin, right wall +sin), and the wave's part (the total less the rigid
    tank's rho A s^2 L / 2), read from the walls' antisymmetric part (sin_right - sin_left) / 2, within
    20 %; their symmetric part (sin_right + sin_left) / 2, zero in linear theory, within 30 % of the
    wave's.

    Why those bounds: the wave's part (3.27 Pa of the 32.5) is read beside a symmetric part that
    moves with round-off, so a single wall's wave part scatters by +-30 % while the antisymmetric part
    holds. CPU, 10 mm, 2026-12-25, the defaults with gravity x 1 and x 1.0001: the wave part
    -13.3 / -7.1 % at the left wall, +31.1 / +23.1 % at the right, antisymmetric +8.9 / +8.0 %,
    symmetric 22 / 15 % of the wave; without the volume term +20.8 / +4.9 / +12.9 % (symmetric -8 %),
    without the wall spring -23.5 / +48.4 / +12.4 % (36 %). A response with no wave (-100 %) or twice
    the wave (+100 %) fails, as does a symmetric response as large as a third of the wave."""
    r = sway(0.01)
    assert not r["stopped"]
    theory = r["theory_amplitude"]  # 32.5 Pa
    # the rigid-body part rho A s^2 L / 2 is 29.2 Pa of the 32.5: the wave's own part, 3.27 Pa, is
    # checked apart (a response with no wave at all would pass the 10 % on the total)
    rigid = RHO * r["amplitude"] * r["s"] ** 2 * L_TANK / 2
    wave_theory = theory - rigid
    for name in ("p_left", "p_right"):
        m = r[name]
        assert m["amplitude"] == pytest.approx(theory, rel=0.10), name
        assert m["sin_coefficient"] == pytest.approx(m["theory_sin_coefficient"], rel=0.10), name
        assert abs(m["cos_coefficient"]) < 0.10 * theory, name
    antisymmetric = 0.5 * (r["p_right"]["sin_coefficient"] - r["p_left"]["sin_coefficient"])
    symmetric = 0.5 * (r["p_right"]["sin_coefficient"] + r["p_left"]["sin_coefficient"])
    assert abs(symmetric) < 0.30 * wave_theory, symmetric
    assert antisymmetric - rigid == pytest.approx(wave_theory, rel=0.20)
