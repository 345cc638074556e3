"""Dam-break front against Koshizuka & Oka (1996), laminar and SPS: a chart and a table.

    python -m benchmarks.dam_break_front [--spacing 0.00365] [--device cpu] [--out docs]

Runs `cases/dam_break.toml` twice (turbulence = laminar, sps), writes `dam_break_front.png` (Z/a
against T = t sqrt(2 g / a), with the K&O points) and `dam_break_front.json`, and prints the relative
error at K&O's times. Plotting uses matplotlib only; the runs go through the Python API.
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

A, G = 0.146, 9.81
HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def ko_data():
    path = os.path.join(ROOT, "data", "koshizuka-oka-1996-front.csv")
    return np.loadtxt(path, delimiter=",", skiprows=2)


def run(turbulence: str, spacing: float, device: str) -> dict:
    from warpsph.config import load_case
    from warpsph.simulation import Simulation, Unstable

    case = load_case(os.path.join(ROOT, "cases", "dam_break.toml"),
                     [f"solver.turbulence={turbulence}", f"particles.spacing={spacing}", "output.snapshots=false"])
    sim = Simulation(case, device)
    t_out, front, status = [], [], "completed"
    try:
        for t in np.arange(0.0, case.time.end + 1e-9, case.time.output_interval):
            sim.advance(float(t))
            t_out.append(sim.state.t)
            front.append(sim.probe_values()["front"])
    except Unstable as err:
        status = f"unstable: {err}"
    return {"turbulence": turbulence, "status": status, "t": t_out, "front": front,
            "fluid": sim.model.n_fluid, "steps": sim.state.step}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=0.00365)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    args = ap.parse_args(argv)
    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    ref = ko_data()
    runs = [run(tb, args.spacing, args.device) for tb in ("laminar", "sps")]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(ref[:, 0], ref[:, 1], "ko", label="Koshizuka & Oka (1996)")
    print(f"dx = a/{A / args.spacing:.0f}, {runs[0]['fluid']} fluid particles, {args.device}")
    print("T      K&O   " + "  ".join(f"{r['turbulence']:>14s}" for r in runs))
    for r in runs:
        T = np.array(r["t"]) * np.sqrt(2 * G / A)
        Z = np.array(r["front"]) / A
        ax.plot(T, Z, label=f"warpsph {r['turbulence']}" + ("" if r["status"] == "completed" else " (stopped)"))
        r["T"], r["Z"] = T.tolist(), Z.tolist()
        r["error_at_ko"] = [float(np.interp(Tr, T, Z) / Zr - 1) if Tr <= T.max() else None for Tr, Zr in ref]
    for k, (Tr, Zr) in enumerate(ref):
        cells = "  ".join(f"{r['error_at_ko'][k]:+14.3f}" if r["error_at_ko"][k] is not None else f"{'-':>14s}"
                          for r in runs)
        print(f"{Tr:5.2f} {Zr:5.2f}  {cells}")
    ax.set_xlabel("T = t sqrt(2g/a)")
    ax.set_ylabel("Z / a")
    ax.set_xlim(0, 3.5)
    ax.set_title(f"Dam-break front, dx = a/{A / args.spacing:.0f}")
    ax.legend()
    fig.tight_layout()
    os.makedirs(args.out, exist_ok=True)
    fig.savefig(os.path.join(args.out, "dam_break_front.png"), dpi=120)
    with open(os.path.join(args.out, "dam_break_front.json"), "w") as f:
        json.dump({"spacing": args.spacing, "device": args.device, "runs": runs, "ko": ref.tolist()}, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
