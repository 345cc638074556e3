"""The shipped cases at several time steps: does each run to its end with no guard tripped?

    python -m benchmarks.dt_sweep [--cases cases/still_tank.toml cases/dam_break.toml ...]
        [--cfls 0.1 0.2 0.4] [--dt-max-ms ...] [--periods P] [--end T] [--device cpu|cuda]
        [--jobs 1] [--timeout S] [--set KEY=VALUE ...] [--out benchmarks/results/dt_sweep.jsonl]

Each run is an ordinary ``warpsph run CASE --set time.cfl=C [--set time.dt_max=D]`` in a process of
its own (outputs under ``--work``), with the case's own settings but for the step; ``--end`` (seconds)
or ``--periods`` (of the case's sine motion) shortens every run (a case without a sine motion keeps
its end under ``--periods``). One JSON line a run in ``--out`` as it ends, read from the run's
summary.json: status (completed, or the guard that stopped it: exit 3), the time reached, the
backstop's put-backs per 1,000 particle-steps, the wet area's and the mean level's largest drift,
PPE iterations a step. A sweep run again skips the runs already in ``--out`` (same case, step,
end, device and overrides). The table it prints is the issue's question: every case, every step.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHIPPED = ["cases/still_tank.toml", "cases/dam_break.toml", "cases/sloshing.toml"] + [
    f"cases/paper/{n}.toml" for n in ("no_baffle", "vertical_D025", "vertical_D050", "horizontal_D025_hb030",
                                      "horizontal_D025_hb060", "horizontal_D050_hb030", "horizontal_D050_hb060")]


def case_end(path: str, periods: float | None, end: float | None) -> float | None:
    """The end [s] a run of the case at path gets: end, or periods of its sine motion, or None (its own)."""
    if end is not None:
        return end
    if periods is None:
        return None
    from warpsph.case_file import load_case

    case = load_case(os.path.join(ROOT, path))
    if case.motion.kind != "sine":
        return None
    return min(periods * case.motion.period, case.time.end)


def run_one(path: str, cfl: float, dt_max: float | None, end: float | None, device: str, work: str,
            timeout: float, sets=()) -> dict:
    """One run of the case at path with time.cfl = cfl (and time.dt_max [s], time.end [s] if given)."""
    tag = f"{os.path.splitext(os.path.basename(path))[0]}_cfl{cfl:g}" + (f"_dt{dt_max * 1e3:g}ms" if dt_max else "")
    out = os.path.join(work, tag)
    args = [sys.executable, "-m", "warpsph", "run", os.path.join(ROOT, path), "--device", device, "--quiet",
            "--out", out, "--set", f"time.cfl={cfl}", "--set", "output.snapshots=false"]
    if dt_max:
        args += ["--set", f"time.dt_max={dt_max}"]
    if end is not None:
        args += ["--set", f"time.end={end}"]
    for s in sets:
        args += ["--set", s]
    try:
        p = subprocess.run(args, capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return {"status": "timeout", "diagnosis": f"more than {timeout:g} s"}
    try:
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
    except (OSError, ValueError):
        return {"status": "crashed", "exit_code": p.returncode,
                "diagnosis": (p.stderr.strip().splitlines() or ["no output"])[-1][:300]}
    vol = s.get("volume", {})
    return {"status": s["status"], "exit_code": p.returncode, "diagnosis": s.get("diagnosis", ""),
            "n_fluid": s["particles"]["fluid"], "steps": s["steps"], "t_reached": s["sim_time"],
            "wall_contacts": s.get("wall_contacts"), "wall_escapes": s.get("wall_escapes"),
            "contacts_per_1000": s.get("wall_contacts_per_1000_particle_steps"),
            "clips_per_1000": s.get("wall_clips_per_1000_particle_steps"),
            "area_drift_max": vol.get("area_drift_max"), "level_drift_max": vol.get("level_drift_max"),
            "ppe_iterations_mean": s.get("ppe_iterations_mean"), "wall_s": s.get("wall_time_s"),
            "max_speed_peak": s.get("max_speed_peak"), "warnings": s.get("warnings", [])}


def key(r: dict) -> tuple:
    return (r["case"], r["cfl"], r.get("dt_max"), r.get("end"), r["device"], tuple(r.get("sets", ())))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=SHIPPED, help="case files, relative to the project root")
    ap.add_argument("--cfls", type=float, nargs="+", default=[0.1, 0.2, 0.4])
    ap.add_argument("--dt-max-ms", type=float, nargs="*", default=[], help="dt_max values [ms] (default: the case's)")
    ap.add_argument("--periods", type=float, default=None, help="shorten sine cases to this many periods")
    ap.add_argument("--end", type=float, default=None, help="shorten every run to this end [s]")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=7200.0, help="seconds a run may take")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a case-file override laid over every run (repeatable)")
    ap.add_argument("--work", default=os.path.join(ROOT, "runs", "dt_sweep"))
    ap.add_argument("--out", default=os.path.join(ROOT, "benchmarks", "results", "dt_sweep.jsonl"))
    a = ap.parse_args(argv)
    from warpsph.schema import CaseError

    from warpsph.case_file import load_case

    try:  # a missing case or a bad override is the user's mistake, said once, not a crash of every run
        for c in a.cases:
            load_case(os.path.join(ROOT, c), a.sets)
        ends = {c: case_end(c, a.periods, a.end) for c in a.cases}
        for c, e in ends.items():
            load_case(os.path.join(ROOT, c), [*a.sets, *([f"time.end={e}"] if e is not None else [])])
    except (CaseError, OSError) as err:
        print(err, file=sys.stderr)
        return 2
    done = {}
    if os.path.exists(a.out):
        for line in open(a.out):
            r = json.loads(line)
            done[key(r)] = r
    dts = [d * 1e-3 for d in a.dt_max_ms] or [None]
    plan = [{"case": c, "cfl": cfl, "dt_max": d, "end": ends[c], "device": a.device,
             **({"sets": list(a.sets)} if a.sets else {})} for c in a.cases for d in dts for cfl in a.cfls]
    todo = [p for p in plan if key(p) not in done]
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    with cf.ThreadPoolExecutor(max_workers=a.jobs) as pool, open(a.out, "a") as out:
        futures = {pool.submit(run_one, p["case"], p["cfl"], p["dt_max"], p["end"], a.device, a.work, a.timeout,
                               a.sets): p for p in todo}
        for fut in cf.as_completed(futures):
            r = {**futures[fut], **fut.result()}
            out.write(json.dumps(r) + "\n")
            out.flush()
            done[key(r)] = r
            dt = "" if not r["dt_max"] else " dt_max %g ms" % (r["dt_max"] * 1e3)
            print(f"{r['case']} cfl {r['cfl']:g}{dt}: {r['status']} {r.get('diagnosis', '')[:100]}", flush=True)
    rows = [done[key(p)] for p in plan]
    print("| case | cfl | dt_max | end [s] | outcome | put back per 1,000 | area drift max | level drift max | PPE it. | wall [s] |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    f = lambda v, fmt: "" if v is None else format(v, fmt)  # noqa: E731
    for r in rows:
        print(f"| {os.path.basename(r['case'])} | {r['cfl']:g} | {f(r['dt_max'] and r['dt_max'] * 1e3, 'g')} | "
              f"{f(r.get('t_reached'), '.3g')} | {r['status']} | {f(r.get('contacts_per_1000'), '.3g')} | "
              f"{f(r.get('area_drift_max'), '+.2%')} | {f(r.get('level_drift_max'), '+.2%')} | "
              f"{f(r.get('ppe_iterations_mean'), '.0f')} | {f(r.get('wall_s'), '.0f')} |")
    ok = sum(r["status"] == "completed" for r in rows)
    print(f"{ok} of {len(rows)} runs completed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
