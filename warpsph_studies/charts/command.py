"""``warpsph chart accuracy|stability``: run a study's matrix (N runs at a time), keep one JSON record per
run, and draw its chart and markdown page from the records (``--from-records DIR``: no runs).

Outputs in --out (default docs): accuracy.png / accuracy.md, stability.png / stability.md, with
``_quick`` in the names under --quick. Records: --records (default <out>/<name>_records); run folders:
--work (default runs/chart_<name>). A study cut short (--time-limit, Ctrl-C) goes on where it stopped
when the same command is given again: runs with a record are not run again.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys

from warpsph.config import CaseError
from warpsph.io.outputs import write_json_atomic

DEVICES = ("cpu", "cuda")


def add_chart_parser(sub, handler=None) -> None:
    """Add ``chart accuracy|stability``; ``handler`` (args -> exit code) is what runs them (run_chart)."""
    chart = sub.add_parser("chart", help="speed-against-accuracy chart or stability map (runs a matrix of cases)")
    chart.set_defaults(handler=handler or run_chart)
    kinds = chart.add_subparsers(dest="chart", required=True, parser_class=type(chart))
    for name, text in (("accuracy", "error against wall time over resolution, pressure solver, tolerance, device"),
                       ("stability", "stressing cases over time step, shifting, kernel correction, turbulence, "
                                     "free-surface threshold: a stability map")):
        p = kinds.add_parser(name, help=text, description=text)
        p.add_argument("--device", default=None,
                       help="cpu, cuda, or a list (accuracy: cuda,cpu); default cuda if present")
        p.add_argument("--jobs", type=int, default=1, help="runs at a time: local Dask workers, each one run at a "
                                                             "time in its own process (default 1)")
        p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run on a running Dask scheduler (tcp://host:8786) instead of local workers")
        p.add_argument("--quick", action="store_true", help="the small matrix (minutes on a CPU)")
        p.add_argument("--out", default="docs", help="folder of the chart and the markdown page (default docs)")
        p.add_argument("--records", default=None, help="folder of the JSON records (default <out>/<name>_records)")
        p.add_argument("--work", default=None, help="folder of the run folders (default runs/chart_<name>)")
        p.add_argument("--from-records", metavar="DIR", default=None, help="no runs: chart and page from DIR's records")
        p.add_argument("--cases", default=None, help="only these cases (comma-separated)")
        if name == "accuracy":
            p.add_argument("--peers", default=None, metavar="FILE",
                           help="a record of benchmarks/peers (other solvers on the same problems) to draw beside ours")
        if name == "stability":
            p.add_argument("--variants", default=None, help="only these variants, by column name (comma-separated)")
            p.add_argument("--repeats", type=int, default=1, metavar="N",
                           help="run each cell N times, each repeat with gravity 1e-4 stronger again; a cell is "
                                "stable only where all N are (a chaotic flow's verdict can be a draw)")
        p.add_argument("--only", default=None, help="only runs whose id contains one of these (comma-separated)")
        p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                       help="a case value for every run, after the matrix's own (e.g. time.end=1.0)")
        p.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                       help="stop by then (runs in flight stop, stability runs at a checkpoint); run again to go on")
        p.add_argument("--force", action="store_true", help="run again the runs that have a record")
        p.add_argument("--remeasure", action="store_true",
                       help="measure again the runs that have a record, from their run folders (no runs)")


def _cuda_available() -> bool:
    """Asked of a child process, so that this one never loads Warp."""
    probe = "import warp as wp; wp.config.log_level = wp.LOG_ERROR; wp.init(); print(wp.is_cuda_available())"
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True)
    return r.stdout.strip().endswith("True")


def _devices(arg: str | None) -> list[str]:
    if arg is None:
        return ["cuda" if _cuda_available() else "cpu"]
    devs = [d.strip() for d in arg.split(",") if d.strip()]
    bad = [d for d in devs if d not in DEVICES]
    if bad or not devs:
        raise CaseError(f"--device = {arg}: expected cpu, cuda or a comma-separated list of them")
    if "cuda" in devs and not _cuda_available():
        raise CaseError(f"--device = {arg}: no CUDA device is available here")
    return devs


def _names(arg: str | None, allowed, what: str) -> list[str] | None:
    if arg is None:
        return None
    names = [n.strip() for n in arg.split(",") if n.strip()]
    bad = [n for n in names if n not in allowed]
    if bad:
        raise CaseError(f"--{what} = {arg}: unknown {bad[0]!r} (choose from {', '.join(allowed)})")
    return names


def run_chart(args) -> int:
    from . import accuracy, plots, pool, stability, tables

    name, quick = args.chart, args.quick
    stem = name + ("_quick" if quick else "")
    out = args.out
    records_dir = args.from_records or args.records or os.path.join(out, stem + "_records")
    work = args.work or os.path.join("runs", "chart_" + stem)
    if args.jobs < 1:
        raise CaseError(f"--jobs = {args.jobs}: must be at least 1")
    if args.time_limit is not None and args.time_limit <= 0:
        raise CaseError(f"--time-limit = {args.time_limit}: must be > 0")
    study = accuracy if name == "accuracy" else stability
    cases = _names(args.cases, list(study.CASES), "cases")
    os.makedirs(out, exist_ok=True)
    notes, meta = [], {}
    if args.from_records:
        if not os.path.isdir(args.from_records):
            raise CaseError(f"--from-records = {args.from_records}: no such folder")
        meta = pool.read_meta(records_dir)
        records = pool.load_records(records_dir)
        if not records:
            raise CaseError(f"--from-records = {args.from_records}: no records there")
        layout, notes = meta.get("layout", {}), meta.get("notes", [])
        quick = meta.get("quick", quick)
        stem = name + ("_quick" if quick else "")
    else:
        devices = _devices(args.device)
        from warpsph.config import load_case  # validate the overrides once, with a one-line error

        for c in study.CASES.values():
            if c.get("file"):
                load_case(pool.repo_path(c["file"]), args.overrides)
                break
        if name == "accuracy":
            specs = accuracy.matrix(quick, devices, work, cases, args.overrides, log=notes.append)
            for n in notes:
                print(f"warpsph chart: {n}", file=sys.stderr)
            layout = {}
        else:
            if len(devices) != 1:
                raise CaseError(f"--device = {args.device}: the stability map runs on one device")
            variants = _names(args.variants, [v[0] for v in stability.VARIANTS], "variants")
            if args.repeats < 1:
                raise CaseError(f"--repeats = {args.repeats}: must be at least 1")
            specs, layout = stability.matrix(quick, devices[0], cases, variants, args.overrides, args.repeats)
        if args.only:
            keys = [k.strip() for k in args.only.split(",") if k.strip()]
            specs = [s for s in specs if any(k in s.id for k in keys)]
            kept = {s.id for s in specs}
            layout = {c: {k: v for k, v in cells.items() if v == "= default" or v in kept}
                      for c, cells in layout.items()}
        if not specs:
            raise CaseError("no runs match --cases / --variants / --only")
        print(f"warpsph chart {name}: {len(specs)} runs on {', '.join(devices)}, {args.jobs} at a time; "
              f"records in {records_dir}, run folders in {work}", file=sys.stderr)
        os.makedirs(records_dir, exist_ok=True)
        write_json_atomic(os.path.join(records_dir, "_study.json"),
                          {"study": name, "quick": quick, "layout": layout, "notes": notes,
                           "overrides": args.overrides, "argv": _argv()})
        records = pool.run_matrix(specs, records_dir, work, study.measure, jobs=args.jobs,
                                  time_limit=args.time_limit, force=args.force, checkpoints=name == "stability",
                                  remeasure=args.remeasure, scheduler=args.scheduler,
                                  log=lambda m: print(m, file=sys.stderr, flush=True))
        if not records:
            print("warpsph chart: no run has finished yet; nothing to draw", file=sys.stderr)
            return 0
    png = os.path.join(out, stem + ".png")
    md = os.path.join(out, stem + ".md")
    argv = meta.get("argv") if args.from_records else _argv()
    again = ("warpsph " + shlex.join(argv) if argv else f"warpsph chart {name}{' --quick' if quick else ''}")
    again += f"` (runs), or from the records: `warpsph chart {name} --from-records {records_dir} --out {out}"
    label = _title(name, quick, records)
    if name == "accuracy":
        peers = _peers(args.peers)
        plots.accuracy_chart(records, png, label, peers=peers)
        text = tables.accuracy_page(records, png, again, quick, notes) + tables.peers_section(peers, args.peers)
    else:
        plots.stability_map(records, layout, png, label)
        text = tables.stability_page(records, layout, png, again, quick)
    with open(md, "w") as f:
        f.write(text)
    print(f"wrote {png} and {md} ({len(records)} runs)", file=sys.stderr)
    return 0


def _peers(path: str | None) -> list[dict]:
    """The other solvers' runs of a benchmarks/peers record (ours left out: the chart has them)."""
    if not path:
        return []
    try:
        with open(path) as f:
            runs = json.load(f)["runs"]
    except (OSError, ValueError, KeyError) as err:
        raise CaseError(f"--peers = {path}: not a peers record ({err})") from None
    return [r for r in runs if r.get("peer") != "warpsph"]


def _argv() -> list[str]:
    """This command's arguments, without those that only redo work (--force, --remeasure)."""
    return [a for a in sys.argv[1:] if a not in ("--force", "--remeasure")]


def _title(name: str, quick: bool, records: list[dict]) -> str:
    devs = sorted({f"{r['device']} ({r['device_name']})" if r["device_name"] else r["device"] for r in records})
    what = "Speed against accuracy" if name == "accuracy" else "Stability map"
    return f"{what}{' - QUICK (small sizes)' if quick else ''} - {', '.join(devs)}, {len(records)} runs"
