"""Stability where methods fail: the stressing cases, the variants around their settings, the
measures of each run and its outcome. No Warp here (the runs are ``warpsph run`` processes).

The variants change one factor at a time around each case's own settings (not the full factorial):
the time step (time.cfl 0.05-0.5, time.dt_max 0.25 and 2 ms), shifting off (and the paper's shifting
without pair collisions), kernel correction off, laminar or SPS, and the free-surface threshold. A variant equal to the case's own setting is not run
again (its cell reads "= default").
"""

from __future__ import annotations

import math
import os

import numpy as np

from warpsph.config import Guards, load_case
from . import metrics, runs
from .pool import Spec, repo_path

SLOSHING_PERIOD = 1.404  # [s] the forcing period of cases/sloshing.toml

# name: case file, and the overrides of the full and the quick map
CASES = {
    "dam_break": {"file": "cases/dam_break.toml", "what": "dam break to the wall impact, t = 0.3 s",
                  "full": [], "quick": ["particles.spacing=0.0073"]},
    "sloshing": {"file": "cases/sloshing.toml", "what": "sloshing near resonance (T = 0.97 T1)",
                 "full": [f"time.end={20 * SLOSHING_PERIOD:.6g}"],
                 "quick": ["particles.spacing=0.03", f"time.end={5 * SLOSHING_PERIOD:.6g}"]},
    "still_tank": {"file": "cases/still_tank.toml", "what": "still water for a long time",
                   "full": ["time.end=20.0"], "quick": ["particles.spacing=0.05", "time.end=10.0"]},
}

def _variant(column: str, *settings) -> tuple[str, list[str], list[tuple]]:
    """(column, --set items, [(section, key, value)]) from ("section.key", value) pairs."""
    def toml(v):
        return ("true" if v else "false") if isinstance(v, bool) else f'"{v}"' if isinstance(v, str) else f"{v:g}"
    return column, [f"{k}={toml(v)}" for k, v in settings], [(*k.split("."), v) for k, v in settings]


VARIANTS = [
    ("default", [], []),
    # the step over the range a case should run at: cfl 0.05-0.5, dt_max a quarter and twice the default
    _variant("cfl 0.05", ("time.cfl", 0.05)),
    _variant("cfl 0.1", ("time.cfl", 0.1)),
    _variant("cfl 0.2", ("time.cfl", 0.2)),
    _variant("cfl 0.4", ("time.cfl", 0.4)),
    _variant("cfl 0.5", ("time.cfl", 0.5)),
    _variant("dt_max 0.25 ms", ("time.dt_max", 0.00025)),
    _variant("dt_max 2 ms", ("time.dt_max", 0.002)),
    _variant("no shifting", ("solver.shifting", 0.0)),
    # the paper's shifting (eps 0.05) without pair collisions: the defaults before the Fickian shift
    _variant("paper shifting", ("solver.shifting_model", "paper"), ("solver.shifting", 0.05),
             ("solver.collision_distance", 0.0)),
    _variant("no kernel correction", ("solver.kernel_correction", False)),
    _variant("laminar", ("solver.turbulence", "laminar")),
    _variant("SPS", ("solver.turbulence", "sps")),
    _variant("surface threshold 1.4", ("solver.free_surface_threshold", 1.4)),
    _variant("surface threshold 1.8", ("solver.free_surface_threshold", 1.8)),
]
N_SNAPSHOTS = 30  # particle snapshots a run writes (for the measures over time)

# A completed run is "degraded" when one of these is exceeded (docs/stability.md gives the reasons)
LIMITS = {
    "speed": Guards().speed_warning,  # max speed / sqrt(2 g H), H the tank's height (free fall from the
                               # top): 2, the line a run's own warning uses (guards.speed_warning)
    "clustering": 0.01,        # share of fluid particles with a neighbour nearer than dx/2, final state
    "voids": 0.01,             # void area / fluid area, final state
    "pressure_noise": 0.05,    # particle-to-particle pressure jitter / (rho g h), final state
    "still_line_error": 0.02,  # still tank: hydrostatic error on the mid line (issue 2: 2 %)
    "still_speed": 0.01,       # still tank: max speed / sqrt(g h) (issue 2: 1 %)
    "backstop": 0.01,          # wall backstop contacts per 1,000 fluid particle-steps (1 per 10^5: the
                               # walls' target; above it the run leans on the backstop, not on pressure)
}


def backstop_rate(rec: dict) -> float | None:
    """Wall backstop contacts (particles put back off a wall) per 1,000 fluid particle-steps of a
    record (summary.json's counts), or None without them."""
    c, steps = rec.get("wall_contacts"), rec.get("steps")
    fluid = (rec.get("particles") or {}).get("fluid")
    if c is None or not steps or not fluid:
        return None
    return 1000.0 * c / (fluid * steps)


def _is_default(case, settings) -> bool:
    """The case has these settings already (a variant that would repeat the default run)."""
    return bool(settings) and all(getattr(getattr(case, sec), key, object()) == v for sec, key, v in settings)


def snapshot_every(n_outputs: int, n_snapshots: int = N_SNAPSHOTS) -> int:
    """Output intervals between snapshots: about n_outputs / n_snapshots, a divisor of n_outputs where
    one is near (then the last snapshot falls on the end time; else it is within k outputs of it)."""
    k = max(1, math.ceil(n_outputs / n_snapshots - 1e-9))
    for j in sorted(range(max(1, k // 2), 2 * k + 1), key=lambda j: abs(j - k)):
        if n_outputs % j == 0:
            return j
    return k


REPEAT_STEP = 1e-4  # each repeat of a cell takes gravity this much stronger again (relative)


def repeat_overrides(path: str, overrides: list[str], k: int) -> list[str]:
    """The --set item of a cell's repeat k (k >= 1): its own gravity made k * REPEAT_STEP stronger (1
    mm/s^2 a repeat). That changes nothing a user would call the physics, but a chaotic flow (a slosh
    near resonance) then takes another path: a verdict that one run gives and its repeats do not is
    the flow's draw, not the setting's (docs/volume.md: the quick sloshing row put back 27 particles
    with the defaults and 159-181 with dt_max 1 % off). (A step 1 % shorter is no perturbation where
    the steps land on the output times: the dam break's repeats then ran the same steps.)"""
    gx, gy = load_case(path, overrides).fluid_properties.gravity
    f = 1.0 + k * REPEAT_STEP
    return [f"fluid_properties.gravity=[{gx * f:.9g}, {gy * f:.9g}]"]


def cell_records(by_id: dict, ref: str) -> list:
    """A cell's records: its run's (None when missing) and its repeats' that exist (``ref/r1``, ...)."""
    out, k = [by_id.get(ref)], 1
    while f"{ref}/r{k}" in by_id:
        out.append(by_id[f"{ref}/r{k}"])
        k += 1
    return out


RANK = {"stable": 0, "degraded": 1, "failed": 2, "error": 3}


def worst_record(by_id: dict, ref: str) -> dict | None:
    """The record of a cell whose outcome is the cell's (the first such run; a missing run last)."""
    return max(cell_records(by_id, ref), key=lambda r: RANK.get(outcome(r)[0], -1))


def cell_outcome(by_id: dict, ref: str) -> tuple[str, str]:
    """(category, why) of a map cell: outcome() of its run alone, or over the run and its repeats the
    worst of them, saying in how many it came ("degraded in 2 of 3: backstop ..."); a cell is stable
    only where every repeat is."""
    recs = cell_records(by_id, ref)
    if len(recs) == 1:
        return outcome(recs[0])
    res = [outcome(r) for r in recs]
    ran = [c for c in res if c[0] != "not run"]
    if not ran:
        return "not run", ""
    cat, why = max(ran, key=lambda c: RANK.get(c[0], 4))
    n = sum(1 for c in ran if c[0] == cat)
    text = f"{n} of {len(ran)}" if cat == "stable" else f"in {n} of {len(ran)}" + (f": {why}" if why else "")
    return cat, text


def matrix(quick: bool, device: str, cases=None, variants=None, extra=(), repeats: int = 1
           ) -> tuple[list[Spec], dict]:
    """The runs of the map, and the map's layout {case: {column: spec id or "= default"}}. ``extra``:
    --set items applied to every run after the map's own (e.g. a smaller spacing). ``repeats`` > 1:
    each cell also runs repeats - 1 times with gravity a little stronger (repeat_overrides; ids
    ``<cell>/r1``, ...), and its verdict is over all of them (cell_outcome)."""
    specs, layout = [], {}
    for name, c in CASES.items():
        if cases and name not in cases:
            continue
        path = repo_path(c["file"])
        base = c["quick" if quick else "full"] + list(extra)
        case = load_case(path, base)
        every = snapshot_every(max(1, round(case.time.end / case.time.output_interval)))
        outputs = [f"output.snapshot_interval={every * case.time.output_interval:.9g}", "output.snapshots=true",
                   "output.walls=true"]
        layout[name] = {}
        for col, over, setting in VARIANTS:
            if variants and col not in variants and col != "default":
                continue
            if _is_default(case, setting):
                layout[name][col] = "= default"
                continue
            sid = f"stability/{name}/{col.replace(' ', '_')}/{device}"
            area = sum((b.max[0] - b.min[0]) * (b.max[1] - b.min[1]) for b in case.fluid)
            cost = case.time.end / case.time.dt_max * area / case.particles.spacing**2
            overrides = c["quick" if quick else "full"] + over + list(extra) + outputs
            labels = {"case": name, "variant": col, "spacing": case.particles.spacing, "end": case.time.end,
                      "quick": quick}
            specs.append(Spec(sid, "stability", name, path, overrides, labels, device, cost, case.time.end))
            for k in range(1, repeats):
                specs.append(Spec(f"{sid}/r{k}", "stability", name, path,
                                  overrides + repeat_overrides(path, overrides, k), {**labels, "repeat": k},
                                  device, cost, case.time.end))
            layout[name][col] = sid
    return specs, layout


def measure(spec: Spec, rec: dict) -> dict:
    """The measures of one run, from its folder (definitions: warpsph_studies/charts/metrics.py).
    Over the frames (snapshots and the dumped state of a stopped run): max speed; at the last frame
    and at their worst: pressure jitter / (rho g h), clustering, voids, particles through walls;
    for the still tank also the hydrostatic errors."""
    d = rec["run_dir"]
    case = runs.run_case(d)
    dx, L, H, closed, g = case.spacing, case.length, case.height, case.closed, case.g
    scale = case.hydrostatic_scale
    fr = runs.frames(d)
    if not fr:
        return {}
    first = fr[0]
    series = {"t": [], "max_speed": [], "pressure_noise": [], "clustering": [], "voids": [], "outside": []}
    for f in fr:
        v = np.linalg.norm(f["v"], axis=1)
        series["t"].append(f["t"])
        series["max_speed"].append(float(np.nanmax(v)) if np.isfinite(v).any() else math.nan)
        series["pressure_noise"].append(metrics.pressure_jitter(f["x"], f["p"], dx) / scale)
        series["clustering"].append(metrics.clustering_fraction(f["x"], dx))
        series["voids"].append(metrics.void_fraction(f["x"], dx))
        series["outside"].append(metrics.outside_count(f["x"], L, H, closed, runs.tank_offset(f, first)))
    last = fr[-1]
    out = {
        "t_last": last["t"], "frames": len(fr), "fluid": len(last["x"]),
        "max_speed": float(np.nanmax(series["max_speed"])),
        "pressure_noise": series["pressure_noise"][-1],
        "pressure_noise_max": float(np.nanmax(series["pressure_noise"])),
        "clustering": series["clustering"][-1], "clustering_max": float(np.nanmax(series["clustering"])),
        "voids": series["voids"][-1], "voids_max": float(np.nanmax(series["voids"])),
        "outside": series["outside"][-1], "outside_max": int(max(series["outside"])),
        "series": series,
    }
    out["speed"] = out["max_speed"] / math.sqrt(2 * g * H) if g > 0 else math.nan
    if spec.case_name == "still_tank":
        surface = case.depth  # the depth asked for (not the top particle row)
        out["still_line_error"] = metrics.hydrostatic_line_error(last["x"], last["p"], surface, L / 2, dx,
                                                                 case.density, g)
        out["still_rms_error"] = metrics.hydrostatic_rms(last["x"], last["p"], surface, dx, case.depth,
                                                         case.density, g)
        out["still_speed"] = out["max_speed"] / math.sqrt(g * case.depth)
    return out


def outcome(rec: dict | None) -> tuple[str, str]:
    """(category, why): "stable"; "degraded" (completed, a limit of LIMITS exceeded: which);
    "failed" (a guard stopped it: which, when); "error" (a crash, a timeout, no measures);
    "not run"."""
    if rec is None:
        return "not run", ""
    if rec["status"] == "unstable":
        return "failed", f"{rec['guard'] or 'guard'} at t = {rec['t_fail']:.3g} s"
    if rec["status"] != "completed":
        return "error", f"{rec['status']} (exit {rec['exit_code']})"
    m = rec.get("metrics") or {}
    if not m:
        return "error", "no measures: " + rec.get("measure_error", "no snapshots")
    why = []
    # through a wall: beyond a wall line in a snapshot, or (summary.json) a step that ended in a solid
    # before the backstop put the particle back
    through = max(m.get("outside_max", 0), rec.get("wall_escapes") or 0)
    if through > 0:
        why.append(f"{through} through walls")
    if m.get("speed") is not None and not m["speed"] <= LIMITS["speed"]:
        why.append(f"speed {m['max_speed']:.3g} m/s")
    rate = backstop_rate(rec)
    if rate is not None and rate > LIMITS["backstop"]:
        why.append(f"backstop {rate:.2g} per 1,000 particle-steps")
    for key, text in (("clustering", "clustering"), ("voids", "voids"), ("pressure_noise", "pressure noise"),
                      ("still_line_error", "not hydrostatic"), ("still_speed", "not still")):
        value = m.get(key)
        if value is not None and not (value <= LIMITS[key]):  # NaN counts as exceeded
            why.append(f"{text} {_pct(value)}")
    return ("degraded", ", ".join(why)) if why else ("stable", "")


def _pct(v: float) -> str:
    if v is None or not math.isfinite(v):
        return "n/a"
    return f"{100 * v:.0f} %" if abs(v) >= 1 else f"{100 * v:.2g} %"
