"""Random sloshing cases nobody tuned (tests/random_cases.py draws them from a seed): each runs to its
end with every solver setting at its default and no guard tripped (the guards stop a run with any
non-finite value in the fluid; a probe that reads NaN because no fluid is at it, a wall left dry by a
violent slosh, is counted in ``dry_probe_readings`` and stops nothing).

CI: seed 0, cases 0-3, 1,000-2,000 fluid particles, 2 forcing periods each (11.8 s of simulated time,
11,832 steps in all; measured 106 s of runs on this machine's CPU, one core, the other one busy). By hand, any seed and more cases, larger or longer:

    WARPSPH_RANDOM_SEED=7 WARPSPH_RANDOM_CASES=20 python3 -m pytest -q -s tests/test_random_cases.py
    WARPSPH_RANDOM_PARTICLES=2000,8000 WARPSPH_RANDOM_PERIODS=5 ...   (the generator's defaults)

A failure names the case (seed, index and every drawn parameter), the guard's diagnosis and the wall
contacts (particles the backstop put back inside the tank). With -s each case prints its contacts per
1,000 particle-steps; they are reported, not held to zero here (the walls are another issue's work).
One case by hand: ``python3 tests/random_cases.py SEED INDEX [NMIN NMAX [PERIODS]]``.
"""

import math
import os

import pytest

from random_cases import describe, random_case, run_case

DEFAULT_SEED = 0
SEED = int(os.environ.get("WARPSPH_RANDOM_SEED", DEFAULT_SEED))
N_CASES = int(os.environ.get("WARPSPH_RANDOM_CASES", 4))
PARTICLES = tuple(int(v) for v in os.environ.get("WARPSPH_RANDOM_PARTICLES", "1000,2000").split(","))
PERIODS = float(os.environ.get("WARPSPH_RANDOM_PERIODS", 2))
CI_SIZE = PARTICLES == (1000, 2000) and PERIODS == 2

# Cases of the CI draw (seed 0, the CI sizes) that break on the current code: index -> diagnosis.
KNOWN_FAILURES: dict[int, str] = {}


def _params():
    out = []
    for i in range(N_CASES):
        marks = []
        if SEED == DEFAULT_SEED and CI_SIZE and i in KNOWN_FAILURES:
            marks = [pytest.mark.xfail(strict=True, reason=KNOWN_FAILURES[i])]
        out.append(pytest.param(i, id=f"seed{SEED}-case{i}", marks=marks))
    return out


@pytest.mark.parametrize("index", _params())
def test_random_case_runs_to_its_end(wp, index):
    d = random_case(SEED, index, PARTICLES, PERIODS)
    r = run_case(d, "cpu")
    what = (f"seed {SEED} index {index} (particles {PARTICLES}, periods {PERIODS:g}): {describe(d)}\n"
            f"{r['status']} at t_reached {r['t_reached']:.4g} of {r['t_end']:.4g} s, {r['steps']} steps, "
            f"{r['n_fluid']} fluid particles; wall contacts {r['wall_contacts']} "
            f"({r['contacts_per_1000']:.3g} per 1,000 particle-steps); largest area drift "
            f"{100 * r['area_drift_max']:+.2f} %; diagnosis: {r['diagnosis'] or '-'}\n"
            f"repeat: python3 tests/random_cases.py {SEED} {index} {PARTICLES[0]} {PARTICLES[1]} {PERIODS:g}")
    print(f"\n[random case] seed {SEED} case {index}: {r['status']}, {r['n_fluid']} fluid, {r['steps']} steps, "
          f"{r['wall_s']:.1f} s wall, wall contacts {r['wall_contacts']} = "
          f"{r['contacts_per_1000']:.3g} per 1,000 particle-steps, largest area drift {100 * r['area_drift_max']:+.2f} %")
    assert r["status"] == "completed", what
    assert r["wall_escapes"] == 0, what + f"\n{r['wall_escapes']} steps ended inside a wall (the backstop put them back)"
    assert r["steps"] > 0 and abs(r["t_reached"] - r["t_end"]) < 1e-6 * max(1.0, r["t_end"]), what


def test_generator_draws_cases_the_loader_accepts():
    """The generator's promises, over 300 draws (no simulation): every case loads, within the ranges
    asked; the same (seed, index) gives the same case whatever was drawn before; baffles of 0, 1 and 2
    and both kinds of baffle, open and closed tanks, ramps and impulsive starts all come up."""
    from warpsph.builder import build_particles
    from warpsph.config import case_from_dict
    from random_cases import mode1_period

    kinds, counts, closed, ramps = set(), set(), set(), set()
    for i in range(300):
        d = random_case(123, i, (1000, 2000), 2)
        assert d == random_case(123, i, (1000, 2000), 2)
        case = case_from_dict(d)  # raises CaseError if the loader rejects it
        L, H = case.tank.length, case.tank.height
        depth = case.fluid[0].max[1]
        assert 0.3 <= L <= 2.0 and 0.3 <= H <= 1.0 and 0.2 <= depth / H <= 0.8 + 1e-3
        mo = case.motion
        t1 = mode1_period(L, depth)
        assert mo.kind == "sine" and 0.002 * L - 1e-6 <= mo.amplitude <= 0.02 * L + 1e-6
        assert 0.8 - 1e-4 <= mo.period / t1 <= 1.25 + 1e-4 and 0.0 <= mo.phase < 2 * math.pi
        assert mo.ramp in (0.0, mo.period)
        assert case.time.end == pytest.approx(2 * mo.period, rel=1e-5)
        assert case.solver == type(case.solver)() and case.time.cfl == 0.2  # every default
        assert [p.name for p in case.probes] == ["p_wall", "eta_right"]
        if i < 40:  # the particle count (the baffles take their share out of the range's fluid)
            nf = build_particles(case).n_fluid
            assert 0.8 * 1000 <= nf <= 1.05 * 2000, (i, nf)
        counts.add(len(case.baffles))
        kinds |= {type(b).__name__ for b in case.baffles}
        closed.add(case.tank.closed)
        ramps.add(mo.ramp > 0)
    assert counts == {0, 1, 2} and kinds == {"VerticalBaffle", "HorizontalBaffle"}
    assert closed == {True, False} and ramps == {True, False}
    assert random_case(123, 7) != random_case(124, 7)
