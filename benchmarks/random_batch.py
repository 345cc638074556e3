"""Many random cases, the defaults untouched: how many of them run to their end.

    python -m benchmarks.random_batch [--seed 1] [--count 50] [--first 0] [--particles 2000 8000]
        [--periods 3] [--device cpu|cuda] [--jobs 1] [--set KEY=VALUE ...]
        [--out benchmarks/results/random_batch.jsonl]

Draws cases ``(seed, first) .. (seed, first + count - 1)`` with tests/random_cases.py (random tanks,
depths, sways, phases and zero to two baffles, see there), runs each in a process of its own (a case
that crashes the process is a recorded failure, not a stopped batch), one JSON line each in ``--out``
as it ends (a batch run again skips the cases already there), and prints the tally: completed,
stopped by a guard (and which), NaN probes, and the backstop's contacts per 1,000 particle-steps.
``--set`` lays case-file overrides over every case (``--set solver.volume_relaxation_time=0.5``): the
batch then measures that setting, and its records carry the overrides (a batch with other overrides
is another batch, not one to skip from).
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tests"))  # the generator lives beside the tests that use it

import random_cases as rc  # noqa: E402

CHILD = (
    "import json, sys; sys.path.insert(0, {tests!r}); import warp as wp; wp.config.log_level = wp.LOG_ERROR; "
    "wp.config.quiet = True; import random_cases as rc; from warpsph.case_file import apply_overrides; "
    "d = apply_overrides(rc.random_case({seed}, {index}, ({n0}, {n1}), {periods}), {sets!r}); "
    "r = rc.run_case(d, {device!r}); "
    "r['case'] = rc.describe(d); print('RESULT ' + json.dumps(r, default=float))"
)


def run_one(seed: int, index: int, parts, periods: float, device: str, timeout: float, sets=()) -> dict:
    code = CHILD.format(tests=os.path.join(ROOT, "tests"), seed=seed, index=index, n0=parts[0], n1=parts[1],
                        periods=periods, device=device, sets=list(sets))
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    try:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {"status": "timeout", "diagnosis": f"more than {timeout:g} s"}
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    return {"status": "crashed", "diagnosis": (p.stderr.strip().splitlines() or ["no output"])[-1][:300],
            "exit_code": p.returncode}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, default=50)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--particles", type=int, nargs=2, default=list(rc.DEFAULT_PARTICLES))
    ap.add_argument("--periods", type=float, default=rc.DEFAULT_PERIODS)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--timeout", type=float, default=3600.0, help="seconds a case may take")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="a case-file override laid over every case (repeatable)")
    ap.add_argument("--out", default=os.path.join(ROOT, "benchmarks", "results", "random_batch.jsonl"))
    a = ap.parse_args(argv)
    done = {}
    if os.path.exists(a.out):
        for line in open(a.out):
            r = json.loads(line)
            done[(r["seed"], r["index"], tuple(r["particles"]), r["periods"], r["device"],
                  tuple(r.get("sets", ())))] = r
    sets = tuple(a.sets)
    if sets:  # a bad override is the user's mistake, not a crash of every case: say so once
        from warpsph.case_file import apply_overrides
        from warpsph.schema import CaseError
        try:
            apply_overrides(rc.random_case(a.seed, a.first, tuple(a.particles), a.periods), sets, "random_batch")
        except CaseError as err:
            print(err, file=sys.stderr)
            return 2
    todo = [i for i in range(a.first, a.first + a.count)
            if (a.seed, i, tuple(a.particles), a.periods, a.device, sets) not in done]
    with cf.ThreadPoolExecutor(max_workers=a.jobs) as pool, open(a.out, "a") as out:
        futures = {pool.submit(run_one, a.seed, i, a.particles, a.periods, a.device, a.timeout, sets): i for i in todo}
        for fut in cf.as_completed(futures):
            i = futures[fut]
            r = {"seed": a.seed, "index": i, "particles": a.particles, "periods": a.periods, "device": a.device,
                 **({"sets": list(sets)} if sets else {}), **fut.result()}
            out.write(json.dumps(r) + "\n")
            out.flush()
            done[(a.seed, i, tuple(a.particles), a.periods, a.device, sets)] = r
            print(f"case {i}: {r['status']} {r.get('diagnosis', '')[:120]}", flush=True)
    rows = [r for k, r in done.items() if k[0] == a.seed and a.first <= k[1] < a.first + a.count
            and k[2] == tuple(a.particles) and k[3] == a.periods and k[4] == a.device and k[5] == sets]
    tally = {}
    for r in rows:
        tally[r["status"]] = tally.get(r["status"], 0) + 1
    rates = sorted(r.get("contacts_per_1000", 0.0) for r in rows if r["status"] == "completed")
    print(f"{len(rows)} cases (seed {a.seed}, {a.particles[0]}-{a.particles[1]} fluid, {a.periods:g} periods, "
          f"{a.device}{', ' + ' '.join(sets) if sets else ''}): " + ", ".join(f"{v} {k}" for k, v in sorted(tally.items())))
    if rates:
        print(f"backstop contacts per 1,000 particle-steps of the completed: median {rates[len(rates) // 2]:.3g}, "
              f"max {rates[-1]:.3g}; above 0.01 (degraded): {sum(x > 0.01 for x in rates)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
