"""Does a free standing wave keep its energy? The fluid's wave energy over time, against viscous theory.

    python -m benchmarks.free_wave_energy [--spacing 0.01] [--amplitude 0.005] [--periods 6]
        [--dt-max 0.001] [--set KEY=VALUE ...] [--device cpu] [--out FILE.json]

The mode-1 wave of warpsph_studies/linear_sloshing.py (0.4 m tank, 0.2 m of water) released from
rest. Every 10 ms the fluid's kinetic energy sum 1/2 rho V |v|^2 [J/m]; over each whole period its
mean is half the wave's energy (a linear standing wave trades kinetic for potential energy twice a
period; the potential energy itself is left out, since a spurious change of the fluid's area and
the stretched start's unequal particle volumes would enter it). Printed: 2 x the mean kinetic
energy of each period against linear theory's rho g a^2 L / 4, the fitted decay of it a period (an
exponential through the per-period figures) against viscous theory (twice the amplitude's rate),
the rise of the fluid's centroid (a spreading fluid lifts it) and the wall backstop's counts. A wave gauge's fit (the free-wave test) reads
one point of the surface; this reads the whole fluid, so a few per cent a period shows.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from warpsph_studies.linear_sloshing import L_TANK, G, RHO, base_case, natural_frequency, viscous_decay_rate


def kinetic_energy(v: np.ndarray, dx: float) -> float:
    """1/2 rho V sum |v|^2 [J/m] of fluid velocities v (n, 2) at spacing dx."""
    return 0.5 * RHO * dx * dx * float(np.sum(v * v))


def run(spacing: float, amplitude: float, periods: float, dt_max: float, sets: list[str], device: str) -> dict:
    from warpsph.case_file import _apply_override
    from warpsph.config import case_from_dict
    from warpsph.simulation import Simulation, Unstable
    from warpsph.solver.readback import crutch_counts

    period = 2 * math.pi / natural_frequency(1)
    end, every = periods * period, 0.01
    d = base_case(spacing, end, every, dt_max)
    d["initial_surface"] = {"mode": 1, "amplitude": amplitude, "seeding": "stretched"}
    for item in sets:
        _apply_override(d, item, "--set")
    sim = Simulation(case_from_dict(d), device)
    nf = sim.model.n_fluid
    t_out, ek, level, stop = [], [], [], ""
    t0 = time.perf_counter()
    try:
        for t in np.arange(0.0, end + 1e-9, every):
            if t > 0:
                sim.advance(float(t))
            p = sim.particles()
            t_out.append(sim.state.t)
            ek.append(kinetic_energy(p["v"][:nf], spacing))
            level.append(float(np.mean(p["x"][:nf, 1])))
    except Unstable as err:
        stop = str(err)
    t, e = np.array(t_out), 2.0 * np.array(ek)
    whole = int((t[-1] + 1e-9) // period) if len(t) else 0
    means = [float(e[(t >= n * period) & (t < (n + 1) * period)].mean()) for n in range(whole)]
    fit = float("nan")
    if len(means) >= 2 and min(means) > 0:
        fit = float(1.0 - math.exp(np.polyfit(np.arange(len(means)), np.log(means), 1)[0]))
    viscous = 1.0 - math.exp(-2.0 * viscous_decay_rate(sim.case.fluid_properties.viscosity) * period)
    return {"spacing": spacing, "amplitude": amplitude, "periods": periods, "dt_max": dt_max, "sets": sets,
            "device": device, "fluid": nf, "steps": sim.state.step, "wall_s": time.perf_counter() - t0,
            "stopped": stop, "period_theory": period, "energy_theory": RHO * G * amplitude ** 2 * L_TANK / 4,
            "energy_per_period_mean": means, "energy_decay_per_period": fit,
            "energy_decay_per_period_viscous": viscous,
            "centroid_rise_m": level[-1] - level[0] if level else 0.0,
            "crutches": crutch_counts(sim.state), "t": t.tolist(), "kinetic": ek}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spacing", type=float, default=0.01)
    ap.add_argument("--amplitude", type=float, default=0.005, help="[m] mode-1 amplitude")
    ap.add_argument("--periods", type=float, default=6.0)
    ap.add_argument("--dt-max", type=float, default=1e-3, help="[s]")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a case override (repeatable)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default=None, help="JSON record")
    a = ap.parse_args(argv)
    r = run(a.spacing, a.amplitude, a.periods, a.dt_max, a.set, a.device)
    m = r["energy_per_period_mean"]
    print(f"free wave {r['fluid']} fluid, dt_max {a.dt_max:g} s, {' '.join(a.set) or 'defaults'}: "
          + (f"stopped: {r['stopped']}; " if r["stopped"] else "")
          + f"E per period {', '.join(f'{1000 * x:.2f}' for x in m)} mJ/m (linear theory {1000 * r['energy_theory']:.2f}); "
          + f"decay a period {100 * r['energy_decay_per_period']:+.1f} % (viscous {100 * r['energy_decay_per_period_viscous']:+.1f} %); "
          + f"fluid's centroid {1000 * r['centroid_rise_m']:+.2f} mm; put back {r['crutches']['wall_contacts']}, "
          + f"clips {r['crutches']['wall_clips']}; {r['wall_s']:.0f} s")
    if a.out:
        with open(a.out, "w") as f:
            json.dump(r, f, indent=1)
            f.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
