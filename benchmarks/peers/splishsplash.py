"""SPlisHSPlasH (DFSPH, IISPH) on the Koshizuka & Oka dam break and the still tank, headless through
pysplishsplash, in the record format of our own runs.

    python -m benchmarks.peers.splishsplash [--method dfsph iisph] [--ratio 10 20 40] [--end 0.25] [--ours]
        [--threads 2] [--max-error 0.1] [--problem dam_break|still_tank] [--out FILE.json]

The problem is ours (cases/dam_break.toml): a column a = 0.146 m wide and 2a high at the left wall of a
tank 4a long, open above; particle spacing a / ratio (our dx; SPlisHSPlasH's particle radius is half
of it), 2D, water (1000 kg/m^3, nu = 1e-6 m^2/s), its CFL time step (factor 1, at most 5 ms),
pressure to ``max_error`` % of density error, walls of boundary particles (Akinci et al. 2012;
``--boundary volume-maps``: Bender et al. 2019). The front is
the largest x of the fluid plus dx/2, as our front probe reads it, sampled every 5 ms; its error
against Koshizuka & Oka is the accuracy chart's (warpsph_studies.charts.metrics.ko_front_error). Wall time
is the simulation's loop (``SimulatorBase.run``), set-up aside; the sampling's own cost (a Python
loop over the particles every 5 ms) is timed apart and taken off.

The still tank (``--problem still_tank``) is cases/still_tank.toml's (0.8 m x 0.4 m, 0.3 m of water,
dx = 12.5 mm, 2 s): the largest speed over the last second and the change of the fluid's mean height,
sampled every 50 ms. The swayed tank is not driven yet (SPlisHSPlasH moves a wall as an animated body
through a script: to do).

Install: ``pip install -e ".[peers]"``. Where the system's libGLX (Chromium's, say) meets the wheel's
own GL dispatch library, importing pysplishsplash segfaults; the driver then runs each peer in a
child process with the system's libGLdispatch preloaded. Never judges the figures.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time

A, G = 0.146, 9.81
METHODS = {"dfsph": 4, "iisph": 3}  # SPlisHSPlasH's simulationMethod
SYSTEM_GLDISPATCH = "/lib/x86_64-linux-gnu/libGLdispatch.so.0"


def _data_dir() -> str:
    """SPlisHSPlasH's data folder (models/UnitBox.obj), installed by the wheel under the prefix."""
    for root in (sys.prefix, sys.base_prefix):
        d = os.path.join(root, "bin", "data")
        if os.path.exists(os.path.join(d, "models", "UnitBox.obj")):
            return d
    raise FileNotFoundError("SPlisHSPlasH's data folder (bin/data/models/UnitBox.obj) is not installed")


BOUNDARIES = {"particles": 0, "volume-maps": 2}  # Akinci et al. 2012; Bender et al. 2019


STILL = {"length": 0.8, "height": 0.4, "depth": 0.3, "dx": 0.0125}  # cases/still_tank.toml


def scene(method: str, ratio: int, end: float, max_error: float, boundary: str = "particles",
          problem: str = "dam_break") -> dict:
    """The dam break (spacing a / ratio) or the still tank (cases/still_tank.toml's: 0.8 m x 0.4 m,
    0.3 m of water, dx = 12.5 mm) as a SPlisHSPlasH scene (JSON)."""
    dx = A / ratio if problem == "dam_break" else STILL["dx"]
    solver = {"minIterations": 2, "maxIterations": 100, "maxError": max_error}
    conf = {"pause": False, "sim2D": True, "particleRadius": dx / 2, "simulationMethod": METHODS[method],
            "gravitation": [0, -G, 0], "cflMethod": 1, "cflFactor": 1, "cflMaxTimeStepSize": 0.005,
            "boundaryHandlingMethod": BOUNDARIES[boundary], "stopAt": end, "enableVTKExport": False, "enablePartioExport": False}
    if method == "dfsph":
        conf["DFSPH"] = {**solver, "maxIterationsV": 100, "maxErrorV": max_error, "enableDivergenceSolver": True}
    else:
        conf["IISPH"] = solver
    res = int(min(200, max(30, 1.5 * ratio)))
    if problem == "dam_break":  # tank 4a x 4a (open: the box's lid is far above the column), column a x 2a
        L, H, W, D = 4 * A, 4 * A, A, 2 * A
    else:
        L, H, W, D = STILL["length"], STILL["height"], STILL["length"], STILL["depth"]
    return {
        "Configuration": conf,
        "Materials": [{"id": "Fluid", "density0": 1000, "viscosityMethod": 1, "Standard viscosity": {"viscosity": 1e-6}}],
        "RigidBodies": [{"geometryFile": os.path.join(_data_dir(), "models", "UnitBox.obj"),
                         "translation": [L / 2, H / 2, 0], "scale": [L, H, 1], "isDynamic": False,
                         "isWall": True, "mapInvert": True, "mapThickness": 0.0, "mapResolution": [res, res, 20]}],
        "FluidBlocks": [{"denseMode": 0, "start": [0.0, 0.0, -1], "end": [W, D, 1],
                         "translation": [0, 0, 0], "scale": [1, 1, 1]}],
    }


def _simulate(scene_dict: dict, every: float, sample) -> dict:
    """Run a scene to its end (``SimulatorBase.run``), calling sample(fluid_model, t, rec) every
    ``every`` seconds of simulated time. Returns rec: steps, particles, wall_s (the loop, the
    sampling's own time taken off), sample_s, and what sample added."""
    import pysplishsplash as sph

    work = tempfile.mkdtemp(prefix="splishsplash_")
    path = os.path.join(work, "scene.json")
    with open(path, "w") as f:
        json.dump(scene_dict, f)
    base = sph.Exec.SimulatorBase()
    base.init(sceneFile=path, useGui=False, outputDir=os.path.join(work, "out"))
    rec = {"steps": 0, "particles": 0, "sample_s": 0.0}
    nxt = [0.0]

    def on_step():
        rec["steps"] += 1
        t = sph.TimeManager.getCurrent().getTime()
        if t + 1e-9 >= nxt[0]:
            t0 = time.perf_counter()
            fm = sph.Simulation.getCurrent().getFluidModel(0)
            rec["particles"] = fm.numActiveParticles()
            sample(fm, float(t), rec)
            nxt[0] += every
            rec["sample_s"] += time.perf_counter() - t0

    base.setTimeStepCB(on_step)
    t0 = time.perf_counter()
    base.run()  # the simulation is gone afterwards: everything is read in on_step
    rec["wall_s"] = time.perf_counter() - t0 - rec["sample_s"]
    return rec


def _child(method: str, ratio: int, end: float, max_error: float, boundary: str) -> dict:
    """The dam break, in this process (pysplishsplash imported here): the front every 5 ms."""
    import numpy as np

    from warpsph_studies.charts.metrics import ko_front_error

    dx = A / ratio

    def front(fm, t, rec):
        x = max(fm.getPosition(i)[0] for i in range(fm.numActiveParticles()))
        rec.setdefault("t", []).append(t)
        rec.setdefault("front", []).append(float(x + dx / 2))

    rec = _simulate(scene(method, ratio, end, max_error, boundary), 0.005, front)
    wall = rec["wall_s"]
    err = ko_front_error(np.array(rec["t"]), np.array(rec["front"]))
    return {
        "peer": "SPlisHSPlasH", "version": _version(), "method": method.upper(), "case": "dam_break",
        "spacing_m": dx, "ratio": ratio, "max_error_percent": max_error, "end_s": end, "boundary": boundary,
        "particles": {"fluid": rec["particles"]}, "steps": rec["steps"], "wall_s": wall,
        "wall_s_per_sim_s": wall / end, "sampling_s": rec["sample_s"],
        "t": rec["t"], "front": rec["front"], "ko_front_error": err,
    }


def _child_still(method: str, end: float, max_error: float, boundary: str) -> dict:
    """The still tank, in this process: how still it stays (max speed, the fluid's mean height)."""
    import numpy as np

    def stillness(fm, t, rec):
        n = fm.numActiveParticles()
        v = np.array([fm.getVelocity(i)[:2] for i in range(n)])
        y = np.array([fm.getPosition(i)[1] for i in range(n)])
        rec.setdefault("t", []).append(t)
        rec.setdefault("max_speed", []).append(float(np.linalg.norm(v, axis=1).max()))
        rec.setdefault("mean_y", []).append(float(y.mean()))

    rec = _simulate(scene(method, 0, end, max_error, boundary, problem="still_tank"), 0.05, stillness)
    return _still_record("SPlisHSPlasH", _version(), method.upper(), rec, rec["wall_s"], end, STILL["dx"])


def _still_record(peer, version, method, rec, wall, end, dx) -> dict:
    t = rec["t"]
    last = [s for tt, s in zip(t, rec["max_speed"]) if tt >= end - 1.0]
    return {
        "peer": peer, "version": version, "method": method, "case": "still_tank", "spacing_m": dx, "end_s": end,
        "particles": {"fluid": rec["particles"]}, "steps": rec["steps"], "wall_s": wall, "wall_s_per_sim_s": wall / end,
        "t": t, "max_speed": rec["max_speed"], "mean_y": rec["mean_y"],
        "max_speed_last_second": max(last) if last else float("nan"),
        "mean_level_change": (rec["mean_y"][-1] - rec["mean_y"][0]) / rec["mean_y"][0] if rec["mean_y"] else float("nan"),
    }


def run_ours_still(end: float, device: str = "cpu") -> dict:
    """cases/still_tank.toml to ``end`` through the Python API, sampled as the peer is."""
    import numpy as np

    from warpsph import __version__
    from warpsph.config import load_case
    from warpsph.simulation import Simulation

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    case = load_case(os.path.join(root, "cases", "still_tank.toml"), ["output.snapshots=false", f"time.end={end!r}"])
    sim = Simulation(case, device)
    nf = sim.model.n_fluid
    rec = {"t": [], "max_speed": [], "mean_y": [], "particles": nf}
    wall = 0.0
    for t in np.arange(0.0, end + 1e-9, 0.05):
        t0 = time.perf_counter()
        sim.advance(float(t))
        wall += time.perf_counter() - t0
        d = sim.particles()
        rec["t"].append(sim.state.t)
        rec["max_speed"].append(float(np.linalg.norm(d["v"][:nf], axis=1).max()))
        rec["mean_y"].append(float(d["x"][:nf, 1].mean()))
    rec["steps"] = sim.state.step
    out = _still_record("warpsph", __version__, "ISPH (cases/still_tank.toml)", rec, wall, end, case.particles.spacing)
    out.update({"status": "completed", "device": device})
    return out


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("pySPlisHSPlasH")
    except Exception:  # noqa: BLE001
        return ""


def run(method: str, ratio: int, end: float, max_error: float, threads: int, boundary: str = "particles",
        problem: str = "dam_break") -> dict:
    """One run in a child process (the GL dispatch preloaded where the system has one); its record."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    if os.path.exists(SYSTEM_GLDISPATCH) and SYSTEM_GLDISPATCH not in env.get("LD_PRELOAD", ""):
        env["LD_PRELOAD"] = (SYSTEM_GLDISPATCH + " " + env.get("LD_PRELOAD", "")).strip()
    cmd = [sys.executable, "-m", "benchmarks.peers.splishsplash", "--child", method, str(ratio), repr(end),
           repr(max_error), boundary, problem]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=root)
    if p.returncode != 0:
        return {"peer": "SPlisHSPlasH", "method": method.upper(), "status": f"failed (exit {p.returncode})",
                "stderr_tail": p.stderr[-2000:]}
    rec = json.loads(p.stdout.strip().splitlines()[-1])
    rec.update({"status": "completed", "threads": threads, "process_s": time.perf_counter() - t0})
    return rec


def run_ours(ratio: int, end: float, device: str = "cpu") -> dict:
    """cases/dam_break.toml at spacing a / ratio to ``end``, an ordinary ``warpsph run`` in a child
    process, in the same record format (its wall time is summary.json's loop time)."""
    import numpy as np

    from warpsph_studies.charts.metrics import ko_front_error

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    out = tempfile.mkdtemp(prefix="warpsph_dam_break_")
    cmd = [sys.executable, "-m", "warpsph", "run", os.path.join(root, "cases", "dam_break.toml"), "--device", device,
           "--quiet", "--out", out, "--set", "output.snapshots=false", "--set", f"particles.spacing={A / ratio!r}",
           "--set", f"time.end={end!r}"]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=root)
    if p.returncode != 0:
        return {"peer": "warpsph", "status": f"failed (exit {p.returncode})", "stderr_tail": p.stderr[-2000:]}
    with open(os.path.join(out, "summary.json")) as f:
        summary = json.load(f)
    data = np.genfromtxt(os.path.join(out, "probes.csv"), delimiter=",", names=True)
    from warpsph import __version__

    return {
        "peer": "warpsph", "version": __version__, "method": "ISPH (cases/dam_break.toml)", "case": "dam_break",
        "spacing_m": A / ratio, "ratio": ratio, "end_s": end, "device": device, "status": summary["status"],
        "particles": summary.get("particles", {}), "steps": summary.get("steps"),
        "wall_s": summary.get("wall_time_s"), "wall_s_per_sim_s": summary.get("wall_time_s", math.nan) / end,
        "ppe_iterations_mean": summary.get("ppe_iterations_mean"), "process_s": time.perf_counter() - t0,
        "t": data["t"].tolist(), "front": data["front"].tolist(),
        "ko_front_error": ko_front_error(data["t"], data["front"]),
    }


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        method, ratio, end, max_error, boundary, problem = argv[1], int(argv[2]), float(argv[3]), float(argv[4]), \
            argv[5], argv[6]
        child = _child(method, ratio, end, max_error, boundary) if problem == "dam_break" else \
            _child_still(method, end, max_error, boundary)
        print(json.dumps(child))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--method", nargs="+", default=["dfsph", "iisph"], choices=sorted(METHODS))
    ap.add_argument("--ratio", type=int, nargs="+", default=[40], help="a / dx, one or more (cases/dam_break.toml: 40)")
    ap.add_argument("--end", type=float, default=0.25, help="simulated time [s] (the accuracy chart's 0.25: T = 2.9)")
    ap.add_argument("--max-error", type=float, default=0.1, help="density error of the pressure solve [%%]")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--boundary", default="particles", choices=sorted(BOUNDARIES),
                    help="walls: boundary particles (Akinci et al. 2012) or volume maps (Bender et al. 2019)")
    ap.add_argument("--problem", default="dam_break", choices=["dam_break", "still_tank"],
                    help="the dam break (--ratio, --end) or the still tank (cases/still_tank.toml, --end 2)")
    ap.add_argument("--ours", action="store_true", help="run cases/dam_break.toml beside them (same spacing, end)")
    ap.add_argument("--out", default=None, help="JSON record (default: print only)")
    a = ap.parse_args(argv)
    runs = []
    if a.problem == "still_tank":
        end = a.end if a.end != 0.25 else 2.0
        runs += [run(m, 0, end, a.max_error, a.threads, a.boundary, problem="still_tank") for m in a.method]
        if a.ours:
            runs.append(run_ours_still(end))
        a.ratio = []
    for ratio in a.ratio:
        runs += [run(m, ratio, a.end, a.max_error, a.threads, a.boundary) for m in a.method]
        if a.ours:
            runs.append(run_ours(ratio, a.end))
    record = {"benchmark": "benchmarks.peers.splishsplash", "date": time.strftime("%Y-%m-%d %H:%M:%S"),
              "host": platform.node(), "cpu": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "runs": runs}
    for r in runs:
        if r.get("status") != "completed":
            print(f"{r['method']}: {r['status']}\n{r.get('stderr_tail', '')}", file=sys.stderr)
            continue
        if r["case"] == "still_tank":
            print(f"{r['peer']} {r['version']} {r['method']} still tank: {r['particles']['fluid']} fluid, {r['steps']} steps, "
                  f"{r['wall_s']:.2f} s wall for {r['end_s']:g} s; max speed over the last second "
                  f"{r['max_speed_last_second']:.3g} m/s, mean level {100 * r['mean_level_change']:+.3f} %")
            continue
        e = r["ko_front_error"]["mean_abs"]
        print(f"{r['peer']} {r['version']} {r['method']} a/{r['ratio']}: {r['particles']['fluid']} fluid, {r['steps']} steps, "
              f"{r['wall_s']:.2f} s wall for {r['end_s']:g} s "
              + (f"({r['threads']} threads); " if "threads" in r else "(Warp's CPU backend: a kernel on one core); ")
              + (f"front error against K&O {100 * e:.1f} %" if math.isfinite(e) else "front error: run too short"))
    if a.out:
        with open(a.out, "w") as f:
            json.dump(record, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
