"""Speed against accuracy: the validation cases, the matrix of settings and the error of each run.
No Warp here (the runs are ``warpsph run`` processes).

Validation cases and their error:
- dam_break: the front against Koshizuka & Oka, mean |relative error| of Z/a over their points with
  T in [0.8, 3.0] (metrics.ko_front_error); the run ends at t = 0.25 s (T = 2.9).
- still_tank: after 2 s, the largest relative error of the pressure against rho g (h - y), h the
  water's depth the case asked for, on the vertical line at mid-tank, below the top row
  (metrics.hydrostatic_line_error, as tests/test_still_tank.py).
- sloshing_period: a free mode-1 standing wave, linear_sloshing.free_wave (tank 0.4 m
  long, 0.2 m deep, its amplitude and length of run, its gauge and its fit of the period), as a case
  file run by ``warpsph run``: |T_measured / T_linear theory - 1|.
The factors: resolution (particles.spacing), pressure solver (cg: CG with the multigrid preconditioner,
the default; cg-diag: CG with the diagonal one; jacobi), tolerance, device.
"""

from __future__ import annotations

import math
import os

import numpy as np

from warpsph.config import Solver, case_from_dict, dump_toml, load_case, resolve_preconditioner
from .. import linear_sloshing as ls
from . import metrics, runs
from .pool import Spec, repo_path

A = 0.146  # [m] the dam-break column's width
SOLVERS_FULL = [(s, tol) for s in ("cg", "cg-diag", "jacobi") for tol in (1e-3, 1e-4, 1e-5)]
SOLVERS_QUICK = [("cg", 1e-3), ("cg", 1e-4), ("cg-diag", 1e-4), ("jacobi", 1e-4)]
# the solver labels and the case settings they stand for
SOLVER_SETTINGS = {
    "cg": ['solver.pressure="cg"', 'solver.preconditioner="multigrid"'],
    "cg-diag": ['solver.pressure="cg"', 'solver.preconditioner="jacobi"'],
    "jacobi": ['solver.pressure="jacobi"'],
}
SOLVER_COST = {"cg": 1.0, "cg-diag": 1.5, "jacobi": 3.0}  # rough relative run times, for scheduling


def solver_label(solver, n_fluid: int) -> str:
    """The chart's name of a case's [solver] setting at n_fluid fluid particles."""
    if solver.pressure == "jacobi":
        return "jacobi"
    return "cg" if resolve_preconditioner(solver.preconditioner, n_fluid) == "multigrid" else "cg-diag"


def fluid_estimate(case, dx: float) -> int:
    """Fluid particles of the case's blocks at spacing dx (cells of the lattice; no builder run)."""
    return int(sum(round((b.max[0] - b.min[0]) / dx) * round((b.max[1] - b.min[1]) / dx) for b in case.fluid))

CASES = {
    "dam_break": {
        "file": "cases/dam_break.toml", "error": "mean |Z/a error| vs K&O, T in [0.8, 3]",
        "full": [A / 20, A / 40, A / 80], "quick": [A / 10, A / 20],
        "overrides": ["time.end=0.25", "output.snapshots=false"], "targets": [0.10, 0.05],
        "label": lambda dx: f"a/{A / dx:.0f}",
    },
    "still_tank": {
        "file": "cases/still_tank.toml", "error": "max hydrostatic error on the mid line at 2 s",
        "full": [0.025, 0.0125, 0.00625], "quick": [0.05, 0.025],
        "overrides": ["time.end=2.0", "output.walls=false"],  # and a snapshot at the end (matrix)
        "targets": [0.02, 0.005], "label": lambda dx: f"dx {1000 * dx:g} mm",
    },
    "sloshing_period": {
        "file": None, "error": "|mode-1 period / linear theory - 1|",
        "full": [0.02, 0.01, 0.005], "quick": [0.02, 0.01], "default_spacing": 0.01,
        "overrides": [], "targets": [0.02, 0.005], "label": lambda dx: f"dx {1000 * dx:g} mm",
    },
}


def _free_wave_settings() -> dict:
    """amplitude, periods (and seeding, where it has one) as linear_sloshing.free_wave's defaults."""
    import inspect

    par = inspect.signature(ls.free_wave).parameters
    out = {"amplitude": 0.005, "periods": 2.2}
    out.update({k: par[k].default for k in ("amplitude", "periods", "seeding") if k in par})
    return out


def _free_wave_case(spacing: float, folder: str) -> str:
    """Write linear_sloshing.free_wave's case (its defaults, sampled every 10 ms, a gauge 3 spacings
    from the left wall) at this spacing; return its path."""
    fw = _free_wave_settings()
    t1 = 2 * math.pi / ls.natural_frequency(1)
    d = ls.base_case(spacing, fw["periods"] * t1, 0.01)
    d["name"] = "sloshing_period"
    d["initial_surface"] = {"mode": 1, "amplitude": fw["amplitude"]}
    if "seeding" in fw:
        d["initial_surface"]["seeding"] = fw["seeding"]
    d["probes"] = [{"name": "eta", "kind": "wave_gauge", "x": 3 * spacing}]
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, f"sloshing_period_dx{1000 * spacing:g}mm.toml")
    with open(path, "w") as f:
        f.write(dump_toml(case_from_dict(d, path)))
    return path


def matrix(quick: bool, devices: list[str], work_dir: str, cases=None, extra=(), log=print) -> list[Spec]:
    """The runs of the study; ``extra``: --set items for every run, after the matrix's own."""
    specs = []
    solvers = SOLVERS_QUICK if quick else SOLVERS_FULL
    for name, c in CASES.items():
        if cases and name not in cases:
            continue
        for dx in c["quick" if quick else "full"]:
            if c["file"]:
                path = repo_path(c["file"])
                case = load_case(path)
                default = (solver_label(case.solver, fluid_estimate(case, dx)), case.solver.tolerance,
                           case.particles.spacing)
            else:
                path = _free_wave_case(dx, os.path.join(work_dir, "cases"))
                default = (solver_label(Solver(), fluid_estimate(load_case(path), dx)), Solver().tolerance,
                           c["default_spacing"])
            end = load_case(path, c["overrides"] + list(extra)).time.end
            snap = [f"output.snapshot_interval={end:.9g}"] if name == "still_tank" else []
            for solver, tol in solvers:
                for dev in devices:
                    res = c["label"](dx)
                    sid = f"accuracy/{name}/{res.replace(' ', '')}/{solver}/{tol:g}/{dev}"
                    over = [f"particles.spacing={dx:.9g}", *SOLVER_SETTINGS[solver],
                            f"solver.tolerance={tol:g}"] + c["overrides"] + list(extra) + snap
                    labels = {"case": name, "resolution": res, "spacing": dx, "solver": solver, "tolerance": tol,
                              "default_solver": (solver, tol) == default[:2],
                              "default_spacing": math.isclose(dx, default[2], rel_tol=1e-6), "quick": quick}
                    cost = end / 1e-3 / dx**2 * SOLVER_COST[solver] * (2 if dev == "cpu" else 1)
                    specs.append(Spec(sid, "accuracy", name, path, over, labels, dev, cost, end))
    return specs


def measure(spec: Spec, rec: dict) -> dict:
    """{"error": the case's error (NaN when the run did not reach the end it needs), ...details}."""
    d = rec["run_dir"]
    if spec.case_name == "dam_break":
        pr = runs.probes(d)
        r = metrics.ko_front_error(pr["t"], pr["front"])
        return {"error": r["mean_abs"], "ko_T": r["T"], "ko_error": r["error"]}
    if spec.case_name == "still_tank":
        case = runs.run_case(d)
        fr = runs.frames(d, max_frames=1000)
        if rec["status"] != "completed" or len(fr) < 2 or abs(fr[-1]["t"] - case.end) > 1e-6:
            return {"error": math.nan}
        last = fr[-1]
        err = metrics.hydrostatic_line_error(last["x"], last["p"], case.depth, case.length / 2, case.spacing,
                                             case.density, case.g)
        return {"error": err, "t": last["t"]}
    if spec.case_name == "sloshing_period":
        pr = runs.probes(d)
        case = runs.run_case(d)
        t, eta = pr["t"], pr["eta"]
        ok = np.isfinite(eta) & (t > 0)  # from the first output on, as free_wave samples
        if rec["status"] != "completed" or ok.sum() < 20:
            return {"error": math.nan}
        w1 = ls.natural_frequency(1, case.length, case.depth, case.g)
        w = ls.fit_frequency(t[ok], eta[ok], w1)
        return {"error": abs(w1 / w - 1.0), "period": 2 * math.pi / w, "period_theory": 2 * math.pi / w1}
    raise ValueError(f"unknown accuracy case {spec.case_name!r}")


def label(rec: dict, with_device: bool = False) -> str:
    lb = rec["labels"]
    s = f"{lb['resolution']} {lb['solver']} {lb['tolerance']:g}"
    return s + f" {rec['device']}" if with_device else s


def answers(records: list[dict]) -> dict:
    """Per case: the Pareto front (record ids), the fastest run for each stated accuracy, and where
    the default settings sit. Wall time: the run's time-stepping loop (summary.json wall_time_s)."""
    out = {}
    for name, c in CASES.items():
        rs = [r for r in records if r["case_name"] == name]
        if not rs:
            continue
        cost = [r["wall_time_s"] if r["wall_time_s"] is not None else math.nan for r in rs]
        err = [(r.get("metrics") or {}).get("error", math.nan) for r in rs]
        err = [math.nan if e is None else e for e in err]
        front = metrics.pareto_front(cost, err)
        fastest = {}
        for target in c["targets"]:
            k = metrics.fastest_within(cost, err, target)
            fastest[target] = None if k is None else rs[k]["id"]
        defaults = []
        for k, r in enumerate(rs):
            if not r["labels"]["default_solver"]:
                continue
            if not math.isfinite(err[k]):
                where = "no error (the run did not finish)"
            elif k in front:
                where = "on the front"
            else:
                j = metrics.fastest_within(cost, err, err[k])
                where = (f"off the front: {label(rs[j])} reaches its error in {cost[j]:.3g} s "
                         f"({cost[k] / cost[j]:.2f}x faster)")
            defaults.append({"id": r["id"], "shipped": r["labels"]["default_spacing"], "where": where})
        out[name] = {"front": [rs[k]["id"] for k in front], "fastest": fastest, "defaults": defaults}
    return out
