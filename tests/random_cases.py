"""Random but reasonable sloshing cases, drawn from a seed: the cases nobody tuned.

``random_case(seed, index)`` draws one case dict for :func:`warpsph.config.case_from_dict`; the same
(seed, index) always gives the same case, whatever else was drawn before or how many cases are asked
for (each case has its own generator, ``numpy.random.default_rng([seed, index])``). What is drawn:

- a tank 0.3-2 m long and 0.3-1 m high (height / length in [0.25, 2]), closed (a lid) or open;
- water from the bottom to depth = fill * height, fill in [0.2, 0.8] (depth / length at least 0.1, so
  that the water is at least ~10 spacings deep at 1,000 particles);
- the spacing for a fluid of n particles, n uniform in ``particles`` (default 2,000-8,000):
  spacing = sqrt(length * depth / n);
- a sine sway, amplitude 0.2-2 % of the length, period 0.8-1.25 times the linear mode-1 period
  T1 = 2 pi / sqrt(g k tanh(k depth)), k = pi / length, phase uniform in [0, 2 pi), ramp 0 (impulsive)
  or one period;
- zero to two baffles, vertical (standing on the bottom, 0.2-0.8 of the length along, 0.2-1.2 of the
  depth high) or horizontal (from the left or the right wall, 0.1-0.4 of the length long, lower face at
  0.3-1.1 of the depth), of the default thickness; drawn again until they fit (the loader's check, and
  4 spacings clear of the walls, the lid, each other and the probes);
- probes: the pressure on the right wall at half depth (``p_wall``), a wave gauge one spacing off the
  right wall (``eta_right``);
- ``periods`` forcing periods (default 3), probes every tenth of a period; every solver and time-step
  setting at its default.

``run_case(case_dict)`` runs one on the CPU to its end, one output time after another, and returns
what happened (status, diagnosis, NaN probes, wall contacts, wall time); tests/test_random_cases.py
runs a few in CI and ``python3 tests/random_cases.py SEED INDEX`` runs one by hand.
This module imports Warp only in ``run_case``.
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np

G = 9.81
DEFAULT_PARTICLES = (2000, 8000)
DEFAULT_PERIODS = 3.0
OUTPUTS_PER_PERIOD = 10
MAX_DRAWS = 200  # baffle draws before settling for fewer baffles


def mode1_period(length: float, depth: float, g: float = G) -> float:
    """[s] the linear mode-1 sloshing period T1 = 2 pi / sqrt(g k tanh(k h)), k = pi / L."""
    k = math.pi / length
    return 2.0 * math.pi / math.sqrt(g * k * math.tanh(k * depth))


def _rect(baffle: dict, length: float, t: float) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) of a vertical or horizontal baffle of thickness t (as warpsph.config builds it)."""
    if baffle["kind"] == "vertical":
        return (baffle["x"] - t / 2, 0.0, baffle["x"] + t / 2, baffle["height"])
    if baffle["side"] == "left":
        return (0.0, baffle["y"], baffle["length"], baffle["y"] + t)
    return (length - baffle["length"], baffle["y"], length, baffle["y"] + t)


def _clear(baffles: list[dict], length: float, height: float, depth: float, dx: float, t: float) -> bool:
    """Baffles that leave room: 4 spacings between any two, between a baffle and a wall it does not
    stand on, under the lid (or the walls' top), and around the probes (the right wall at half depth,
    the gauge line one spacing off the right wall)."""
    gap = 4.0 * dx
    rects = [_rect(b, length, t) for b in baffles]
    for b, (x0, y0, x1, y1) in zip(baffles, rects):
        if y1 > height - gap:
            return False
        if b["kind"] == "vertical":
            if x0 < gap or x1 > length - dx - gap:  # clear of the walls and of the gauge line
                return False
        else:
            if y0 < gap or x1 - x0 > length - gap:  # off the bottom, short of the far wall
                return False
            if b["side"] == "right" and y0 - gap < 0.5 * depth < y1 + gap:  # clear of the wall probe
                return False
    for i in range(len(rects)):
        for j in range(i + 1, len(rects)):
            a, c = rects[i], rects[j]
            if a[0] - gap < c[2] and c[0] - gap < a[2] and a[1] - gap < c[3] and c[1] - gap < a[3]:
                return False
    return True


def _draw_baffle(rng: np.random.Generator, length: float, height: float, depth: float) -> dict:
    if rng.random() < 0.5:
        return {"kind": "vertical", "x": round(float(rng.uniform(0.2, 0.8)) * length, 6),
                "height": round(float(rng.uniform(0.2, 1.2)) * depth, 6)}
    return {"kind": "horizontal", "side": str(rng.choice(["left", "right"])),
            "y": round(float(rng.uniform(0.3, 1.1)) * depth, 6),
            "length": round(float(rng.uniform(0.1, 0.4)) * length, 6)}


def random_case(seed: int, index: int, particles: tuple[int, int] = DEFAULT_PARTICLES,
                periods: float = DEFAULT_PERIODS) -> dict:
    """Case ``index`` of ``seed``: a dict for warpsph.config.case_from_dict that it accepts.
    ``particles``: the range of the fluid's particle count; ``periods``: forcing periods to run."""
    from warpsph.config import CaseError, baffle_min_rows, case_from_dict

    rng = np.random.default_rng([int(seed), int(index)])
    while True:  # the tank: a sensible aspect, at least 0.1 of the length deep
        length = float(rng.uniform(0.3, 2.0))
        height = float(rng.uniform(0.3, 1.0))
        fill = float(rng.uniform(0.2, 0.8))
        if 0.25 <= height / length <= 2.0 and fill * height / length >= 0.1:
            break
    length, height = round(length, 4), round(height, 4)
    depth = round(fill * height, 4)
    n = int(rng.integers(particles[0], particles[1] + 1))
    dx = round(math.sqrt(length * depth / n), 6)
    closed = bool(rng.random() < 0.5)
    t1 = mode1_period(length, depth)
    period = round(float(rng.uniform(0.8, 1.25)) * t1, 6)
    amplitude = round(float(rng.uniform(0.002, 0.02)) * length, 6)
    phase = round(float(rng.uniform(0.0, 2.0 * math.pi)), 6)
    ramp = period if rng.random() < 0.5 else 0.0
    n_baffles = int(rng.integers(0, 3))
    end = round(periods * period, 6)
    d = {
        "name": f"random_s{seed}_i{index}",
        "description": (f"random sloshing case {index} of seed {seed}: fill {fill:.3f}, n ~ {n}, "
                        f"T / T1 = {period / t1:.3f}, A / L = {amplitude / length:.4f}"),
        "time": {"end": end, "output_interval": round(period / OUTPUTS_PER_PERIOD, 6)},
        "particles": {"spacing": dx},
        "tank": {"length": length, "height": height, "closed": closed},
        "fluid": [{"min": [0.0, 0.0], "max": [length, depth]}],
        "motion": {"kind": "sine", "amplitude": amplitude, "period": period, "phase": phase, "ramp": ramp},
        "probes": [
            {"name": "p_wall", "kind": "pressure", "position": [length, round(depth / 2, 6)]},
            {"name": "eta_right", "kind": "wave_gauge", "x": round(length - dx, 6)},
        ],
        "output": {"snapshots": False},
    }
    t = baffle_min_rows(case_from_dict(d)) * dx  # the default thickness
    for draw in range(MAX_DRAWS):
        want = n_baffles if draw < MAX_DRAWS // 2 else min(n_baffles, 1)  # settle for one late on
        baffles = [_draw_baffle(rng, length, height, depth) for _ in range(want)]
        if not _clear(baffles, length, height, depth, dx, t):
            continue
        trial = copy.deepcopy(d)
        trial["baffles"] = baffles
        try:
            case_from_dict(trial)
        except CaseError:
            continue
        return trial
    return d


def describe(d: dict) -> str:
    """The parameters of a case dict on one line (what a failure message needs to say)."""
    tk, mo = d["tank"], d["motion"]
    depth = d["fluid"][0]["max"][1]
    t1 = mode1_period(tk["length"], depth)
    parts = [f"{d['name']}: tank {tk['length']} x {tk['height']} m {'closed' if tk['closed'] else 'open'}",
             f"depth {depth} m (fill {depth / tk['height']:.2f})", f"dx {d['particles']['spacing']} m",
             f"sine A {mo['amplitude']} m ({100 * mo['amplitude'] / tk['length']:.2f} % L) "
             f"T {mo['period']} s (T/T1 {mo['period'] / t1:.3f}) phase {mo['phase']} ramp {mo['ramp']}",
             f"end {d['time']['end']} s"]
    for b in d.get("baffles", []):
        if b["kind"] == "vertical":
            parts.append(f"vertical baffle x {b['x']} h {b['height']}")
        else:
            parts.append(f"horizontal baffle {b['side']} y {b['y']} length {b['length']}")
    return "; ".join(parts)


def run_case(d: dict, device: str = "cpu", progress=None) -> dict:
    """Run a case dict to its end, output time after output time. Returns status ("completed",
    "unstable": a guard tripped, non-finite values included), the diagnosis, the first reading
    with a dry probe (NaN: no fluid at it, which a violent slosh can leave at a wall; it stops
    nothing, the guards watch the fluid) and the number of dry readings, the fluid particle count,
    steps, wall contacts (and per 1,000 particle-steps), the time of the last output reached, the
    largest area and level drifts (read at each output, as the runner does) and the wall time [s]
    (build and kernel loading included).
    ``progress(sim, values)``, if given, is called at each output time (the command line prints a line)."""
    from warpsph.config import case_from_dict
    from warpsph.simulation import Simulation, Unstable

    t0 = time.perf_counter()
    case = case_from_dict(copy.deepcopy(d))
    sim = Simulation(case, device)
    n_out = max(1, round(case.time.end / case.time.output_interval))
    status, diagnosis, nan_probe, dry, t_reached = "completed", "", None, 0, 0.0
    try:
        for k in range(1, n_out + 1):  # n_out equal intervals, the last landing on time.end exactly
            t_out = case.time.end * k / n_out
            sim.advance(t_out)
            values = sim.probe_values()
            sim.measure_volume(grid_ready=True)  # as the runner does: the area guard reads it
            bad = {name: v for name, v in values.items() if not math.isfinite(v)}
            if bad:
                dry += len(bad)
                if nan_probe is None:
                    nan_probe = {"t": float(sim.state.t), "step": int(sim.state.step), **values}
            t_reached = sim.state.t
            if progress is not None:
                progress(sim, values)
    except Unstable as err:
        status, diagnosis = "unstable", str(err)
    contacts = int(sim.state.wall_contacts.numpy()[0])
    steps = sim.state.step
    n_fluid = sim.model.n_fluid
    return {
        "status": status, "diagnosis": diagnosis, "nan_probe": nan_probe, "dry_probe_readings": dry,
        "n_fluid": n_fluid, "steps": steps, "t_reached": t_reached, "t_end": case.time.end,
        "wall_contacts": contacts,
        "wall_escapes": int(sim.state.wall_contacts.numpy()[2]),
        "contacts_per_1000": 1000.0 * contacts / max(1, n_fluid * steps),
        "ppe_iterations_mean": float(np.mean(sim.ppe_iterations)) if sim.ppe_iterations else 0.0,
        "area_drift_max": float(sim.volume_worst["area_drift"]),
        "level_drift_max": float(sim.volume_worst["level_drift"]),
        "wall_s": time.perf_counter() - t0,
    }


if __name__ == "__main__":  # python3 tests/random_cases.py SEED INDEX [NMIN NMAX [PERIODS]]
    import json
    import sys

    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    wp.init()

    a = sys.argv[1:]
    seed, index = int(a[0]), int(a[1])
    parts = (int(a[2]), int(a[3])) if len(a) >= 4 else DEFAULT_PARTICLES
    per = float(a[4]) if len(a) >= 5 else DEFAULT_PERIODS
    cd = random_case(seed, index, parts, per)
    print(describe(cd), flush=True)
    t_start = time.perf_counter()

    def show(sim, values):
        print(f"progress t {sim.state.t:.4f} / {sim.case.time.end:g} s, step {sim.state.step}, "
              f"{time.perf_counter() - t_start:.1f} s wall, {sim.model.n_fluid} fluid, "
              f"PPE it {np.mean(sim.ppe_iterations[-100:]):.1f}, wall contacts "
              f"{int(sim.state.wall_contacts.numpy()[0])}, {values}", flush=True)

    print(json.dumps({"seed": seed, "index": index, "case": cd, **run_case(cd, progress=show)}, default=str))
