"""Does the dam-break front converge in dt and dx? The front probe's reading at K&O's times.

    python -m benchmarks.front_convergence [--spacings 0.0073 0.00365] [--cfls 0.4 0.2 0.1]
        [--min-neighbors 0 2 3] [--set KEY=VALUE ...] [--device cpu] [--out benchmarks/results/front_convergence_cpu.json]

Runs `cases/dam_break.toml` (its settings, SPS) at each spacing and Courant number to T = 2.75 with
one front probe per `min_neighbors` value (0: the largest x of any fluid particle; k > 0: of a particle
with at least k fluid particles within 1.5 dx, the water's edge rather than spray shed ahead of it),
and prints Z/a at K&O's times T in [0.8, 2.7] and the criteria of the projection issue: cfl 0.1
against 0.4 within 3 %, the two finest spacings within 2 % (at the smallest cfl run). One record
file (JSON) with every series, the device and the code's hash.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

A, G = 0.146, 9.81
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def ko_times() -> np.ndarray:
    ref = np.loadtxt(os.path.join(ROOT, "data", "koshizuka-oka-1996-front.csv"), delimiter=",", skiprows=2)
    return ref[(ref[:, 0] >= 0.8) & (ref[:, 0] <= 2.7)]


def run(spacing: float, cfl: float, ks: list[int], device: str, sets: tuple = ()) -> dict:
    import msgspec

    from warpsph.config import load_case
    from warpsph.schema import FrontProbe
    from warpsph.simulation import Simulation, Unstable

    case = load_case(os.path.join(ROOT, "cases", "dam_break.toml"),
                     [f"particles.spacing={spacing}", "output.snapshots=false", f"time.cfl={cfl}", *sets])
    case = msgspec.structs.replace(case, probes=[FrontProbe(name=f"front_k{k}", min_neighbors=k) for k in ks])
    sim = Simulation(case, device)
    t_end = 2.75 / np.sqrt(2 * G / A)
    ts, rows, status = [], [], "completed"
    start = time.perf_counter()
    try:
        for t in np.arange(0.0, t_end + 1e-9, 0.005):
            sim.advance(float(t))
            pv = sim.probe_values()
            ts.append(sim.state.t)
            rows.append([pv[f"front_k{k}"] / A for k in ks])
    except Unstable as e:
        status = f"unstable: {e}"
    T = np.array(ts) * np.sqrt(2 * G / A)
    Z = np.array(rows).reshape(len(ts), len(ks))
    at = ko_times()[:, 0]
    return {"spacing": spacing, "cfl": cfl, "n_fluid": sim.model.n_fluid, "status": status,
            "wall_s": time.perf_counter() - start, "steps": sim.state.step,
            "T": T.tolist(), "front": {str(k): Z[:, n].tolist() for n, k in enumerate(ks)},
            "at_ko": {str(k): np.interp(at, T, Z[:, n]).tolist() for n, k in enumerate(ks)}}


def criteria(records: list[dict], ks: list[int]) -> dict:
    """Largest |ratio - 1| at K&O's times: smallest cfl against 0.4 (each spacing), and the two finest
    spacings against each other (at the smallest cfl both ran)."""
    out = {}
    by = {(r["spacing"], r["cfl"]): r for r in records if r["status"] == "completed"}
    spacings = sorted({r["spacing"] for r in records})
    for k in map(str, ks):
        for dx in spacings:
            cf = sorted(c for (s, c) in by if s == dx)
            if len(cf) >= 2 and 0.4 in cf:
                a, b = np.array(by[(dx, cf[0])]["at_ko"][k]), np.array(by[(dx, 0.4)]["at_ko"][k])
                out[f"k{k} dx={dx} cfl {cf[0]} vs 0.4"] = float(np.max(np.abs(a / b - 1)))
        if len(spacings) >= 2:
            f0, f1 = spacings[0], spacings[1]
            common = sorted({c for (s, c) in by if s == f0} & {c for (s, c) in by if s == f1})
            if common:
                c = common[0]
                a, b = np.array(by[(f0, c)]["at_ko"][k]), np.array(by[(f1, c)]["at_ko"][k])
                out[f"k{k} dx {f0} vs {f1} (cfl {c})"] = float(np.max(np.abs(a / b - 1)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacings", type=float, nargs="+", default=[0.0073, 0.00365])
    ap.add_argument("--cfls", type=float, nargs="+", default=[0.4, 0.2, 0.1])
    ap.add_argument("--min-neighbors", type=int, nargs="+", default=[0, 2, 3])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a case key for every run")
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    import warp as wp

    from warpsph_studies.charts.pool import code_hash

    wp.config.quiet = True
    wp.init()
    ko = ko_times()
    print("K&O T:  ", np.round(ko[:, 0], 3).tolist())
    print("K&O Z/a:", np.round(ko[:, 1], 3).tolist())
    records = []
    for dx in a.spacings:
        for cfl in a.cfls:
            r = run(dx, cfl, a.min_neighbors, a.device, tuple(a.set))
            records.append(r)
            for k in a.min_neighbors:
                print(f"dx={dx} cfl={cfl} k={k} n={r['n_fluid']} {r['status']} {r['wall_s']:.0f} s:",
                      np.round(r["at_ko"][str(k)], 3).tolist(), flush=True)
            if a.out:  # kept as it goes: a cut run keeps what it measured
                _write(a.out, records, a, code_hash())
    c = criteria(records, a.min_neighbors)
    for name, v in c.items():
        print(f"{name}: {100 * v:.2f} %")
    if a.out:
        _write(a.out, records, a, code_hash(), c)
    return 0


def _write(path, records, a, code, crit=None):
    import warp as wp

    dev = wp.get_device(a.device)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump({"device": a.device, "device_name": dev.name if not dev.is_cpu else "cpu", "code": code,
                   "sets": a.set, "criteria": crit, "records": records}, f)


if __name__ == "__main__":
    raise SystemExit(main())
