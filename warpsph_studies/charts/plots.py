"""The studies' figures, from their records alone (matplotlib; no Warp).

accuracy_chart: error against wall time on log axes, one panel per validation case, every point
labelled (resolution, solver, tolerance), the Pareto front drawn, the default settings ringed.
stability_map: cases x variants, coloured by outcome and annotated with the failure's time and mode.
"""

from __future__ import annotations

import math

import numpy as np

from . import accuracy, stability

COLOURS = {"stable": "#4caf50", "degraded": "#ffb300", "failed": "#e53935", "error": "#616161",
           "not run": "#ffffff", "= default": "#e0e0e0"}
TOL_COLOURS = {1e-3: "#1f77b4", 1e-4: "#2ca02c", 1e-5: "#d62728"}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def accuracy_chart(records: list[dict], path: str, title: str = "", peers=()) -> None:
    """Error against wall time per case; ``peers``: runs of other solvers on the same problems
    (benchmarks/peers records: ``case``, ``peer``, ``method``, ``wall_s``, ``ko_front_error``), drawn as
    diamonds on their case's panel."""
    plt = _pyplot()
    names = [n for n in accuracy.CASES if any(r["case_name"] == n for r in records)]
    ans = accuracy.answers(records)
    devices = sorted({r["device"] for r in records})
    fig, axes = plt.subplots(1, max(1, len(names)), figsize=(6.2 * max(1, len(names)), 5.2), squeeze=False)
    for ax, name in zip(axes[0], names):
        rs = [r for r in records if r["case_name"] == name]
        by_id = {r["id"]: r for r in rs}
        ok, failed = [], []
        for r in rs:
            e = (r.get("metrics") or {}).get("error")
            t = r.get("wall_time_s")
            (ok if e is not None and t is not None and math.isfinite(e) and math.isfinite(t) else failed).append(r)
        placed = []  # label positions (log10 t, log10 e): close points get their labels stacked
        for r in sorted(ok, key=lambda r: (r["wall_time_s"], r["metrics"]["error"])):
            lb = r["labels"]
            e, t = max(r["metrics"]["error"], 1e-7), r["wall_time_s"]
            filled = r["device"] == devices[0] or len(devices) == 1
            colour = TOL_COLOURS.get(lb["tolerance"], "k")
            ax.scatter([t], [e], marker={"cg": "o", "cg-diag": "^"}.get(lb["solver"], "s"), s=36, zorder=3,
                       facecolors=colour if filled else "none", edgecolors=colour)
            if lb["default_solver"]:
                star = lb["default_spacing"]
                ax.scatter([t], [e], marker="*" if star else "o", s=260 if star else 150,
                           facecolors="none", edgecolors="k", linewidths=1.0, zorder=4)
            at = (math.log10(t), math.log10(e))
            near = sum(abs(at[0] - p[0]) < 0.3 and abs(at[1] - p[1]) < 0.05 for p in placed)
            placed.append(at)
            ax.annotate(accuracy.label(r, len(devices) > 1), (t, e), textcoords="offset points",
                        xytext=(6, 3 - 9 * near), fontsize=6.5)
        for pr in (q for q in peers if q.get("case") == name and q.get("status") == "completed"):
            e = (pr.get("ko_front_error") or {}).get("mean_abs")
            if e is None or not math.isfinite(e):
                continue
            ax.scatter([pr["wall_s"]], [e], marker="D", s=46, zorder=5, facecolors="#7b3294", edgecolors="k")
            size = f" a/{pr['ratio']}" if pr.get("ratio") else ""
            ax.annotate(f"{pr['peer']} {pr['method']}{size}", (pr["wall_s"], e), textcoords="offset points",
                        xytext=(6, -9), fontsize=6.5, color="#7b3294")
        front = [by_id[i] for i in ans.get(name, {}).get("front", [])]
        if front:
            ft = [r["wall_time_s"] for r in front]
            fe = [max(r["metrics"]["error"], 1e-7) for r in front]
            ax.step(ft, fe, where="post", color="k", lw=1.0, ls="--", zorder=2, label="Pareto front")
        for target in accuracy.CASES[name]["targets"]:
            ax.axhline(target, color="0.6", lw=0.8, ls=":")
            ax.annotate(f"{100 * target:g} %", (1, target), xycoords=("axes fraction", "data"), ha="right",
                        va="bottom", fontsize=7, color="0.4")
        if failed:
            lines = [f"{accuracy.label(r, len(devices) > 1)}: {r['status']}"
                     + (f" ({r['guard']} at t = {r['t_fail']:.3g} s)" if r.get("t_fail") is not None else "")
                     for r in failed]
            ax.text(0.01, 0.01, "no error:\n" + "\n".join(lines[:8]) + ("\n..." if len(lines) > 8 else ""),
                    transform=ax.transAxes, fontsize=6.5, va="bottom", color="#b71c1c")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.margins(0.15)
        ax.set_xlabel("wall time of the run [s] (time stepping)")
        ax.set_ylabel(accuracy.CASES[name]["error"])
        ax.set_title(name, fontsize=10)
        ax.grid(True, which="both", lw=0.3, alpha=0.5)
    handles = [plt.Line2D([], [], marker="o", ls="", color="0.3", label="CG, multigrid (cg)"),
               plt.Line2D([], [], marker="^", ls="", color="0.3", label="CG, diagonal (cg-diag)"),
               plt.Line2D([], [], marker="s", ls="", color="0.3", label="Jacobi")]
    handles += [plt.Line2D([], [], marker="o", ls="", color=c, label=f"tolerance {t:g}")
                for t, c in TOL_COLOURS.items()]
    handles += [plt.Line2D([], [], marker="o", ls="", mfc="none", mec="k", ms=11, label="default solver settings"),
                plt.Line2D([], [], marker="*", ls="", mfc="none", mec="k", ms=14, label="shipped default (case file)"),
                plt.Line2D([], [], color="k", ls="--", label="Pareto front")]
    if len(devices) > 1:
        handles.append(plt.Line2D([], [], marker="o", ls="", mfc="none", mec="0.3", label=f"open: {devices[1:]}"))
    if peers:
        handles.append(plt.Line2D([], [], marker="D", ls="", mfc="#7b3294", mec="k", label="peer (another solver)"))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 5), fontsize=7.5, frameon=False)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout(rect=(0, 0.11, 1, 0.95))
    fig.savefig(path, dpi=130)
    plt.close(fig)


def stability_map(records: list[dict], layout: dict, path: str, title: str = "") -> None:
    plt = _pyplot()
    from matplotlib.patches import Patch, Rectangle

    by_id = {r["id"]: r for r in records}
    cases = list(layout)
    cols = [v[0] for v in stability.VARIANTS if any(v[0] in layout[c] for c in cases)]
    fig, ax = plt.subplots(figsize=(max(7.0, 1.45 * len(cols) + 1.8), 1.25 * len(cases) + 2.0))
    for i, case in enumerate(cases):
        for j, col in enumerate(cols):
            ref = layout[case].get(col)
            if ref is None:
                continue
            if ref == "= default":
                cat, text = "= default", "= default"
            else:
                rec = stability.worst_record(by_id, ref)  # the run whose outcome the cell shows
                cat, why = stability.cell_outcome(by_id, ref)
                text = cat + ("\n" + why.replace(", ", "\n").replace(" at t = ", "\nat t = ") if why else "")
                m = (rec or {}).get("metrics") or {}
                if m and cat in ("stable", "failed"):
                    text += f"\nnoise {_p(m.get('pressure_noise'))}\nclustering {_p(m.get('clustering'))}"
            ax.add_patch(Rectangle((j, i), 1, 1, facecolor=COLOURS[cat], edgecolor="k", lw=0.5,
                                   hatch="//" if cat == "= default" else None))
            ax.text(j + 0.5, i + 0.5, text, ha="center", va="center", fontsize=6.2)
    ax.set_xlim(0, len(cols))
    ax.set_ylim(len(cases), 0)
    ax.set_xticks(np.arange(len(cols)) + 0.5, cols, rotation=30, ha="right", fontsize=8)
    ax.set_yticks(np.arange(len(cases)) + 0.5, cases, fontsize=8)
    ax.tick_params(length=0)
    fig.legend(handles=[Patch(facecolor=c, edgecolor="k", label=k) for k, c in COLOURS.items()],
               loc="lower center", ncol=len(COLOURS), fontsize=7.5, frameon=False)
    ax.set_title(title, fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _p(v) -> str:
    if v is None or not math.isfinite(v):
        return "n/a"
    return f"{100 * v:.0f}%" if abs(v) >= 1 else f"{100 * v:.2g}%"
