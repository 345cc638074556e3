"""Issue 2 experiment driver: run cases/dam_break.toml with overrides, keep the fluid's positions
and velocities at every output time (npz), so that several front definitions can be read afterwards.

    PYTHONPATH=. python3 -m benchmarks.exp.dam_front_run OUT.npz [--set KEY=VALUE ...] [--case PATH]
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
A, G = 0.146, 9.81


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--case", default=os.path.join(ROOT, "cases", "dam_break.toml"))
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--T-end", type=float, default=3.05)
    args = ap.parse_args(argv)
    import warp as wp
    wp.config.log_level = wp.LOG_ERROR
    wp.config.quiet = True
    from warpsph.config import load_case
    from warpsph.simulation import Simulation, Unstable

    case = load_case(args.case, ["output.snapshots=false", *args.set])
    sim = Simulation(case, "cpu")
    nf = sim.model.n_fluid
    t_end = args.T_end / np.sqrt(2 * G / A)
    ts, xs, vs, fronts = [], [], [], []
    status = "completed"
    t0 = time.time()
    try:
        for t in np.arange(0.0, t_end + 1e-9, 0.005):
            sim.advance(float(t))
            d = sim.particles()
            ts.append(sim.state.t)
            xs.append(d["x"][:nf].astype(np.float32))
            vs.append(d["v"][:nf].astype(np.float32))
            fronts.append(sim.probe_values()["front"])
    except Unstable as err:
        status = f"unstable: {err}"
    np.savez_compressed(args.out, t=np.array(ts), x=np.array(xs), v=np.array(vs), front=np.array(fronts),
                        dx=sim.model.dx, h=sim.model.h, sets=np.array(args.set), status=status,
                        steps=sim.state.step, wall_s=time.time() - t0)
    print(f"{args.out}: {status}, {sim.state.step} steps, {time.time() - t0:.0f} s, {nf} fluid")


if __name__ == "__main__":
    main()
