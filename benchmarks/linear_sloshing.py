"""Linear sloshing theory checks, printed and recorded (the functions: warpsph_studies.linear_sloshing).

    python -m benchmarks.linear_sloshing [--spacing 0.01 [0.005 ...]] [--device cpu]
                                         [--out docs/linear_sloshing.json]

For each spacing: the free standing wave (mode 1, a = 5 mm, the default stretched start, and the
lattice start for comparison) and the sway (A = 10 mm, T = 2.2 T_1). Prints the measured and
theoretical figures and writes a JSON record (time series included).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess

from warpsph_studies.linear_sloshing import *  # noqa: F401,F403 - the checks' functions, re-exported
from warpsph_studies.linear_sloshing import free_wave, sway

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _pct(a, b) -> str:
    return f"{100 * (a / b - 1):+.2f} %"


def _git() -> str:
    try:
        return subprocess.run(["git", "describe", "--always", "--dirty"], cwd=ROOT, capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, nargs="+", default=[0.01])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "linear_sloshing.json"))
    args = ap.parse_args(argv)
    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    record = {"device": args.device, "host": platform.node(), "git": _git(), "warp": wp.__version__, "runs": []}
    for dx in args.spacing:
        for seeding in ("stretched", "lattice"):
            a = 0.005 if seeding == "stretched" else 0.01  # the lattice rounds a to whole spacings
            fw = free_wave(dx, a, seeding=seeding, device=args.device)
            print(f"free wave, mode 1, {seeding} start, a = {a} m, dx = {dx} m ({fw['fluid']} fluid particles, "
                  f"{fw['steps']} steps, {fw['wall_s']:.1f} s): theory T_1 = {fw['period_theory']:.4f} s")
            if fw["stopped"]:
                print(f"  stopped: {fw['stopped']}")
            else:
                for k in ("period_fit", "period_zero_crossings"):
                    print(f"  {k:22s} {fw[k]:.4f} s ({_pct(fw[k], fw['period_theory'])}); with L + dx in the "
                          f"formula: {_pct(fw[k], fw['period_theory_length_plus_dx'])}")
            record["runs"].append({"check": "free_wave", **fw})
        sw = sway(dx, device=args.device)
        print(f"sway A = {sw['amplitude']} m, T = {sw['period']:.4f} s (2.2 T_1), ramp 1 period, fit over 2 periods, "
              f"probes at z = {sw['z']} m, dx = {dx} m ({sw['fluid']} fluid particles, {sw['steps']} steps, "
              f"{sw['wall_s']:.1f} s): theory {sw['theory_amplitude']:.2f} Pa")
        if sw["stopped"]:
            print(f"  stopped: {sw['stopped']}; fitted over the {sw['window_periods_fitted']} whole periods before")
        if sw["window_periods_fitted"] >= 1:
            for name in ("p_left", "p_right"):
                r = sw[name]
                print(f"  {name:8s} {r['amplitude']:.2f} Pa ({_pct(r['amplitude'], sw['theory_amplitude'])}), "
                      f"sin {r['sin_coefficient']:+.2f} (theory {r['theory_sin_coefficient']:+.2f}), "
                      f"cos {r['cos_coefficient']:+.2f}; free mode {r['free_mode_amplitude']:.1f} Pa at "
                      f"T = {r['free_mode_period']:.4f} s, drift {r['drift']:+.2f} Pa/s; plain fit "
                      f"{r['amplitude_plain']:.2f} Pa ({_pct(r['amplitude_plain'], sw['theory_amplitude'])}), "
                      f"with drift only {r['amplitude_trend']:.2f} Pa")
            print(f"  mid-tank level drift {1000 * sw['eta_mid_drift']:+.3f} mm/s "
                  f"(theory wall elevation {1000 * sw['theory_wall_elevation']:.2f} mm)")
        record["runs"].append({"check": "sway", **sw})
    with open(args.out, "w") as f:
        json.dump(record, f, indent=1)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
