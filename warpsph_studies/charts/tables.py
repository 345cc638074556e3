"""The studies' markdown pages (docs/accuracy*.md, docs/stability*.md), from their records alone."""

from __future__ import annotations

import math
import os

from . import accuracy, stability


def _f(v, fmt="{:.3g}") -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def _pct(v) -> str:
    if v is not None and isinstance(v, float) and math.isfinite(v) and abs(v) >= 10:
        return f"{100 * v:.0f} %"
    return _f(None if v is None else 100 * v, "{:.3g} %")


def _provenance(records: list[dict]) -> str:
    devices = sorted({f"{r['device']} ({r['device_name'] or 'n/a'})" for r in records})
    hosts = sorted({r["host"] for r in records})
    dates = sorted(r["date"] for r in records)
    jobs = sorted({r["jobs"] for r in records})
    versions = sorted({r["warpsph_version"] + (f" ({r.get('commit') or 'code ' + r['code']})" if r.get("commit") or r.get("code") else "") for r in records})
    fluid = [r["particles"].get("fluid") for r in records if r.get("particles")]
    size = f"{min(fluid)} to {max(fluid)} fluid particles" if fluid else "no particle counts"
    loads = [v for r in records for v in r.get("load_average") or [] if v is not None]
    cpus = sorted({r["host_cpus"] for r in records if r.get("host_cpus")})
    cores = f" on {'/'.join(map(str, cpus))} cores" if cpus else ""
    load = f"; host load average {min(loads):.3g} to {max(loads):.3g}{cores}" if loads else ""
    return (f"Measured on {', '.join(devices)}, host {', '.join(hosts)}, {dates[0]} to {dates[-1]}, warpsph "
            f"{', '.join(versions)}; {size}; {'/'.join(map(str, jobs))} run(s) at a time{load}.")


def accuracy_page(records: list[dict], png: str, regenerate: str, quick: bool, notes: list[str]) -> str:
    ans = accuracy.answers(records)
    multi = len({r["device"] for r in records}) > 1
    by_id = {r["id"]: r for r in records}
    title = "Speed against accuracy" + (" (quick: small sizes)" if quick else "")
    out = [f"# {title}", "", f"Regenerate: `{regenerate}`.", "", _provenance(records), "",
           "Wall time is each run's time-stepping loop (`wall_time_s` of its summary.json): without the process "
           "start, Warp's initialisation, particle generation and kernel compilation or loading. Runs that share "
           "a device at the same time (the run(s) at a time above) slow each other: on one GPU, processes take "
           "turns, so a time measured beside others is longer than alone; compare points of one study only. "
           "On a shared machine (the load average above) the wall times carry the other work's noise.", "",
           f"![error against wall time]({os.path.basename(png)})", "",
           "Points: circles CG with the multigrid preconditioner (cg, the default), triangles CG with the diagonal one (cg-diag), squares Jacobi, colour the tolerance; a ring marks the default solver settings "
           "(the case file's, or the package's for the standing wave), a star the shipped default (also the "
           "case file's spacing); the dashed line is the Pareto front (no other run is both faster and more "
           "accurate); dotted lines: the stated accuracies below.", ""]
    out += notes and ["Notes: " + " ".join(notes), ""] or []
    out += ["## Errors", ""]
    for name, c in accuracy.CASES.items():
        if name in ans:
            out.append(f"- **{name}**: {c['error']} (warpsph_studies/charts/accuracy.py says how it is read).")
    out += ["", "## Which setting gives a stated accuracy fastest", "",
            "| case | stated accuracy | fastest run | wall time [s] | its error |", "| --- | --- | --- | --- | --- |"]
    for name, a in ans.items():
        for target, rid in a["fastest"].items():
            if rid is None:
                out.append(f"| {name} | {_pct(target)} | none of these runs | - | - |")
            else:
                r = by_id[rid]
                out.append(f"| {name} | {_pct(target)} | {accuracy.label(r, multi)} | {_f(r['wall_time_s'])} | "
                           f"{_pct(r['metrics']['error'])} |")
    out += ["", "## Where the default settings sit", "", "| case | run | shipped default | where |",
            "| --- | --- | --- | --- |"]
    for name, a in ans.items():
        for d in a["defaults"]:
            out.append(f"| {name} | {accuracy.label(by_id[d['id']], multi)} | {'yes' if d['shipped'] else 'no'} | "
                       f"{d['where']} |")
    if not any(d["shipped"] for a in ans.values() for d in a["defaults"]):
        out += ["", "The shipped default spacings are not among these runs (the quick study runs smaller cases)."]
    out += ["", "## Every run", "",
            "| case | resolution | solver | tolerance | device | fluid | steps | PPE it. mean (max) | wall time [s] "
            "| error | on front | status |", "|" + " --- |" * 12]
    front = {i for a in ans.values() for i in a["front"]}
    for r in sorted(records, key=lambda r: (r["case_name"], r["labels"]["spacing"], r["labels"]["solver"],
                                            r["labels"]["tolerance"], r["device"])):
        lb, m = r["labels"], r.get("metrics") or {}
        status = r["status"] + (f": {r['guard']} at t = {r['t_fail']:.3g} s" if r.get("t_fail") is not None else "")
        if r.get("measure_error"):
            status += f" (not measured: {r['measure_error']})"
        out.append(f"| {r['case_name']} | {lb['resolution']} | {lb['solver']} | {lb['tolerance']:g} | {r['device']} | "
                   f"{r['particles'].get('fluid', '-')} | {_f(r['steps'], '{}')} | "
                   f"{_f(r['ppe_iterations_mean'], '{:.3g}')}"
                   f" ({_f(r['ppe_iterations_max'], '{}')}) | {_f(r['wall_time_s'])} | {_pct(m.get('error'))} | "
                   f"{'yes' if r['id'] in front else ''} | {status} |")
    out += ["", "Each record (`*_records/*.json`) holds the command that repeats its run."]
    return "\n".join(out) + "\n"


def stability_page(records: list[dict], layout: dict, png: str, regenerate: str, quick: bool) -> str:
    by_id = {r["id"]: r for r in records}
    title = "Stability where methods fail" + (" (quick: small sizes, short runs)" if quick else "")
    sizes = []
    for name, c in stability.CASES.items():
        rs = [r for r in records if r["case_name"] == name]
        if rs:
            lb, fluid = rs[0]["labels"], rs[0]["particles"].get("fluid", "?")
            sizes.append(f"{name} ({c['what']}): dx = {1000 * lb['spacing']:g} mm, {fluid} fluid particles, "
                         f"to t = {lb['end']:g} s")
    L = stability.LIMITS
    out = [f"# {title}", "", f"Regenerate: `{regenerate}`.", "", _provenance(records), "",
           "Cases: " + "; ".join(sizes) + ".", "",
           f"![stability map]({os.path.basename(png)})", "",
           "The variants change one factor at a time around each case's own settings (the case file's), not "
           "the full factorial: the time step (`time.cfl` from 0.05 to 0.5; `time.dt_max` a quarter and twice the usual 1 ms), "
           "`solver.shifting = 0`, the paper's shifting without pair collisions (\"paper shifting\": "
           "`shifting_model = \"paper\"`, `shifting = 0.05`, `collision_distance = 0`), "
           "`solver.kernel_correction = false`, laminar or SPS "
           "(`solver.turbulence`), and `solver.free_surface_threshold` 1.4 and 1.8 (default 1.6). A variant "
           "equal to the case's own setting is not run again (\"= default\").", "",
           "## Outcomes and measures", "",
           "- **failed**: a guard of the solver stopped the run (exit 3, diagnosis in its summary.json, outputs "
           "kept): which guard, and when. **error**: anything else (a crash, a timeout): a bug, not a result.",
           "- **degraded**: the run completed, but at its end (or, for walls and speed, at any snapshot) one of "
           f"these is exceeded: a fluid particle beyond a wall line in a snapshot, or a step that ended inside a solid before the wall backstop put it back (any); max speed over {L['speed']:g} "
           "sqrt(2 g H), H the tank's height (faster than a fall from the lid, with room for jets); the wall "
           f"backstop putting back more than {L['backstop']:g} fluid particles per 1,000 particle-steps (it "
           "holds the fluid off the walls where their pressure does not: summary.json's `wall_contacts`); clustering "
           f"over {_pct(L['clustering'])} (share of fluid particles whose nearest fluid neighbour is nearer "
           f"than dx/2: two particles that close count one kernel's volume twice); voids over "
           f"{_pct(L['voids'])} (area farther than 1.2 dx from every fluid particle and enclosed by fluid, "
           "over the fluid's area n dx^2: a missing particle is no void, two by two missing are); pressure "
           f"noise over {_pct(L['pressure_noise'])} of rho g h (below); for the still tank, a hydrostatic "
           f"error on the mid line over {_pct(L['still_line_error'])} or a max speed over "
           f"{_pct(L['still_speed'])} of sqrt(g h) (issue 2's criteria). **stable**: none of these.",
           "- **pressure noise**: the particle-to-particle jitter of the pressure, divided by rho g h (h the "
           "water's depth at rest): at each fluid particle, the least-squares plane through its fluid "
           "neighbours' pressures within 2 dx (itself left out) is evaluated at the particle; the measure is "
           "the rms of the particle's pressure minus that value. It is zero for any linear pressure field "
           "(hydrostatics) on any particle arrangement, so it reads the noise and not the flow; it needs no "
           "probe, so it is the same measure in all three cases. Wall probes read this noise through their "
           "kernel sums.",
           "- The measures are taken on the snapshots (30 a run) and on the state a stopped run dumps; max speed "
           "is the largest at those times, not between them.", "",
           "## Map", ""]
    cols = [v[0] for v in stability.VARIANTS if any(v[0] in layout[c] for c in layout)]
    out += ["| case | " + " | ".join(cols) + " |", "| --- |" + " --- |" * len(cols)]
    for case, cells in layout.items():
        row = []
        for col in cols:
            ref = cells.get(col)
            if ref is None:
                row.append("")
            elif ref == "= default":
                row.append("= default")
            else:
                cat, why = stability.cell_outcome(by_id, ref)
                row.append(f"**{cat}**" + (f": {why}" if why else ""))
        out.append(f"| {case} | " + " | ".join(row) + " |")
    out += ["", "## Every run", "",
            "| case | variant | outcome | t reached [s] | steps | max speed [m/s] | noise end (max) | clustering end "
            "(max) | voids end (max) | beyond a wall end (max) | steps into a wall | wall contacts | diagnosis |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    def runs_of(cells):  # each cell's run, then its repeats
        for col, ref in cells.items():
            for k, r in enumerate(stability.cell_records(by_id, ref) if ref in by_id else []):
                yield (f"{col} (repeat {k})" if k else col), r

    for case, cells in layout.items():
        for col, r in runs_of(cells):
            if r is None:
                continue
            m = r.get("metrics") or {}
            cat, _ = stability.outcome(r)
            diag = (r["diagnosis"] or r.get("measure_error") or r.get("stderr_tail") or "").replace("|", "/")
            out.append(
                f"| {case} | {col} | {cat} | {_f(r['sim_time'], '{:.4g}')} | {_f(r['steps'], '{}')} | "
                f"{_f(m.get('max_speed'))} | {_pct(m.get('pressure_noise'))} ({_pct(m.get('pressure_noise_max'))}) | "
                f"{_pct(m.get('clustering'))} ({_pct(m.get('clustering_max'))}) | {_pct(m.get('voids'))} "
                f"({_pct(m.get('voids_max'))}) | {_f(m.get('outside'), '{}')} ({_f(m.get('outside_max'), '{}')}) | "
                f"{_f(r.get('wall_escapes'), '{}')} | {_f(r.get('wall_contacts'), '{}')} | {diag} |")
    out += ["", "## Repeat a run", ""]
    for case, cells in layout.items():
        for col, r in runs_of(cells):
            if r is not None:
                out.append(f"- {case}, {col}: `{r['repeat']}`")
    return "\n".join(out) + "\n"


def peers_section(peers: list[dict], source: str | None) -> str:
    """The other solvers' runs drawn on the chart (the diamonds), as a table ("" without any)."""
    if not peers:
        return ""
    lines = ["", f"## Peers (diamonds; record `{source}`)", "",
             "| solver | case | spacing | fluid particles | threads | wall time [s] | steps | error |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in peers:
        if r.get("status") != "completed":
            lines.append(f"| {r.get('peer')} {r.get('method')} | | | | | {r.get('status')} | | |")
            continue
        e = (r.get("ko_front_error") or {}).get("mean_abs", float("nan"))
        lines.append(f"| {r['peer']} {r.get('version', '')} {r['method']} | {r['case']} | a/{r['ratio']} | "
                     f"{r['particles']['fluid']} | {r.get('threads', '')} | {r['wall_s']:.3g} | {r['steps']} | "
                     f"{100 * e:.1f} % |")
    return "\n".join(lines) + "\n"
