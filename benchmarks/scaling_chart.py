"""Cost per step and PPE iterations per step against the particle count, from `benchmarks.step` records.

    python -m benchmarks.scaling_chart [RECORD.json ...] [--out docs/step_scaling.png]

Default records: every benchmarks/results/step_*.json. One line per record (its device and label),
one point per size; the left panel has wall seconds per step on log axes with a dashed line of slope 1
(cost proportional to the particles) through each line's largest size, the right one PPE iterations
per step (the wall iterations' solves summed). Writes the PNG and a Markdown table beside it. No Warp
import: the records hold everything.
"""

from __future__ import annotations

import argparse
import glob
import json
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def series(paths: list[str]) -> list[dict]:
    """One series per record: label, device, and the sorted points (total particles, s/step, iterations)."""
    out = []
    for path in paths:
        with open(path) as f:
            rec = json.load(f)
        runs = [r for r in rec.get("runs", []) if r.get("status", "completed") == "completed" and "wall_s_per_step" in r]
        if not runs:
            continue
        pts = sorted((r["particles"]["total"], r["wall_s_per_step"], r["ppe_iterations_mean"], r["case"]) for r in runs)
        name = os.path.basename(path)[:-5]
        out.append({"name": name, "device": rec.get("device_name", rec.get("device", "?")),
                    "label": rec.get("label", ""), "commit": rec.get("git_commit", ""), "points": pts})
    return out


def plot(all_series: list[dict], out_png: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.8))
    for s in all_series:
        n = [p[0] for p in s["points"]]
        t = [p[1] for p in s["points"]]
        it = [p[2] for p in s["points"]]
        tag = f"{s['name']} ({s['device']})"
        line, = a1.loglog(n, t, "o-", label=tag)
        a1.loglog([n[0], n[-1]], [t[-1] * n[0] / n[-1], t[-1]], "--", color=line.get_color(), lw=0.8)
        a2.semilogx(n, it, "o-", color=line.get_color(), label=tag)
    a1.set_xlabel("particles (fluid, wall, dummy)")
    a1.set_ylabel("wall seconds per step")
    a1.set_title("cost per step (dashed: proportional to particles)", fontsize=10)
    a2.set_xlabel("particles (fluid, wall, dummy)")
    a2.set_ylabel("PPE iterations per step")
    a2.set_title("PPE iterations per step (tolerance 1e-4)", fontsize=10)
    a2.set_ylim(bottom=0)
    for a in (a1, a2):
        a.grid(True, which="both", lw=0.3, alpha=0.5)
    a2.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)


def table(all_series: list[dict]) -> str:
    rows = ["| record | device | commit | case | particles | ms/step | PPE it./step |", "| --- | --- | --- | --- | --- | --- | --- |"]
    for s in all_series:
        for n, t, it, case in s["points"]:
            rows.append(f"| {s['name']} | {s['device']} | {s['commit']} | {case} | {n} | {t * 1e3:.3g} | {it:.1f} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("records", nargs="*")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "step_scaling.png"))
    args = ap.parse_args(argv)
    paths = args.records or sorted(glob.glob(os.path.join(ROOT, "benchmarks", "results", "step_*.json")))
    all_series = series(paths)
    if not all_series:
        print("scaling_chart: no benchmarks.step records with completed runs")
        return 2
    plot(all_series, args.out)
    md = os.path.splitext(args.out)[0] + ".md"
    shown = " ".join(os.path.relpath(p, ROOT) for p in args.records) or "(every benchmarks/results/step_*.json)"
    with open(md, "w") as f:
        f.write("# Cost per step and PPE iterations against size\n\n"
                f"Regenerate: `python -m benchmarks.scaling_chart {shown}` (sloshing case, impulsive start, "
                "CG to 1e-4, three solves a step).\n\n"
                f"![scaling]({os.path.basename(args.out)})\n\n{table(all_series)}\n")
    print(f"wrote {args.out} and {md}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
