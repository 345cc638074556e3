"""SPlisHSPlasH (DFSPH, IISPH) on the Koshizuka & Oka dam break, the still tank and the swayed tank,
headless through pysplishsplash, in the record format of our own runs.

    python -m benchmarks.peers.splishsplash [--method dfsph iisph] [--ratio 10 20 40] [--end 0.25] [--ours]
        [--threads 2 [1 ...]] [--max-error 0.1] [--problem dam_break|still_tank|sway] [--spacing 0.02]
        [--period 2.0] [--out FILE.json]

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
sampled every 50 ms.

The swayed tank (``--problem sway``) is cases/sloshing.toml's (1.2 m x 0.6 m, closed, 0.36 m of water,
x = A sin(2 pi t / T), A = 15 mm, one period of our smooth start), swayed far from resonance where
linear theory holds: T = 2 s (``--period``; T_1 = 1.445 s, s = 0.72 w_1), dx = 20 mm (``--spacing``:
60 x 18 = 1,080 fluid particles), 3 periods (``--end``). SPlisHSPlasH moves a wall as an animated
body: the scene's box has ``"isAnimated": true`` (its boundary particles then follow the body and
the neighbour search treats them as moving), and the driver's time-step callback
(``SimulatorBase.setTimeStepCB``) sets the body's position and velocity at the new time
(``Simulation.getCurrent().getBoundaryModel(0).getRigidBodyObject()``: a ``StaticRigidBody``,
``setPosition``, ``setVelocity``; ``setVelocity`` is ignored unless the body is animated) and moves
its boundary particles at once (``SimulatorBase.updateBoundaryParticles(False)``; the simulator
itself would do it only after the next step's fluid update). The box and the fluid block are half a
spacing larger on each side than the tank (SPlisHSPlasH seeds a block a full spacing in from its
corner and its fluid keeps a spacing off the wall's particles: with it, our lattice and our tank;
measured with the wall's particles only: ``--boundary volume-maps`` runs, its gap unchecked).
SPlisHSPlasH's lattice start splashes (the column leaps by 3 cm in the first 0.1 s), so its tank is
held still for 1 s first; its time, steps and wall time start with the motion (the settling's
beside them). Every 20 ms, in the tank frame (the box's position read back from SPlisHSPlasH): the
elevation at each wall, the highest fluid particle within one spacing of it plus dx/2, less the
depth; and (DFSPH) the pressure two spacings in from the right wall at the probe's height (0.30 m), a
Shepard average of rho0 (p/rho^2 of the density solve / h^2 + that of the divergence solve / h), its
warm-start fields (on the wall itself DFSPH's particles read +52 % of hydrostatics, two spacings in
+2 %). Ours (``--ours``: cases/sloshing.toml with motion.period, motion.ramp, particles.spacing,
time.end set, through the Python API) is sampled with the same estimators, and with its own wave
gauges (eta_right, eta_left) and p_wall probe beside them. Each series is fitted over the last two
periods with c + d t + a sin(s t) + b cos(s t) + the free mode 1 that the start leaves (as our sway
check, benchmarks/linear_sloshing.py), against linear potential flow (warpsph_studies.linear_sloshing:
17.23 mm at the walls, 153.8 Pa at the read point, 160.2 Pa on the wall); linear theory's own record
from rest, fitted alike, gives the free mode an undamped start leaves (23.0 mm).

Measured on this 2-core CPU (``--problem sway --method dfsph --threads 1 2 2 --ours``, record
benchmarks/results/peers_sway_cpu.json; ours on Warp's CPU backend, a kernel on one core):
DFSPH 6.7 s of loop for the 6 s (1,201 steps of 5 ms, 1 thread; 3.8 s on 2), ours 59.6 s (6,000
steps of 1 ms): 9 times DFSPH on one core, 16 times on two. Wall elevation's forced part against
17.23 mm: DFSPH (1 thread, reproducible) 15.0 mm right (-13 %), 17.2 mm left (-0.1 %), lagging the
forcing by 27-30 degrees; on 2 threads the runs differ (OpenMP's order of sums) and 16 of them
spread over 14-20 mm right, 13-19 mm left. Ours 18.0 mm right (+4 %; its gauge 17.3 mm, +0.5 %),
23.8 mm left (+38 %). Pressure's: DFSPH 151 Pa (-2 %; 131-175 Pa on 2 threads), ours 181 Pa
(+18 %; its p_wall probe 180 Pa against 160.2, +12 %). The start's free mode 1: linear theory
23.0 mm, undamped; ours 23-25 mm, and over the first 1.5 periods ours follows linear theory's record
within 7 mm (at t = 2.75 s: 34.4 mm theory, 41 mm ours, 12-35 mm DFSPH); DFSPH damps it to 5-8 mm.
From t = 3.3 s on our surface by the walls breaks up (spikes of 6-7 cm: the fit's residual is 17 mm,
DFSPH's 3-6 mm), and that, not the forced part, is what our last two periods carry.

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
import re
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
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SWAY_PERIOD, SWAY_SPACING = 2.0, 0.02  # [s] far from resonance (T_1 = 1.445 s: s = 0.72 w_1), [m]


def sway_tank() -> dict:
    """cases/sloshing.toml's tank, water, probe and sway amplitude (read from the file): length, height,
    depth, amplitude [m], probe_z [m] (its p_wall probe, on the right wall)."""
    from warpsph.config import tomllib

    with open(os.path.join(ROOT, "cases", "sloshing.toml"), "rb") as f:
        c = tomllib.load(f)
    probe = next(p for p in c["probes"] if p["name"] == "p_wall")
    return {"length": c["tank"]["length"], "height": c["tank"]["height"], "depth": c["fluid"][0]["max"][1],
            "amplitude": c["motion"]["amplitude"], "probe_z": probe["position"][1]}


def sway_motion(t: float, amplitude: float, period: float, ramp: float) -> tuple[float, float, float]:
    """(x [m], v [m/s], a [m/s^2]) of the tank: x = r(t) A sin(2 pi t / T), r the quintic smooth start
    over ``ramp``: our own motion (warpsph.motion.TankMotion)."""
    from types import SimpleNamespace

    from warpsph.motion import TankMotion

    return TankMotion(SimpleNamespace(kind="sine", frame="inertial", amplitude=amplitude, period=period,
                                      phase=0.0, ramp=ramp)).state(t)


def scene(method: str, ratio: int, end: float, max_error: float, boundary: str = "particles",
          problem: str = "dam_break", spacing: float | None = None) -> dict:
    """The dam break (spacing a / ratio), the still tank (cases/still_tank.toml's: 0.8 m x 0.4 m,
    0.3 m of water, dx = 12.5 mm) or the swayed tank (cases/sloshing.toml's, closed, its box animated:
    ``"isAnimated": true``, moved by the driver every step) as a SPlisHSPlasH scene (JSON)."""
    dx = A / ratio if problem == "dam_break" else STILL["dx"] if problem == "still_tank" else spacing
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
    elif problem == "still_tank":
        L, H, W, D = STILL["length"], STILL["height"], STILL["length"], STILL["depth"]
    else:  # the closed tank of cases/sloshing.toml (the box has its lid), full of water to the depth
        tank = sway_tank()
        L, H, W, D = tank["length"], tank["height"], tank["length"], tank["depth"]
        res = int(min(200, max(30, 3 * L / dx)))
    rigid = {"geometryFile": os.path.join(_data_dir(), "models", "UnitBox.obj"),
             "translation": [L / 2, H / 2, 0], "scale": [L, H, 1], "isDynamic": False,
             "isWall": True, "mapInvert": True, "mapThickness": 0.0, "mapResolution": [res, res, 20]}
    block = {"denseMode": 0, "start": [0.0, 0.0, -1], "end": [W, D, 1], "translation": [0, 0, 0], "scale": [1, 1, 1]}
    if problem == "sway":
        # SPlisHSPlasH seeds a block a full spacing in from its corner and keeps the fluid a spacing off
        # the wall's particles, we half a spacing: the box and the block half a spacing larger on each
        # side give our lattice (dx/2 .. L - dx/2, 60 x 18 at 20 mm) and the fluid's edge on the walls
        rigid["scale"] = [L + dx, H + dx, 1]
        block.update({"start": [-dx / 2, -dx / 2, -1], "end": [L + dx / 2, D + dx / 2, 1]})
        rigid["isAnimated"] = True  # its boundary particles follow the body's position and velocity
    return {
        "Configuration": conf,
        "Materials": [{"id": "Fluid", "density0": 1000, "viscosityMethod": 1, "Standard viscosity": {"viscosity": 1e-6}}],
        "RigidBodies": [rigid],
        "FluidBlocks": [block],
    }


def _simulate(scene_dict: dict, every: float, sample, each_step=None) -> dict:
    """Run a scene to its end (``SimulatorBase.run``), calling sample(fluid_model, t, rec) every
    ``every`` seconds of simulated time. Returns rec: steps, particles, wall_s (the loop, the
    sampling's own time taken off), sample_s, and what sample added. each_step(base, t, rec): called
    after every step before the sampling (it stays in the wall time: the animated wall's driver);
    rec["loop_start"] is the loop's start on time.perf_counter's clock."""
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
        if each_step is not None:
            each_step(base, float(t), rec)
        if t + 1e-9 >= nxt[0]:
            t0 = time.perf_counter()
            fm = sph.Simulation.getCurrent().getFluidModel(0)
            rec["particles"] = fm.numActiveParticles()
            sample(fm, float(t), rec)
            nxt[0] += every
            rec["sample_s"] += time.perf_counter() - t0

    base.setTimeStepCB(on_step)
    t0 = rec["loop_start"] = time.perf_counter()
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


# ----------------------------------------------------------------- the swayed tank
SWAY_EVERY = 0.02  # [s] sampling interval
SWAY_SETTLE = 1.0  # [s] SPlisHSPlasH's tank held still before the motion (its lattice start settles)


def wall_tops(x, y, length: float, dx: float, depth: float) -> tuple[float, float]:
    """(right, left) free-surface elevation at the walls [m]: the highest fluid particle within one
    spacing of each wall, plus dx/2 (the top row sits half a spacing below the surface), minus the
    rest depth; x in the tank frame. NaN where no particle is there."""
    out = []
    for near in (x >= length - dx, x <= dx):
        out.append(float(y[near].max() + dx / 2 - depth) if near.any() else float("nan"))
    return out[0], out[1]


def near_pressure(x, y, p, px: float, pz: float, dx: float) -> float:
    """The fluid particles' pressure near the point (px, pz) [Pa], a Shepard average with the weight
    (1 - (r/R)^2)^3 over R = 2 dx (the same estimator for both solvers); NaN with no particle there.
    Read two spacings in from the wall: DFSPH's particles by an Akinci wall carry more (in the settled
    tank at 20 mm, 0.06 m under the surface: +52 % on the wall, +15 % one spacing in, +2 % two in,
    against hydrostatics)."""
    import numpy as np

    r2 = ((x - px) ** 2 + (y - pz) ** 2) / (2 * dx) ** 2
    w = np.clip(1.0 - r2, 0.0, None) ** 3
    return float((w * p).sum() / w.sum()) if w.sum() > 0 else float("nan")


def pressure_amplitude(x: float, z: float, s: float, amplitude: float, length: float, depth: float,
                       terms: int = 2000) -> float:
    """Steady dynamic pressure [Pa] at (x, z) (tank frame, x from the left wall) under x = A sin(s t),
    the coefficient of sin(s t): rho A s^2 [x - L/2 - sum_{n odd} 4/(L k_n^2) s^2/(w_n^2 - s^2)
    cos(k_n x) cosh(k_n z)/cosh(k_n h)] (linear potential flow; on the walls it is
    warpsph_studies.linear_sloshing.wall_pressure_amplitude, -it on the left, +it on the right)."""
    from warpsph_studies.linear_sloshing import G, RHO, _odd_modes

    total = x - length / 2.0
    for k, w2 in _odd_modes(length, depth, G, terms):
        ratio = math.exp(k * (z - depth)) * (1.0 + math.exp(-2.0 * k * z)) / (1.0 + math.exp(-2.0 * k * depth))
        total -= 4.0 / (length * k * k) * s * s / (w2 - s * s) * math.cos(k * x) * ratio
    return RHO * amplitude * s * s * total


def sway_theory(period: float, tank: dict, dx: float) -> dict:
    """Linear potential flow (warpsph_studies.linear_sloshing) for x = A sin(s t) in this tank: the
    steady wall elevation (right wall: +coefficient sin(s t), left wall: -), the dynamic pressure at
    the probe (the right wall at the probe's height, +) and two spacings in from it (where the
    particles' pressure is read: ``near_pressure``), and the mode-1 period."""
    from warpsph_studies.linear_sloshing import natural_frequency, wall_elevation_amplitude, wall_pressure_amplitude

    L, h, a, z = tank["length"], tank["depth"], tank["amplitude"], tank["probe_z"]
    s = 2 * math.pi / period
    return {"s_rad_per_s": s, "mode1_period_s": 2 * math.pi / natural_frequency(1, L, h),
            "wall_elevation_m": wall_elevation_amplitude(s, a, L, h, terms=20000),
            "p_wall_pa": wall_pressure_amplitude(z, s, a, L, h), "p_probe_x_m": L - 2 * dx,
            "p_probe_pa": pressure_amplitude(L - 2 * dx, z, s, a, L, h),
            "p_rigid_wall_pa": 1000.0 * a * s * s * L / 2}


def linear_wall_elevation(t, period: float, tank: dict, terms: int = 200):
    """The right wall's elevation [m] of linear potential flow from rest under our motion (the smooth
    start included), at the times t: each odd mode an undamped oscillator
    eta_n'' + w_n^2 eta_n = -(4/L) tanh(k_n h)/k_n x''(t) (its steady part is wall_elevation_amplitude's
    term), by Duhamel's integral over 1 ms steps. The left wall's is its negative. The free mode 1 that
    the start leaves is what the fits' ``free_mode_amplitude`` reads in the solvers."""
    import numpy as np

    from warpsph_studies.linear_sloshing import G, _odd_modes

    t = np.asarray(t, dtype=float)
    dt = 1e-3
    tau = np.arange(0.0, t.max() + dt, dt)
    acc = np.array([sway_motion(x, tank["amplitude"], period, period)[2] for x in tau])
    eta = np.zeros_like(tau)
    for k, w2 in _odd_modes(tank["length"], tank["depth"], G, terms):
        w, c = math.sqrt(w2), -(4.0 / tank["length"]) * math.tanh(k * tank["depth"]) / k
        sin_int, cos_int = np.cumsum(np.sin(w * tau) * acc) * dt, np.cumsum(np.cos(w * tau) * acc) * dt
        eta += c / w * (np.sin(w * tau) * cos_int - np.cos(w * tau) * sin_int)
    return np.interp(t, tau, eta)


def sway_fit(t, y, period: float, window: tuple[float, float], tank: dict) -> dict:
    """The steady response over ``window`` [s]: as our sway check (warpsph_studies.linear_sloshing.sway),
    the least-squares fit c + d t + a sin(s t) + b cos(s t) + the free mode 1 (the start leaves it),
    and the plain c + a sin + b cos beside it. The free mode's frequency is fitted within 10 % of w_1
    (the sway check: 20 %, at s = 0.45 w_1; here s = 0.72 w_1, and at 0.8 w_1 over two periods the
    free mode takes the forced part's place: measured, a DFSPH left wall fitted at 6 mm, 17 mm plain)."""
    import numpy as np

    from warpsph_studies.linear_sloshing import fit_frequency, fit_sinusoids, natural_frequency

    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    sel = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9) & np.isfinite(y)
    if window[1] - window[0] < period - 1e-9 or sel.sum() < 20:
        return {"amplitude": float("nan")}
    tw, yw = t[sel], y[sel]
    s, w1 = 2 * math.pi / period, natural_frequency(1, tank["length"], tank["depth"])
    w_free = fit_frequency(tw, yw, w1, fixed=[s], trend=True, span=0.1)
    c, res = fit_sinusoids(tw, yw, [s, w_free], trend=True)
    c0, _ = fit_sinusoids(tw, yw, [s])
    return {"window_s": [float(tw[0]), float(tw[-1])], "amplitude": float(math.hypot(c[2], c[3])),
            "sin_coefficient": float(c[2]), "cos_coefficient": float(c[3]),
            "free_mode_amplitude": float(math.hypot(c[4], c[5])), "free_mode_period_s": 2 * math.pi / w_free,
            "drift_per_s": float(c[1]), "fit_rms": res, "amplitude_plain": float(math.hypot(c0[1], c0[2])),
            "mean": float(np.mean(yw)), "half_range": float(0.5 * (yw.max() - yw.min()))}


def _sway_record(peer, version, method, rec, wall, end, dx, period, tank) -> dict:
    """The record of a sway run: the series (rounded), the fits over the last two
    forcing periods (after the ramp) against linear theory."""
    theory = sway_theory(period, tank, dx)
    window = (max(period, end - 2 * period), end)  # the ramp is one period
    fits, rel = {}, {}
    eta, p, pw = theory["wall_elevation_m"], theory["p_probe_pa"], theory["p_wall_pa"]
    for name, sign, ref in (("eta_right", 1, eta), ("eta_left", -1, eta), ("p_probe", 1, p),
                            ("eta_right_gauge", 1, eta), ("eta_left_gauge", -1, eta), ("p_wall_probe", 1, pw)):
        if name not in rec:
            continue
        f = sway_fit(rec["t"], rec[name], period, window, tank)
        f["theory_sin_coefficient"] = sign * ref
        fits[name] = f
        rel[name] = f["amplitude"] / ref - 1.0
    digits = {"p": 1, "e": 5, "t": 7}  # pressures to 0.1 Pa, elevations to 0.01 mm, the tank's x to 0.1 um
    series = {k: [round(v, digits[k[0]]) if math.isfinite(v) else None for v in rec[k]]
              for k in SWAY_SERIES if k in rec}
    if rec["t"]:  # linear theory's own record from rest, fitted alike: its free mode is undamped
        theory["fit_wall_elevation"] = sway_fit(rec["t"], linear_wall_elevation(rec["t"], period, tank), period,
                                                window, tank)
    return {
        "peer": peer, "version": version, "method": method, "case": "sway", "spacing_m": dx, "end_s": end,
        "tank": tank, "period_s": period, "ramp_s": period, "sampling_s_interval": SWAY_EVERY,
        "particles": {"fluid": rec["particles"]}, "steps": rec["steps"], "wall_s": wall, "wall_s_per_sim_s": wall / end,
        "theory": theory, "fit": fits, "amplitude_vs_theory": rel,
        "t": [round(v, 4) for v in rec["t"]], **series,
    }


SWAY_SERIES = ("tank_x", "eta_right", "eta_left", "p_probe", "eta_right_gauge", "eta_left_gauge", "p_wall_probe")


def _child_sway(method: str, end: float, max_error: float, boundary: str, spacing: float, period: float,
                settle: float = SWAY_SETTLE) -> dict:
    """The swayed tank, in this process. The box is an animated body whose position and velocity the
    driver sets after every step (our motion, one period of smooth start), its boundary particles
    moved at once (``SimulatorBase.updateBoundaryParticles``). The tank is held still for ``settle``
    seconds first (the lattice start splashes: the whole column leaps by 3 cm); the record's time,
    steps and wall time start with the motion (the settling's own beside them). Every 20 ms: the box's
    displacement, the wall elevations and (DFSPH) the pressure near the probe, in the tank frame."""
    import numpy as np

    import pysplishsplash as sph

    tank = sway_tank()
    L, H, D, dx = tank["length"], tank["height"], tank["depth"], spacing
    last = {"t": 0.0, "h": 0.0}  # the last step's end and size

    def each_step(base, t, rec):  # the box at x(t), v(t): the next step sees the wall where the tank is now
        last["h"], last["t"] = t - last["t"], t
        if t < settle:
            return
        if "settle_clock" not in rec:  # the motion starts
            rec.update(settle_clock=time.perf_counter(), settle_sample_s=rec["sample_s"], settle_steps=rec["steps"] - 1)
        x, v, _ = sway_motion(t - settle, tank["amplitude"], period, period)
        body = sph.Simulation.getCurrent().getBoundaryModel(0).getRigidBodyObject()
        body.setPosition([L / 2 + x, H / 2, 0.0])
        body.setVelocity([v, 0.0, 0.0])
        if sph.Simulation.getCurrent().getBoundaryHandlingMethod() == BOUNDARIES["particles"]:
            base.updateBoundaryParticles(False)

    def sample(fm, t, rec):
        if t < settle - 1e-9:
            return
        n = fm.numActiveParticles()
        pos = np.array(fm.getFieldBuffer("position"))[:n]
        body = sph.Simulation.getCurrent().getBoundaryModel(0).getRigidBodyObject()
        x_tank = float(body.getPosition()[0]) - L / 2  # where SPlisHSPlasH has the box
        xr, y = pos[:, 0] - x_tank, pos[:, 1]
        right, left = wall_tops(xr, y, L, dx, D)
        for k, v in (("t", t - settle), ("tank_x", x_tank), ("eta_right", right), ("eta_left", left)):
            rec.setdefault(k, []).append(v)
        if method == "dfsph":  # p = rho0 (p/rho^2 of the density solve / h^2 + that of the divergence solve / h):
            # the warm start keeps them times h^2 (the next step's size: the density solve runs after
            # the step size's update) and times h (this step's)
            h_next = sph.TimeManager.getCurrent().getTimeStepSize()
            p = 1000.0 * (np.array(fm.getFieldBuffer("p / rho^2"))[:n] / h_next**2
                          + np.array(fm.getFieldBuffer("p_v / rho^2"))[:n] / last["h"])
            rec.setdefault("p_probe", []).append(near_pressure(xr, y, p, L - 2 * dx, tank["probe_z"], dx))

    rec = _simulate(scene(method, 0, settle + end, max_error, boundary, problem="sway", spacing=spacing), SWAY_EVERY,
                    sample, each_step)
    settle_wall = rec["settle_clock"] - rec["loop_start"] - rec["settle_sample_s"]
    rec["steps"] -= rec["settle_steps"]
    out = _sway_record("SPlisHSPlasH", _version(), method.upper(), rec, rec["wall_s"] - settle_wall, end, dx, period,
                       tank)
    out.update({"settle_s": settle, "settle_wall_s": settle_wall, "settle_steps": rec["settle_steps"]})
    return out


def run_ours_sway(end: float, spacing: float = SWAY_SPACING, period: float = SWAY_PERIOD, device: str = "cpu",
                  sets: tuple = ()) -> dict:
    """cases/sloshing.toml swayed at ``period`` (one period of ramp), to ``end``, through the Python API,
    sampled as the peer is (every 20 ms: the same wall elevation and pressure estimators from the
    particles, and our own eta_right / eta_left wave gauges and p_wall probe beside them)."""
    import numpy as np

    from warpsph import __version__
    from warpsph.config import load_case
    from warpsph.simulation import Simulation, Unstable

    tank = sway_tank()
    L, D = tank["length"], tank["depth"]
    case = load_case(os.path.join(ROOT, "cases", "sloshing.toml"),
                     ["output.snapshots=false", f"time.end={end!r}", f"particles.spacing={spacing!r}",
                      f"motion.period={period!r}", f"motion.ramp={period!r}", *sets])
    sim = Simulation(case, device)
    nf, dx = sim.model.n_fluid, case.particles.spacing
    rec = {k: [] for k in ("t", *SWAY_SERIES)}
    rec["particles"] = nf
    wall, status = 0.0, "completed"
    for t in np.arange(0.0, end + 1e-9, SWAY_EVERY):
        t0 = time.perf_counter()
        try:
            sim.advance(float(t))
        except Unstable as err:
            status = f"stopped at t = {sim.state.t:.3f} s: {err}"
            break
        wall += time.perf_counter() - t0
        d = sim.particles()
        x_tank = sim.tank_offset()
        xr, y = d["x"][:nf, 0] - x_tank, d["x"][:nf, 1]
        right, left = wall_tops(xr, y, L, dx, D)
        probes = sim.probe_values()
        for k, v in (("t", sim.state.t), ("tank_x", x_tank), ("eta_right", right), ("eta_left", left),
                     ("p_probe", near_pressure(xr, y, d["p"][:nf], L - 2 * dx, tank["probe_z"], dx)),
                     ("eta_right_gauge", probes["eta_right"] - D), ("eta_left_gauge", probes["eta_left"] - D),
                     ("p_wall_probe", probes["p_wall"])):
            rec[k].append(float(v))
    rec["steps"] = sim.state.step
    out = _sway_record("warpsph", __version__, "ISPH (cases/sloshing.toml)", rec, wall, end, dx, period, tank)
    out.update({"status": status, "device": device, "sets": list(sets)})
    return out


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
        problem: str = "dam_break", spacing: float = SWAY_SPACING, period: float = SWAY_PERIOD) -> dict:
    """One run in a child process (the GL dispatch preloaded where the system has one); its record.
    spacing, period: the swayed tank's only."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    if os.path.exists(SYSTEM_GLDISPATCH) and SYSTEM_GLDISPATCH not in env.get("LD_PRELOAD", ""):
        env["LD_PRELOAD"] = (SYSTEM_GLDISPATCH + " " + env.get("LD_PRELOAD", "")).strip()
    cmd = [sys.executable, "-m", "benchmarks.peers.splishsplash", "--child", method, str(ratio), repr(end),
           repr(max_error), boundary, problem, repr(spacing), repr(period)]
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


def dumps(record: dict) -> str:
    """JSON, one key a line and each list of numbers on one line (the series stay a few lines)."""
    text = json.dumps(record, indent=1)
    return re.sub(r"\[([^\[\]{}\"]*)\]", lambda m: "[" + " ".join(m.group(1).split()) + "]", text)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["--child"]:
        method, ratio, end, max_error, boundary, problem = argv[1], int(argv[2]), float(argv[3]), float(argv[4]), \
            argv[5], argv[6]
        if problem == "dam_break":
            child = _child(method, ratio, end, max_error, boundary)
        elif problem == "still_tank":
            child = _child_still(method, end, max_error, boundary)
        else:
            child = _child_sway(method, end, max_error, boundary, float(argv[7]), float(argv[8]))
        print(json.dumps(child))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--method", nargs="+", default=["dfsph", "iisph"], choices=sorted(METHODS))
    ap.add_argument("--ratio", type=int, nargs="+", default=[40], help="a / dx, one or more (cases/dam_break.toml: 40)")
    ap.add_argument("--end", type=float, default=0.25, help="simulated time [s] (the accuracy chart's 0.25: T = 2.9)")
    ap.add_argument("--max-error", type=float, default=0.1, help="density error of the pressure solve [%%]")
    ap.add_argument("--threads", type=int, nargs="+", default=[2],
                    help="OpenMP threads of the peer, one or more (each method runs at each)")
    ap.add_argument("--boundary", default="particles", choices=sorted(BOUNDARIES),
                    help="walls: boundary particles (Akinci et al. 2012) or volume maps (Bender et al. 2019)")
    ap.add_argument("--problem", default="dam_break", choices=["dam_break", "still_tank", "sway"],
                    help="the dam break (--ratio, --end), the still tank (cases/still_tank.toml, --end 2) or the "
                         "swayed tank (cases/sloshing.toml at --period, --spacing; --end 3 periods)")
    ap.add_argument("--spacing", type=float, default=SWAY_SPACING, help="sway: particle spacing [m] (default 0.02)")
    ap.add_argument("--period", type=float, default=SWAY_PERIOD,
                    help="sway: forcing period T [s] (default 2.0; one period of smooth start)")
    ap.add_argument("--ours", action="store_true", help="run our case beside them (same spacing, end)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="sway: with --ours, run our case a second time with this override of the case file "
                         "(repeatable; e.g. time.dt_max=0.005), beside the case as it is")
    ap.add_argument("--out", default=None, help="JSON record (default: print only)")
    a = ap.parse_args(argv)
    if a.set and not (a.ours and a.problem == "sway"):
        ap.error("--set: only with --ours --problem sway")
    load = list(os.getloadavg())  # [1, 5, 15 min]: other work on the machine slows every run (OpenMP's most)
    runs = []
    if a.problem == "still_tank":
        end = a.end if a.end != 0.25 else 2.0
        runs += [run(m, 0, end, a.max_error, n, a.boundary, problem="still_tank") for m in a.method for n in a.threads]
        if a.ours:
            runs.append(run_ours_still(end))
        a.ratio = []
    if a.problem == "sway":
        end = a.end if a.end != 0.25 else 3 * a.period
        runs += [run(m, 0, end, a.max_error, n, a.boundary, problem="sway", spacing=a.spacing, period=a.period)
                 for m in a.method for n in a.threads]
        if a.ours:
            runs.append(run_ours_sway(end, a.spacing, a.period))
            if a.set:
                runs.append(run_ours_sway(end, a.spacing, a.period, sets=tuple(a.set)))
        a.ratio = []
    for ratio in a.ratio:
        runs += [run(m, ratio, a.end, a.max_error, n, a.boundary) for m in a.method for n in a.threads]
        if a.ours:
            runs.append(run_ours(ratio, a.end))
    record = {"benchmark": "benchmarks.peers.splishsplash", "date": time.strftime("%Y-%m-%d %H:%M:%S"),
              "host": platform.node(), "cpu": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
              "load_average_before": load, "load_average_after": list(os.getloadavg()), "runs": runs}
    for r in runs:
        if r.get("status") != "completed":
            print(f"{r['method']}: {r['status']}\n{r.get('stderr_tail', '')}", file=sys.stderr)
            continue
        if r["case"] == "sway":
            th = r["theory"]
            line = (f"{r['peer']} {r['version']} {r['method']} sway T = {r['period_s']:g} s: "
                    f"{r['particles']['fluid']} fluid, {r['steps']} steps, {r['wall_s']:.2f} s wall for "
                    f"{r['end_s']:g} s" + (f" ({r['threads']} threads)" if "threads" in r else " (Warp, CPU)")
                    + (f" with {', '.join(r['sets'])}" if r.get("sets") else "")
                    + f"; wall elevation (theory {1000 * th['wall_elevation_m']:.2f} mm)")
            for k, v in r["amplitude_vs_theory"].items():
                amp = r["fit"][k]["amplitude"]
                line += f"; {k} " + (f"{amp:.1f} Pa" if k.startswith("p_") else f"{1000 * amp:.2f} mm")
                line += f" ({100 * v:+.1f} %)"
            print(line + f" (pressure theory {th['p_probe_pa']:.1f} Pa at x = {th['p_probe_x_m']:g} m, "
                         f"{th['p_wall_pa']:.1f} Pa on the wall)")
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
            f.write(dumps(record) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
