"""Run one case on several devices and compare the physics: the probe histories side by side.

    python -m benchmarks.device_compare cases/still_tank.toml --devices cpu cuda --end 2.0 \
        --out benchmarks/results/still_tank_devices.json [--set KEY=VALUE ...]

With ``--against RECORD.json`` the runs of a record made on another machine (a GPU host whose Warp
has no CPU backend, say) join the comparison.

Prints, per probe, the largest difference between devices (absolute and relative to the probe's
range), wall time per device, and writes a JSON record (device names, particles, steps, wall time,
probe histories). Runs that a guard stops are recorded with their diagnosis.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def run_on(case, device: str, end: float) -> dict:
    import warp as wp

    from warpsph.simulation import Simulation, Unstable

    sim = Simulation(case, device)
    times = np.arange(0.0, end + 1e-12, case.time.output_interval)
    rows, status = [], "completed"
    t0 = time.perf_counter()
    try:
        for t in times:
            sim.advance(float(t))
            rows.append([sim.state.t, *sim.probe_values().values()])
    except Unstable as err:
        status = f"unstable: {err}"
    wp.synchronize_device(sim.device)
    wall = time.perf_counter() - t0
    return {
        "device": str(sim.device),
        "device_name": sim.device.name,
        "particles": sim.model.n,
        "fluid": sim.model.n_fluid,
        "steps": sim.state.step,
        "wall_s": wall,
        "status": status,
        "ppe_iterations_mean": float(np.mean(sim.ppe_iterations)) if sim.ppe_iterations else 0.0,
        "probes": ["t", *sim.probes.names],
        "rows": rows,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case")
    ap.add_argument("--devices", nargs="+", default=["cpu", "cuda"])
    ap.add_argument("--end", type=float, default=None, help="simulated time [s] (default: the case's end)")
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    ap.add_argument("--out", default=None)
    ap.add_argument("--against", default=None, help="a record written by --out elsewhere (another machine)")
    args = ap.parse_args(argv)

    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    from warpsph.config import load_case

    case = load_case(args.case, args.overrides)
    end = args.end or case.time.end
    records = [run_on(case, d, end) for d in args.devices]
    if args.against:
        with open(args.against) as f:
            records += json.load(f)["runs"]
    for r in records:
        print(f"{r['device']:6s} {r['device_name']:28s} {r['fluid']:8d} fluid {r['steps']:6d} steps "
              f"{r['wall_s']:8.2f} s  PPE it {r['ppe_iterations_mean']:6.1f}  {r['status']}")
    base = np.array(records[0]["rows"], dtype=float)
    for r in records[1:]:
        other = np.array(r["rows"], dtype=float)
        n = min(len(base), len(other))
        for k, name in enumerate(records[0]["probes"][1:], start=1):
            a, b = base[:n, k], other[:n, k]
            ok = np.isfinite(a) & np.isfinite(b)
            span = np.ptp(a[ok]) if ok.any() else 0.0
            diff = np.abs(a[ok] - b[ok]).max() if ok.any() else float("nan")
            print(f"  {name:12s} max |{records[0]['device']} - {r['device']}| = {diff:.4g} "
                  f"(range {span:.4g}; mean level {np.abs(a[ok]).mean() if ok.any() else float('nan'):.4g})")
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"case": args.case, "overrides": args.overrides, "end": end, "runs": records}, f, indent=1, default=float)  # numpy scalars (float32 probe values) as floats
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
