"""Time the ISPH step and its stages on the sloshing and dam-break cases, against Warp's SPH example
and the card's copy bandwidth.

    python -m benchmarks.step [--device cpu|cuda] [--case sloshing dam_break] [--sizes 10000 ...]
        [--steps N] [--warmup N] [--stage-steps N] [--no-graph] [--grid-dims NX,NY]
        [--check-graph] [--no-baseline] [--label TEXT] [--out benchmarks/results/NAME.json]

Sizes are fluid particle counts; the spacing is set to give about that many (sqrt(fluid area / n)).
Per size: build, ``--warmup`` steps (compilation, graph capture), then ``--steps`` steps of the
normal loop (``Simulation.advance``, no synchronize inside) timed as a whole: that is the step
figure. Then ``--stage-steps`` steps through the benchmark-only staged path (a synchronize around
each stage: ``stages.py``), one more counted for bytes (``floor.py``), and the CG iteration alone
(captured on CUDA). Prints a table and writes a JSON record (``--out``); never judges the figures.
Particle-steps count every particle the step computes (fluid, wall and dummy).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CASES = {"sloshing": "cases/sloshing.toml", "dam_break": "cases/dam_break.toml"}
DEFAULT_SIZES = {"cuda": [10_000, 100_000, 1_000_000, 4_000_000], "cpu": [2_000]}
# The sloshing case starts smoothly (ramp = one period): its first steps are hydrostatic and the
# PPE converges without iterating (measured: 0 iterations a step for 30 steps at 10,000 particles).
# The benchmark starts the tank impulsively (the paper's start), so that the PPE works from the first
# step as it does mid-run (about 120 iterations a step at 10,000 particles, CPU). Recorded per run.
CASE_OVERRIDES = {"sloshing": ["motion.ramp=0"], "dam_break": []}


def spacing_for(case, n_fluid: int) -> float:
    """Spacing [m] (4 significant digits) giving about n_fluid particles in the case's fluid blocks."""
    area = sum((b.max[0] - b.min[0]) * (b.max[1] - b.min[1]) for b in case.fluid)
    dx = math.sqrt(area / n_fluid)
    return float(f"{dx:.4g}")


def _sync(device):
    import warp as wp

    wp.synchronize_device(device)


def _advance_steps(sim, n: int) -> None:
    """About n steps of the normal loop (a chunk's dt may shrink when the speed grows: then more)."""
    sim.advance(sim.state.t + n * sim._next_dt())


def _neighbour_means(sim) -> dict:
    m = sim.model
    counts = sim.solver.nbr_count.numpy().astype(np.float64)
    parts = {"all": counts, m.n_fluid: counts[: m.n_fluid], m.n_wall: counts[m.n_fluid: m.n_rows],
             m.n_dummy: counts[m.n_rows:], m.n: counts}
    return {k: float(v.mean()) if v.size else 0.0 for k, v in parts.items()}


def _replace_grid(sim, dims: str) -> tuple[int, int]:
    """Benchmark-only: a hash grid of other dimensions NX,NY than the solver's (``grid_dims``: the
    tank and its travel, one cell per support radius); 128,128 is the fixed grid of earlier versions."""
    import warp as wp

    m = sim.model
    nx, ny = (int(v) for v in dims.split(","))
    grid = wp.HashGrid(nx, ny, 1, device=m.device)
    grid.reserve(m.n)
    sim.solver.grid = grid
    return nx, ny


def measure(case_name: str, size: int, device, steps: int, warmup: int, stage_steps: int,
            graph: bool = True, grid_dims: str = "", overrides=()) -> dict:
    """One case at one size: the record of a run (see the module docstring)."""
    from warpsph.config import load_case
    from warpsph.simulation import Simulation, Unstable

    from .floor import LaunchCounter, count_launches, ppe_iteration_flops
    from .stages import staged_steps, time_ppe_iterations

    path = os.path.join(ROOT, CASES[case_name])
    dx = spacing_for(load_case(path), size)
    overrides = [*CASE_OVERRIDES[case_name], *overrides]
    case = load_case(path, [f"particles.spacing={dx}", *overrides])
    t0 = time.perf_counter()
    sim = Simulation(case, str(device))
    build_s = time.perf_counter() - t0
    m, so, s = sim.model, sim.solver, sim.state
    if not graph and hasattr(so, "use_graph"):
        so.use_graph = False
    grid = _replace_grid(sim, grid_dims) if grid_dims else None
    cs = case.solver
    rec = {
        "case": case_name, "spacing_m": dx, "overrides": list(overrides),
        "particles": {"fluid": m.n_fluid, "wall": m.n_wall, "dummy": m.n_dummy, "total": m.n},
        "pressure_solver": cs.pressure, "tolerance": cs.tolerance, "max_iterations": cs.max_iterations,
        "wall_iterations": so.wall_iterations, "graph": bool(getattr(so, "use_graph", False)),
        "hash_grid": list(grid) if grid else list(getattr(so, "grid_dims", (128, 128))), "build_s": build_s, "status": "completed",
    }
    try:
        t0 = time.perf_counter()
        _advance_steps(sim, warmup)
        _sync(sim.device)
        rec["warmup_s"] = time.perf_counter() - t0
        rec["graph"] = bool(getattr(so, "use_graph", False))  # False if the capture failed
        step0, t_sim0, it0 = s.step, s.t, len(sim.ppe_iterations)
        _sync(sim.device)
        t0 = time.perf_counter()
        _advance_steps(sim, steps)
        _sync(sim.device)
        wall = time.perf_counter() - t0
    except Unstable as err:
        rec["status"] = f"unstable: {err}"
        return rec
    n_steps, sim_s = s.step - step0, s.t - t_sim0
    its = sim.ppe_iterations[it0:]
    rec.update({
        "steps": n_steps, "dt_s": sim.dt, "wall_s": wall, "wall_s_per_step": wall / n_steps,
        "particle_steps_per_s": m.n * n_steps / wall, "fluid_particle_steps_per_s": m.n_fluid * n_steps / wall,
        "wall_s_per_sim_s": wall / sim_s, "sim_s": sim_s,
        "ppe_iterations_mean": float(np.mean(its)), "ppe_iterations_max": int(np.max(its)),
        "device_bytes_per_particle": sim.device_bytes() / m.n,
    })
    st = staged_steps(sim, stage_steps)
    rec["staged"] = {"steps": stage_steps, "wall_s_per_step": float(np.mean(st["step_s"])),
                     "stages_s_per_step": st["stages"], "calls_per_step": st["calls"],
                     "ppe_iterations": st["ppe_iterations"]}
    # bytes of one step (plain path) and of one CG iteration
    means = _neighbour_means(sim)
    slots = [so.nbr, so.system.weight]
    step_count = LaunchCounter(slots, means, m.n)
    with count_launches(step_count, grids=[so.grid]):
        staged_steps_plain(sim)
    it_step = sim.ppe_iterations[-1]
    t_iter = time_ppe_iterations(sim)
    iter_count = LaunchCounter(slots, means, m.n)
    with count_launches(iter_count):
        so.pressure._iterate()
    rec["floor"] = {
        "step_bytes": step_count.bytes, "step_bytes_per_particle": step_count.bytes / m.n,
        "step_launches": step_count.launches, "step_ppe_iterations": it_step,
        "ppe_iteration_bytes": iter_count.bytes, "ppe_iteration_bytes_per_fluid": iter_count.bytes / m.n_fluid,
        "ppe_iteration_flops_per_fluid": ppe_iteration_flops(means[m.n_fluid]),
        "ppe_iteration_s": t_iter,
        "mean_neighbours": {"fluid": means[m.n_fluid], "all": means["all"]},
        "step_bytes_by_kernel": step_count.by_kernel,
    }
    return rec


def staged_steps_plain(sim) -> None:
    """One step of the plain (uncaptured) path, for counting launches."""
    so, s = sim.solver, sim.state
    dt = sim._next_dt()
    if hasattr(sim, "stepper"):  # the solver's step(state_in, state_out, control), chunks in the stepper
        from .stages import _tank_states

        if hasattr(sim, "_feed_divergence_time"):  # the chunk's divergence time, as advance() writes it
            sim._feed_divergence_time(sim.chunk_speed(), dt, dt)
        sim.stepper.begin_chunk(dt, _tank_states(sim, dt, 1))
        so.step(s, s, sim.control)
        s.t += dt
        s.step += 1
        sim.ppe_iterations.extend(sim.stepper.chunk_log(1)[0])
    elif hasattr(so, "device_step"):
        from .stages import _tank_states

        so.begin_chunk(dt, _tank_states(sim, dt, 1))
        so.device_step(s)
        s.t += dt
        s.step += 1
        sim.ppe_iterations.extend(so.chunk_log(1)[0])
    else:
        if sim.motion.moving:
            sim._set_tank(s.t + dt)
        so.step(s, dt)
        sim.ppe_iterations.append(so.pressure_iterations)


def check_graph(case_name: str, size: int, device, steps: int, overrides=()) -> dict:
    """The captured step against the plain one: the same case, the same steps, both on device."""
    from warpsph.config import load_case
    from warpsph.simulation import Simulation

    path = os.path.join(ROOT, CASES[case_name])
    case = load_case(path, [f"particles.spacing={spacing_for(load_case(path), size)}", *CASE_OVERRIDES[case_name],
                            *overrides])
    out = {}
    for graph in (True, False):
        sim = Simulation(case, str(device))
        driver = getattr(sim, "stepper", sim.solver)  # where the graph lives (the solver, before the stepper)
        if hasattr(driver, "use_graph"):
            driver.use_graph = driver.use_graph and graph
        _advance_steps(sim, steps)
        out[graph] = (sim.state.numpy(), list(sim.ppe_iterations), bool(getattr(driver, "use_graph", False)))
        n_fluid = sim.model.n_fluid
    (a, ia, ga), (b, ib, _) = out[True], out[False]
    p_scale = float(np.abs(b["p"]).max())
    return {"case": case_name, "overrides": list(overrides), "fluid": n_fluid, "steps": len(ib), "graph": ga,
            "max_abs_dx_m": float(np.abs(a["x"] - b["x"]).max()),
            "max_abs_dp_over_max_p": float(np.abs(a["p"] - b["p"]).max() / max(p_scale, 1e-30)),
            "ppe_iterations_graph": int(sum(ia)), "ppe_iterations_plain": int(sum(ib))}


def _git_commit() -> str:
    """The commit of the code timed: ROOT/COMMIT in a snapshot (benchmarks/gpu_session.sh), else git's HEAD."""
    stamp = os.path.join(ROOT, "COMMIT")
    if os.path.exists(stamp):
        with open(stamp) as f:
            return f.read().strip()
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except Exception:  # noqa: BLE001 - no git where the benchmark runs
        return ""


STAGE_ORDER = ["tank motion", "grid build", "neighbour lists", "geometry", "shifting", "predictor", "PPE assemble",
               "multigrid set-up", "PPE solve", "PPE other", "wall/dummy pressure", "correction", "other"]


def add_floor_ratios(record: dict) -> None:
    """Floors [s] from the bytes counted and the measured copy bandwidth, and measured / floor.

    The step's floor is for the step that was counted, with its own PPE iterations; the timed steps
    may have had more or fewer, so the step ratio is taken per step at the timed mean: the bytes of
    the step less its CG iterations, plus the mean iterations times an iteration's bytes."""
    bw = record["copy_bandwidth_Bps"]
    for r in record["runs"]:
        f = r.get("floor")
        if not f:
            continue
        other = f["step_bytes"] - f["step_ppe_iterations"] * f["ppe_iteration_bytes"]
        f["step_floor_s"] = (max(other, 0.0) + r["ppe_iterations_mean"] * f["ppe_iteration_bytes"]) / bw
        f["step_ratio"] = r["wall_s_per_step"] / f["step_floor_s"]
        f["ppe_iteration_floor_s"] = f["ppe_iteration_bytes"] / bw
        f["ppe_iteration_ratio"] = f["ppe_iteration_s"] / f["ppe_iteration_floor_s"]


def print_table(record: dict, out=sys.stdout) -> None:
    p = lambda *a: print(*a, file=out)  # noqa: E731
    bw, fl = record["copy_bandwidth_Bps"], record["fp32_flops_per_s"]
    p(f"device {record['device']} ({record['device_name']}), Warp {record['warp_version']}, "
      f"copy bandwidth {bw / 1e9:.1f} GB/s, fp32 {fl / 1e9:.4g} GFLOP/s (multiply-add loop)")
    base = record.get("sph_baseline")
    if base:
        p(f"baseline {base['what']}: {base['particles']} particles, {base['wall_s_per_step'] * 1e3:.3f} ms/step, "
          f"{base['particle_steps_per_s']:.3g} particle-steps/s")
    p("")
    p(f"{'case':10s} {'fluid':>9s} {'total':>9s} {'graph':>5s} {'steps':>5s} {'ms/step':>9s} {'part-steps/s':>12s} "
      f"{'wall/sim s':>10s} {'PPE it':>11s} {'tol':>7s} {'B/part':>7s} {'x floor':>8s} {'it x floor':>10s}")
    for r in record["runs"]:
        if "steps" not in r:
            p(f"{r['case']:10s} {r['particles']['fluid']:9d} {r['particles']['total']:9d}  {r['status']}")
            continue
        f = r["floor"]
        p(f"{r['case']:10s} {r['particles']['fluid']:9d} {r['particles']['total']:9d} {str(r['graph'])[0]:>5s} "
          f"{r['steps']:5d} {r['wall_s_per_step'] * 1e3:9.3f} {r['particle_steps_per_s']:12.3g} "
          f"{r['wall_s_per_sim_s']:10.3g} {r['ppe_iterations_mean']:6.1f}/{r['ppe_iterations_max']:<4d} "
          f"{r['tolerance']:7.0e} {r['device_bytes_per_particle']:7.0f} {f['step_ratio']:8.1f} "
          f"{f['ppe_iteration_ratio']:10.1f}")
    p("")
    p("x floor: ms/step over (bytes the step's kernels move / copy bandwidth); it x floor: one CG iteration "
      "(captured on CUDA) over its bytes / bandwidth")
    p("")
    runs = [r for r in record["runs"] if "staged" in r]
    if not runs:
        return
    p("stages, ms per step with a synchronize around each (PPE iterations of those steps in the last row):")
    p(f"{'stage':20s} " + " ".join(f"{r['case'][:4]}{r['particles']['fluid']:>9d}" for r in runs))
    for name in STAGE_ORDER:
        p(f"{name:20s} " + " ".join(f"{r['staged']['stages_s_per_step'].get(name, 0.0) * 1e3:13.3f}" for r in runs))
    p(f"{'staged step':20s} " + " ".join(f"{r['staged']['wall_s_per_step'] * 1e3:13.3f}" for r in runs))
    p(f"{'PPE it / step':20s} " + " ".join(f"{np.mean(r['staged']['ppe_iterations']):13.1f}" for r in runs))
    p(f"{'CG iteration [us]':20s} " + " ".join(f"{r['floor']['ppe_iteration_s'] * 1e6:13.2f}" for r in runs))
    p(f"{'step floor [ms]':20s} " + " ".join(f"{r['floor']['step_floor_s'] * 1e3:13.3f}" for r in runs))
    p(f"{'iteration floor [us]':20s} " + " ".join(f"{r['floor']['ppe_iteration_floor_s'] * 1e6:13.2f}" for r in runs))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", choices=["cpu", "cuda"], default=None, help="default: cuda if there is one")
    ap.add_argument("--case", nargs="+", choices=sorted(CASES), default=["sloshing"])
    ap.add_argument("--sizes", nargs="+", type=int, default=None, help="fluid particle counts")
    ap.add_argument("--steps", type=int, default=20, help="timed steps of the normal loop")
    ap.add_argument("--warmup", type=int, default=10, help="steps before timing (compilation, capture)")
    ap.add_argument("--stage-steps", type=int, default=3, help="steps of the staged path")
    ap.add_argument("--no-graph", action="store_true", help="run the step uncaptured on CUDA")
    ap.add_argument("--grid-dims", default="", help="benchmark-only hash grid NX,NY (default: the solver's, sized to the tank)")
    ap.add_argument("--check-graph", action="store_true", help="compare captured and plain steps (smallest size)")
    ap.add_argument("--no-baseline", action="store_true", help="skip Warp's SPH example")
    ap.add_argument("--set", action="append", default=[], dest="overrides", help="case override KEY=VALUE")
    ap.add_argument("--label", default="")
    ap.add_argument("--out", default=None, help="JSON record to write")
    args = ap.parse_args(argv)
    if any(n < 100 for n in args.sizes or []) or min(args.steps, args.warmup, args.stage_steps) < 1:
        print("benchmarks.step: sizes must be >= 100 particles and steps, warmup, stage-steps >= 1", file=sys.stderr)
        return 2

    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    wp.config.quiet = True
    wp.init()
    if args.device == "cuda" and not wp.is_cuda_available():
        print("benchmarks.step: --device cuda: no CUDA device here", file=sys.stderr)
        return 2
    device = wp.get_device(args.device or ("cuda" if wp.is_cuda_available() else "cpu"))
    kind = "cuda" if device.is_cuda else "cpu"
    sizes = args.sizes or DEFAULT_SIZES[kind]

    from warpsph import __version__

    from .floor import measure_bandwidth, measure_flops
    from .sph_baseline import run_example_sph

    record = {
        "benchmark": "benchmarks.step", "label": args.label, "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "device": str(device), "device_name": device.name, "warp_version": wp.__version__,
        "warpsph_version": __version__, "git_commit": _git_commit(), "python": platform.python_version(),
        "warpsph_path": os.path.dirname(os.path.abspath(sys.modules["warpsph"].__file__)),
        "argv": sys.argv[1:] if argv is None else list(argv),
        "copy_bandwidth_Bps": measure_bandwidth(device), "fp32_flops_per_s": measure_flops(device),
    }
    if not args.no_baseline:
        record["sph_baseline"] = run_example_sph(device, particles=None if device.is_cuda else 2000,
                                                 frames=5 if device.is_cuda else 1)
    if args.check_graph:
        record["graph_check"] = check_graph(args.case[0], min(sizes), device, args.steps, args.overrides)
        record["graph_check_multigrid"] = check_graph(args.case[0], min(sizes), device, args.steps,
                                                      [*args.overrides, 'solver.preconditioner="multigrid"'])
    record["runs"] = []
    for case_name in args.case:
        for n in sizes:
            rec = measure(case_name, n, device, args.steps, args.warmup, args.stage_steps,
                          graph=not args.no_graph, grid_dims=args.grid_dims, overrides=args.overrides)
            record["runs"].append(rec)
            _write(record, args.out)  # after each run: a run cut short keeps what it measured
            print(f"  {case_name} {rec['particles']['fluid']} fluid: "
                  + (f"{rec['wall_s_per_step'] * 1e3:.3f} ms/step" if "steps" in rec else rec["status"]),
                  file=sys.stderr, flush=True)
    add_floor_ratios(record)
    print_table(record)
    for g in (record.get("graph_check"), record.get("graph_check_multigrid")):
        if g is None:
            continue
        print(f"graph check ({g['case']} {' '.join(g['overrides'])}, {g['fluid']} fluid, {g['steps']} steps, "
              f"graph {g['graph']}): "
              f"max |dx| {g['max_abs_dx_m']:.3g} m, max |dp| / max p {g['max_abs_dp_over_max_p']:.3g}, "
              f"PPE iterations {g['ppe_iterations_graph']} captured / {g['ppe_iterations_plain']} plain")
    if args.out:
        _write(record, args.out)
        print(f"wrote {args.out}")
    return 0


def _write(record: dict, path: str | None) -> None:
    if not path:
        return
    add_floor_ratios(record)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path + ".tmp", "w") as f:
        json.dump(record, f, indent=1)
    os.replace(path + ".tmp", path)


if __name__ == "__main__":
    raise SystemExit(main())
