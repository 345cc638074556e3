"""Simulation: a case built on a device, stepped to its end with outputs, guards and progress.

The step loop runs in chunks of at most ``CHUNK`` steps of one time step each; between chunks the
runner reads a few reduced numbers (max speed, non-finite and escaped particles) and the chunk's
PPE log: the only host reads of the loop. A chunk's inputs (dt, the tank's state at each step) go
to the device once before it, so the steps themselves run without the host (on CUDA: a captured
graph replayed step after step). The time step of a chunk comes from the CFL, force and viscous limits, and
chunks end exactly on output times.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np
import warp as wp

from . import __version__
from .builder import build_particles
from .config import Case, dump_toml, effective_max_speed, effective_snapshot_interval
from .io.checkpoint import load_checkpoint, save_checkpoint
from .io.outputs import ProbeWriter, SnapshotSeries, write_json_atomic
from .model import Model
from .motion import TankMotion
from .volume import VolumeMonitor
from .probes import ProbeSet
from .solver import ISPHSolver

CHUNK = 10  # steps between host reads


class Unstable(Exception):
    """A guard stopped the run; str() is the diagnosis."""


class RestartRequested(Exception):
    """Raised by a Run's hook (the viewer's Restart): the Run starts the case again from t = 0."""


class Simulation:
    """The Python API behind the CLI, the viewer and the tests.

    >>> sim = Simulation(load_case("cases/still_tank.toml"), device="cpu")
    >>> sim.advance(0.1)            # simulate to t = 0.1 s
    >>> sim.probe_values()          # {name: value}
    >>> sim.particles()             # host copies: x, v, p, kind, free_surface
    """

    def __init__(self, case: Case, device: str | None = None):
        self.case = case
        self.device = wp.get_device(device or ("cuda" if wp.is_cuda_available() else "cpu"))
        self.particles_init = build_particles(case)
        self.model = Model(case, self.particles_init, self.device)
        self.state = self.model.state()
        self.solver = ISPHSolver(self.model)
        self.probes = ProbeSet(self.model, case.probes)
        self.motion = TankMotion(case.motion)
        if self.motion.moving:
            self._set_tank(0.0)
        self.solver.prepare(self.state)
        self.volume = VolumeMonitor(self.model, self.solver)
        self.volume_last = self.measure_volume()  # the reference: t = 0
        self.volume_worst = {"area_drift": 0.0, "level_drift": 0.0}
        m = self.model
        self.max_speed_guard = effective_max_speed(case)
        self.g_mag = math.hypot(*m.gravity)
        self.max_speed = 0.0
        self.dt = 0.0
        self.ppe_iterations: list[int] = []
        self.unconverged_run = 0
        self.diagnosis = ""

    # -- time step ---------------------------------------------------------------------------
    def time_step_limits(self, speed: float | None = None) -> dict:
        """Time-step limits [s] for a speed [m/s] (default: the last measured max speed)."""
        c, m = self.case, self.model
        v = self.max_speed if speed is None else speed
        v_ref = max(v, 0.1 * math.sqrt(self.g_mag * m.dx), 1e-6)
        nu = c.fluid_properties.viscosity
        if c.solver.turbulence == "sps":  # nu_t <= (cs dx)^2 |S| with |S| ~ 2 v / dx
            nu += (c.solver.smagorinsky_constant**2) * m.dx * 2.0 * v_ref
        limits = {"cfl": c.time.cfl * m.dx / v_ref, "dt_max": c.time.dt_max}
        if self.g_mag > 0:
            limits["force"] = c.time.force_number * math.sqrt(m.dx / self.g_mag)
        if nu > 0:
            limits["viscous"] = c.time.viscous_number * m.dx * m.dx / nu
        return limits

    def _next_dt(self) -> float:
        # allow for speed growing by |g| dt per step over the coming chunk
        v = self.max_speed + self.g_mag * CHUNK * self.dt
        return min(self.time_step_limits(v).values())

    # -- stepping ----------------------------------------------------------------------------
    def advance(self, t_target: float, on_chunk=None, on_step=None) -> None:
        """Step until state.t == t_target [s] (to rounding); raises Unstable when a guard trips.
        on_chunk(sim) is called after each chunk of steps, on_step(sim) after each step."""
        s = self.state
        while t_target - s.t > 1e-9 * max(1.0, t_target):
            dt = self._next_dt()
            remaining = t_target - s.t
            n = max(1, math.ceil(remaining / dt - 1e-9))
            last = n <= CHUNK
            if last:
                dt = remaining / n
            else:
                n = CHUNK
            self.dt = dt
            tank, t = None, s.t
            if self.motion.moving:  # the tank at the end of each step, t accumulated as the steps do
                tank = []
                for _ in range(n):
                    tank.append(self.motion.state(t + dt))
                    t += dt
            self.solver.begin_chunk(dt, tank)
            if on_step is None:
                self.solver.run_steps(s, n)
                for iterations, converged in zip(*self.solver.chunk_log(n)):
                    self._check_pressure_solve(iterations, converged)
            else:  # a step at a time, its log read after it (the hook looks at each step)
                for k in range(n):
                    self.solver.run_steps(s, 1)
                    its, ok = self.solver.chunk_log(k + 1)
                    self._check_pressure_solve(its[k], ok[k])
                    on_step(self)
            if last:  # land exactly on the output time
                s.t = t_target
            self.check_guards()
            if on_chunk is not None:
                on_chunk(self)

    def _set_tank(self, t: float):
        x, v, a = self.motion.state(t)
        self.solver.set_tank(x, v, a, self.motion.frame)
        if t == 0.0:  # the case is built where the motion puts the tank at t = 0 (x(0) of any motion)
            self.solver.apply_tank_motion(self.state)
            self.solver.move_boundary(self.state)
            if self.motion.frame == "inertial" and x != 0.0:  # the fluid, at rest, in the displaced tank
                nf = self.model.n_fluid
                xs = self.state.x.numpy()
                xs[:nf, 0] += np.float32(x)
                self.state.x.assign(xs)

    def tank_offset(self) -> float:
        """The tank's displacement [m] in the frame the equations are solved in (0 in the tank frame)."""
        if not self.motion.moving or self.motion.frame == "tank":
            return 0.0
        return self.motion.state(self.state.t)[0]

    def _check_pressure_solve(self, iterations: int, converged: bool):
        self.ppe_iterations.append(iterations)
        self.unconverged_run = 0 if converged else self.unconverged_run + 1
        if self.unconverged_run >= self.case.guards.max_unconverged_steps:
            self._trip(
                f"pressure solve did not converge for {self.unconverged_run} steps in a row "
                f"({self.case.solver.pressure}, tolerance {self.case.solver.tolerance:g}, "
                f"max_iterations {self.case.solver.max_iterations})"
            )

    def check_guards(self) -> dict:
        """Read the reduced fluid statistics and stop the run on a failed guard."""
        m = self.model
        st = self.solver.fluid_stats(self.state, margin=m.dx, offset=self.tank_offset())
        self.max_speed = st["max_speed"]
        if st["nonfinite"]:
            self._trip(f"non-finite position, velocity or pressure in {st['nonfinite']} fluid particles", "nonfinite")
        if st["max_speed"] > self.max_speed_guard:
            self._trip(f"max speed {st['max_speed']:.3g} m/s above the guard {self.max_speed_guard:.3g} m/s", "speed")
        allowed = self.case.guards.max_outside_fraction * m.n_fluid
        if st["outside"] > allowed:
            self._trip(f"{st['outside']} fluid particles left the tank (allowed {int(allowed)})", "outside")
        collapsed = self.case.guards.max_collapsed_fraction * m.n_fluid
        if st["collapsed"] > collapsed:
            self._trip(f"particle clustering: {st['collapsed']} fluid particles have a neighbour nearer than dx/4 "
                       f"(allowed {int(collapsed)}: guards.max_collapsed_fraction)", "collapsed")
        if st["neighbor_overflow"]:
            self._trip(
                f"particle clustering: {st['neighbor_overflow']} particles had more than "
                f"{m.params.max_neighbors} neighbours (particles.max_neighbors)"
            )
        return st

    def _where(self, what: str) -> str:
        """Where the trouble is: the worst fluid particle for the guard that tripped (a host read)."""
        d = self.state.numpy()
        nf, m = self.model.n_fluid, self.model
        x, v, p = d["x"][:nf], d["v"][:nf], d["p"][:nf]
        if what == "nonfinite":
            bad = ~(np.isfinite(x).all(1) & np.isfinite(v).all(1) & np.isfinite(p))
            i = int(np.argmax(bad))
        elif what == "outside":
            q = x[:, 0] - self.tank_offset()
            out = (q < -m.dx) | (q > m.tank_length + m.dx) | (x[:, 1] < -m.dx) | (x[:, 1] > m.tank_lid + m.dx)
            i = int(np.argmax(out))
        elif what == "collapsed":  # the fluid particle nearest to another, over its neighbour list
            so, cap = self.solver, m.params.max_neighbors
            nbr = so.neighbor_table()[:nf]
            count = so.nbr_count.numpy()[:nf]
            xa = d["x"]
            d2 = ((xa[nbr] - x[:, None, :]) ** 2).sum(-1)
            d2[(np.arange(cap)[None, :] >= count[:, None]) | (nbr >= nf)] = np.inf
            i = int(np.argmin(d2.min(axis=1)))
        else:
            i = int(np.nanargmax(np.linalg.norm(v, axis=1)))
        return (f"; worst: fluid particle {i} at ({x[i, 0]:.4g}, {x[i, 1]:.4g}) m, "
                f"v = ({v[i, 0]:.3g}, {v[i, 1]:.3g}) m/s, p = {p[i]:.4g} Pa")

    def _trip(self, why: str, what: str = ""):
        where = self._where(what) if what else ""
        self.diagnosis = f"t = {self.state.t:.6g} s, step {self.state.step}: {why}{where}"
        raise Unstable(self.diagnosis)

    # -- reading the state (host copies) ------------------------------------------------------
    def probe_values(self) -> dict:
        """{probe name: value} now (SI units: Pa, m)."""
        self.solver.build_grid(self.state)
        offset = (self.tank_offset(), 0.0)
        return dict(zip(self.probes.names, self.probes.sample(self.state, self.solver, offset)))

    def measure_volume(self, grid_ready: bool = False) -> dict:
        """The fluid's area and mean-level drift now ([-], volume.VolumeMonitor; a host read), and the
        largest |drift| so far in ``volume_worst``. grid_ready: the hash grid already holds the current
        positions (right after probe_values), so it is not built again."""
        if not grid_ready:
            self.solver.build_grid(self.state)
        v = self.volume.measure(self.state, self.tank_offset())
        worst = getattr(self, "volume_worst", None)
        if worst is not None:
            for k in worst:
                if np.isfinite(v[k]) and abs(v[k]) > abs(worst[k]):
                    worst[k] = v[k]
        self.volume_last = v
        return v

    def particles(self) -> dict:
        """Host copies: x [m] (n,2), v [m/s] (n,2), p [Pa] (n,), kind (n,), free_surface (n,) uint8."""
        d = self.state.numpy()
        fs = np.zeros(self.model.n, dtype=np.uint8)
        fs[: self.model.n_fluid] = self.solver.free_surface_flags() != 0
        d["kind"] = self.model.kind_host
        d["free_surface"] = fs
        return d

    def checkpoint_state(self) -> tuple[dict, dict]:
        """Everything a restart needs to continue bit for bit (host copies: a device sync)."""
        s = self.state
        arrays = {"x": s.x.numpy(), "v": s.v.numpy(), "p": s.p.numpy(),
                  "ppe_iterations": np.asarray(self.ppe_iterations, dtype=np.int64)}
        scalars = {"t": s.t, "step": s.step, "dt": self.dt, "max_speed": self.max_speed,
                   "unconverged_run": self.unconverged_run,
                   **dict(zip(("wall_contacts", "wall_contacts_inner", "wall_escapes"),
                              (int(c) for c in self.solver.wall_contacts.numpy()))),
                   **{f"volume_{k}": v for k, v in self.volume.reference().items()},
                   **{f"volume_worst_{k}": v for k, v in self.volume_worst.items()}}
        return arrays, scalars

    def restore_state(self, arrays: dict, scalars: dict) -> None:
        """Put a checkpoint back (same case, same particle layout)."""
        s = self.state
        if arrays["x"].shape[0] != self.model.n:
            raise ValueError(f"checkpoint has {arrays['x'].shape[0]} particles, the case {self.model.n}")
        s.x.assign(arrays["x"])
        s.v.assign(arrays["v"])
        s.p.assign(arrays["p"])
        s.t, s.step = float(scalars["t"]), int(scalars["step"])
        self.dt, self.max_speed = float(scalars["dt"]), float(scalars["max_speed"])
        self.unconverged_run = int(scalars["unconverged_run"])
        self.ppe_iterations = [int(i) for i in arrays["ppe_iterations"]]
        self.solver.wall_contacts.assign(
            np.array([scalars["wall_contacts"], scalars.get("wall_contacts_inner", 0), scalars.get("wall_escapes", 0)],
                     dtype=np.int32))
        if "volume_s0" in scalars:  # measured from the run's own start
            self.volume.restore({"s0": scalars["volume_s0"], "level0": scalars["volume_level0"]})
            self.volume_worst = {k: float(scalars.get(f"volume_worst_{k}", 0.0)) for k in self.volume_worst}

    def device_bytes(self) -> int:
        """Bytes of device memory held in Warp arrays by this simulation (the hash grid aside)."""
        total = 0
        objs = [self.model, self.state, self.solver, self.solver.system, self.solver.pressure, self.probes]
        if getattr(self.solver.pressure, "multigrid", None) is not None:
            objs.append(self.solver.pressure.multigrid)
        for obj in objs:
            for value in vars(obj).values():
                for arr in value if isinstance(value, list) else [value]:  # the multigrid's levels are lists
                    if isinstance(arr, wp.array):
                        total += arr.capacity
        return total

    def ppe_stats(self) -> dict:
        it = self.ppe_iterations
        return {
            "ppe_iterations_mean": float(np.mean(it)) if it else 0.0,
            "ppe_iterations_max": int(np.max(it)) if it else 0,
        }


class Run:
    """A simulation writing its outputs to a directory: probes.csv, snapshots (VTU + PVD),
    case.resolved.toml and summary.json. ``execute()`` returns the CLI exit code (0 or 3).

    ``hook`` (the live viewer): attach(run) once, on_step(sim) after each time step (it may block, to
    pause, until ``run.stop_requested``; it may raise RestartRequested, which execute() lets through:
    call ``restart()`` and ``execute()`` again), on_output(sim, probe values) at each output time."""

    def __init__(self, case: Case, out_dir: str, device: str | None = None, quiet: bool = False,
                 source: str = "", checkpoint_interval: float = 0.0, resume: bool = False, hook=None):
        self.case = case
        self.out_dir = out_dir
        self.quiet = quiet
        self.source = source
        self.checkpoint_interval = checkpoint_interval
        self.resume = resume
        os.makedirs(out_dir, exist_ok=True)
        self.sim = Simulation(case, device)
        self.checkpoint_path = os.path.join(out_dir, "checkpoint.npz")
        self._progress_state = {"k": 0, "snap_index": 0, "next_snap": 0.0}
        self._stop_requested = False
        self._last_progress = 0.0
        self._t_start = 0.0
        self._start_step, self._start_t = 0, 0.0  # where this process's run began (a resume: the checkpoint)
        self.hook = hook
        if hook is not None:
            hook.attach(self)

    @property
    def stop_requested(self) -> bool:
        """Ctrl-C was pressed: the run stops at the end of the current step or chunk."""
        return self._stop_requested

    def restart(self):
        """A fresh Simulation of the case, from t = 0 (the outputs are written anew by execute())."""
        self.sim = Simulation(self.case, str(self.sim.device))
        self.resume = False
        self._progress_state = {"k": 0, "snap_index": 0, "next_snap": 0.0}

    def _on_step(self, sim: Simulation):
        if self._stop_requested:
            raise KeyboardInterrupt
        self.hook.on_step(sim)

    def _log(self, msg: str):
        if not self.quiet:
            print(msg, file=sys.stderr, flush=True)

    def _on_chunk(self, sim: Simulation):
        if self._stop_requested:  # Ctrl-C: stop here, between steps, where the state is whole
            raise KeyboardInterrupt
        self._progress(sim)

    def _progress(self, sim: Simulation):
        now = time.perf_counter()
        if self.quiet or now - self._last_progress < 2.0:
            return
        self._last_progress = now
        s, end = sim.state, self.case.time.end
        elapsed = now - self._t_start
        rate = (s.step - self._start_step) / max(elapsed, 1e-9)  # this run's steps only (a resume too)
        eta = elapsed * (end - s.t) / max(s.t - self._start_t, 1e-12)
        it = sim.ppe_iterations[-CHUNK:]
        self._log(
            f"t = {s.t:8.4f} / {end:g} s  step {s.step:7d}  {rate:7.1f} steps/s  dt = {sim.dt:.2e} s  "
            f"PPE it {np.mean(it) if it else 0:5.1f}  max|v| {sim.max_speed:.3f} m/s  "
            f"area {100 * sim.volume_last['area_drift']:+.2f} %  level {100 * sim.volume_last['level_drift']:+.2f} %  "
            f"ETA {time.strftime('%H:%M:%S', time.gmtime(max(eta, 0)))}"
        )

    def _snapshot(self, series: SnapshotSeries, index: int):
        d = self.sim.particles()
        nf = self.sim.model.n_fluid
        fields = {"velocity": d["v"], "pressure": d["p"], "kind": d["kind"], "free_surface": d["free_surface"]}
        series.write(index, self.sim.state.t, d["x"][:nf], {k: v[:nf] for k, v in fields.items()}, part_name="fluid")
        if self.case.output.walls:
            series.write(index, self.sim.state.t, d["x"][nf:], {k: v[nf:] for k, v in fields.items()},
                         part_name="walls")

    def _write_checkpoint(self):
        arrays, scalars = self.sim.checkpoint_state()
        scalars.update(self._progress_state)
        save_checkpoint(self.checkpoint_path, arrays, scalars)

    def execute(self) -> int:
        c, sim = self.case, self.sim
        m = sim.model
        t_resume = None
        if self.resume:
            arrays, scalars = load_checkpoint(self.checkpoint_path)
            sim.restore_state(arrays, scalars)
            self._progress_state = {k: scalars[k] for k in ("k", "snap_index", "next_snap")}
            t_resume = sim.state.t
            self._log(f"warpsph: resuming {self.out_dir} at t = {t_resume:.6g} s, step {sim.state.step}")
        else:
            with open(os.path.join(self.out_dir, "case.resolved.toml"), "w") as f:
                f.write(dump_toml(c))
        limits = sim.time_step_limits(0.0)
        self._log(
            f"warpsph {__version__} on {sim.device} ({sim.device.name}): {m.n_fluid} fluid, {m.n_wall} wall, "
            f"{m.n_dummy} dummy particles ({m.dummy_rows} dummy rows), dx = {m.dx:g} m, h = {m.h:g} m"
        )
        self._log("time-step limits at rest: " + ", ".join(f"{k} {v:.3g} s" for k, v in limits.items()))
        writer = ProbeWriter(os.path.join(self.out_dir, "probes.csv"), sim.probes.names, sim.probes.units,
                             append=self.resume, t_resume=t_resume)
        series = SnapshotSeries(self.out_dir, resume_time=t_resume) if c.output.snapshots else None
        snap_dt = effective_snapshot_interval(c)
        status, code = "completed", 0
        self._t_start = time.perf_counter()
        self._start_step, self._start_t = sim.state.step, sim.state.t
        n_out = max(1, math.ceil(c.time.end / c.time.output_interval - 1e-9))  # the last output lands on time.end
        ps = self._progress_state
        k0 = ps["k"] + 1 if self.resume else 0
        next_ckpt = sim.state.t + self.checkpoint_interval
        previous = _install_sigint(self)
        try:
            for k in range(k0, n_out + 1):
                t_out = min(c.time.end, k * c.time.output_interval)
                sim.advance(t_out, on_chunk=self._on_chunk, on_step=self._on_step if self.hook else None)
                values = sim.probe_values()
                writer.write(sim.state.t, list(values.values()))
                sim.measure_volume(grid_ready=True)
                if self.hook is not None:
                    self.hook.on_output(sim, values)
                if series is not None and sim.state.t >= ps["next_snap"] - 1e-9:
                    self._snapshot(series, ps["snap_index"])
                    ps["snap_index"] += 1
                    ps["next_snap"] += snap_dt
                ps["k"] = k
                if self.checkpoint_interval > 0 and sim.state.t >= next_ckpt - 1e-9:
                    self._write_checkpoint()
                    next_ckpt += self.checkpoint_interval
        except Unstable as err:
            status, code = "unstable", 3
            print(f"warpsph: run stopped: {err}", file=sys.stderr, flush=True)
            self._dump()
        except RestartRequested:
            status = "restarted"
            raise
        except KeyboardInterrupt:
            status, code = "interrupted", 130
            self._write_checkpoint()  # the state at the last completed output interval
            print(f"warpsph: interrupted; resume with: warpsph run --resume {self.out_dir}", file=sys.stderr)
        finally:
            _restore_sigint(previous)
            writer.close()
            self._summary(status)
            self._closing_line(status, series is not None)
        return code

    def _closing_line(self, status: str, snapshots: bool) -> None:
        """One line on stderr, --quiet or not: how it ended and what to open."""
        files = ["summary.json", "probes.csv"]
        if snapshots:
            files.append("particles.pvd (ParaView)")
        if status == "unstable":
            files.append("dump.npz (the state where it stopped)")
        if status == "interrupted":
            files.append("checkpoint.npz (warpsph run --resume)")
        wall = time.perf_counter() - self._t_start
        print(f"warpsph: {status}, t = {self.sim.state.t:.4g} s in {wall:.1f} s; outputs in {self.out_dir}: "
              + ", ".join(files), file=sys.stderr, flush=True)

    def _dump(self):
        """State of a failed run, for inspection: dump.npz (NaN kept as they are)."""
        d = self.sim.particles()
        np.savez(os.path.join(self.out_dir, "dump.npz"), t=self.sim.state.t, step=self.sim.state.step, **d)

    def _summary(self, status: str):
        sim, m = self.sim, self.sim.model
        wall = time.perf_counter() - self._t_start
        summary = {
            "case": self.case.name,
            "source": self.source,
            "status": status,
            "diagnosis": sim.diagnosis,
            "device": str(sim.device),
            "device_name": sim.device.name,
            "particles": {"fluid": m.n_fluid, "wall": m.n_wall, "dummy": m.n_dummy},
            "steps": sim.state.step,
            "sim_time": sim.state.t,
            "wall_time_s": wall,
            # this process's steps and wall time (a resumed run: since the checkpoint); steps: all of them
            "steps_this_run": sim.state.step - self._start_step,
            "sim_time_this_run": sim.state.t - self._start_t,
            "steps_per_second": (sim.state.step - self._start_step) / max(wall, 1e-9),
            "wall_s_per_sim_s": wall / max(sim.state.t - self._start_t, 1e-12),
            **sim.ppe_stats(),
            # backstop: put back (all, inner fluid), and steps that ended inside a solid before that
            **dict(zip(("wall_contacts", "wall_contacts_inner", "wall_escapes"),
                       (int(c) for c in sim.solver.wall_contacts.numpy()))),
            # the fluid's area (inner kernel sums) and mean level against t = 0, at the end and worst
            "volume": {"area_drift": sim.volume_last["area_drift"], "area_drift_max": sim.volume_worst["area_drift"],
                       "level_drift": sim.volume_last["level_drift"],
                       "level_drift_max": sim.volume_worst["level_drift"]},
            "device_bytes_per_particle": sim.device_bytes() / m.n,
            "pressure_solver": self.case.solver.pressure,
            "tolerance": self.case.solver.tolerance,
            "time_step_limits_at_rest": sim.time_step_limits(0.0),
            "warpsph_version": __version__,
            "warp_version": wp.__version__,
        }
        write_json_atomic(os.path.join(self.out_dir, "summary.json"), summary)
        json.dumps(summary)


def _install_sigint(run: Run):
    """First Ctrl-C: finish the current chunk of steps, checkpoint, exit. A second: stop at once."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def handler(signum, frame):
        if run._stop_requested:
            raise KeyboardInterrupt
        run._stop_requested = True

    return signal.signal(signal.SIGINT, handler)


def _restore_sigint(previous):
    import signal

    if previous is not None:
        signal.signal(signal.SIGINT, previous)
