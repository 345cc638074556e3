"""Run: a Simulation (``simulation.py``) writing its outputs to a directory, with progress lines,
checkpoints, Ctrl-C and the closing summary; the CLI's ``warpsph run``."""

from __future__ import annotations

import json
import math
import os
import sys
import time

import numpy as np
import warp as wp

from . import __version__
from .config import Case, dump_toml, effective_snapshot_interval, speed_warnings
from .io.checkpoint import load_checkpoint, save_checkpoint
from .io.outputs import ProbeWriter, SnapshotSeries, write_json_atomic
from .simulation import CHUNK, RestartRequested, Simulation, Unstable  # noqa: F401 (re-exported)
from .solver import readback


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
        c = readback.crutch_counts(s)
        self._log(
            f"t = {s.t:8.4f} / {end:g} s  step {s.step:7d}  {rate:7.1f} steps/s  dt = {sim.dt:.2e} s  "
            f"PPE it {np.mean(it) if it else 0:5.1f}  max|v| {sim.max_speed:.3f} m/s  "
            f"area {100 * sim.volume_last['area_drift']:+.2f} %  level {100 * sim.volume_last['level_drift']:+.2f} %  "
            f"backstop {c['wall_contacts']} put back, {c['wall_clips']} clipped  "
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
        for w in speed_warnings(self.case, self.sim.max_speed_peak):
            print(f"warpsph: warning: {w}", file=sys.stderr, flush=True)

    def _dump(self):
        """State of a failed run, for inspection: dump.npz (NaN kept as they are)."""
        d = self.sim.particles()
        np.savez(os.path.join(self.out_dir, "dump.npz"), t=self.sim.state.t, step=self.sim.state.step, **d)

    def _summary(self, status: str):
        sim, m = self.sim, self.sim.model
        wall = time.perf_counter() - self._t_start
        crutches = readback.crutch_counts(sim.state)  # what held the fluid besides the pressure
        per_1000 = 1000.0 / max(m.n_fluid * sim.state.step, 1)  # per 1,000 particle-steps
        summary = {
            "case": self.case.name,
            "source": self.source,
            "status": status,
            "diagnosis": sim.diagnosis,
            # what the run should be read with (guards.speed_warning): a run can end, yet not well
            "warnings": speed_warnings(self.case, sim.max_speed_peak),
            "max_speed_peak": sim.max_speed_peak,  # [m/s] the largest max speed a guard check read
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
            # the crutches (docs/walls.md): the backstop's put-backs (all, inner fluid), steps that ended
            # inside a solid before that, its velocity clips, the pair collisions, the energy they took out
            **crutches,
            "wall_contacts_per_1000_particle_steps": crutches["wall_contacts"] * per_1000,
            "wall_clips_per_1000_particle_steps": crutches["wall_clips"] * per_1000,
            "collisions_per_1000_particle_steps": crutches["collisions"] * per_1000,
            # the fluid's area (where its kernel sum is 1/2 or more), its packing (inner kernel sums)
            # and its mean level against t = 0, at the end and worst (volume.py)
            "volume": {"area_drift": sim.volume_last["area_drift"], "area_drift_max": sim.volume_worst["area_drift"],
                       "kernel_sum_drift": sim.volume_last["kernel_sum_drift"],
                       "kernel_sum_drift_max": sim.volume_worst["kernel_sum_drift"],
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
