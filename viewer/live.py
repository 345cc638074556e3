"""The live viewer: a viser server beside a running simulation (``warpsph run CASE --view``).

Threads: the simulation steps in the main thread and calls ``on_step`` after every time step; at
frame times (at most ``fps`` a second) it colours the particles on the device and leaves the frame in
a one-slot mailbox, replacing any frame not yet sent. A publisher thread sends the newest frame to
viser, whose own thread serves the browsers; viser keeps only the latest state of each element for a
tab that lags, so a slow or closed tab costs the simulation nothing and any number may watch.

Pause blocks the simulation (in ``on_step``, between two steps) while the server keeps serving;
Step lets exactly one more time step through; Restart raises RestartRequested there, and the Run
builds the Simulation again from the case.
"""

from __future__ import annotations

import collections
import sys
import threading
import time

import numpy as np

from warpsph.simulation import RestartRequested

from .frames import FrameRenderer
from .scene import ViewerScene, start_server, stop_server


class LiveViewer:
    """The hook a Run calls (see warpsph.runner.Run): attach(run), on_step(sim), on_output(sim, values),
    plus ``serve(run)`` which runs it and keeps the page up afterwards."""

    def __init__(self, case, host: str = "127.0.0.1", port: int = 8080, fps: int = 10, quiet: bool = False):
        self.case, self.quiet = case, quiet
        self.server, self.url = start_server(host, port)
        self.run = None
        self.sim = None
        self.renderer = None
        self.scene = None
        self.paused = False
        self.finished = False
        self._fps = fps
        self._step_once = False
        self._restart = False
        self._dirty = True
        self._next_frame = 0.0
        self._rate = collections.deque(maxlen=256)  # (wall time, step) while running
        self._cond = threading.Condition()
        self._frame = None  # newest Frame not yet published
        self._history: list[tuple[float, list[float]]] = []  # (t, values) in the order of _columns
        self._columns: list[str] = []
        self._history_dirty = False
        self._closed = False
        self._publisher = threading.Thread(target=self._publish_loop, name="viewer-publisher", daemon=True)
        self._publisher.start()

    # -- the Run's hook (called in the simulation's thread) --------------------------------------
    def attach(self, run):
        self.run = run

    def _bind(self, sim):
        """A new Simulation (the first, or after Restart): device buffers and the page for it."""
        self.sim = sim
        self.renderer = FrameRenderer(sim)
        self._history, self._history_dirty = [], True
        self._rate.clear()
        if self.scene is None:
            self.scene = ViewerScene(self.server, self.case, sim.model.n, sim.probes.names, sim.probes.units,
                                     live=True, fps=self._fps)
            self.scene.on_settings = self._mark_dirty
            self.scene.on_control = self._control
        self.scene.set_running(not self.paused)
        self._dirty = True

    def on_step(self, sim):
        """After each time step: a frame when one is due; hold here while paused."""
        if sim is not self.sim:
            self._bind(sim)
        now = time.perf_counter()
        self._rate.append((now, sim.state.step))
        if self._dirty or now >= self._next_frame:
            self._render(now)
        if self._restart:
            self._restart = False
            raise RestartRequested
        if self.paused:
            self._hold(sim)

    def on_output(self, sim, values: dict):
        """At each output time: the probe values, for the plots."""
        if sim is not self.sim:
            self._bind(sim)
        with self._cond:
            self._columns = list(values)
            self._history.append((sim.state.t, [float(v) for v in values.values()]))
            self._history_dirty = True
            self._cond.notify()

    def _hold(self, sim):
        self._render(time.perf_counter())  # show the paused state
        while self.paused and not self._step_once:
            if self.run is not None and self.run.stop_requested:  # Ctrl-C: let the Run stop
                return
            with self._cond:
                self._cond.wait(0.05)
            if self._dirty:
                self._render(time.perf_counter())
            if self._restart:
                self._restart = False
                raise RestartRequested
        self._step_once = False
        self._rate.clear()  # steps/s counts running time only

    def _render(self, now: float):
        sc = self.scene
        frame = self.renderer.render(sc.field, sc.fixed_range)
        self._dirty = False
        self._next_frame = now + 1.0 / max(sc.fps, 1)
        with self._cond:
            self._frame = frame
            self._cond.notify()

    # -- GUI (viser's threads) -------------------------------------------------------------------
    def _mark_dirty(self):
        self._dirty = True
        with self._cond:
            self._cond.notify()

    def _control(self, name: str):
        if name == "pause":
            self.paused = True
        elif name == "resume":
            self.paused = False
        elif name == "step" and self.paused:
            self._step_once = True
        elif name == "restart":
            self._restart = True
            self.finished = False
        if self.scene is not None:
            self.scene.set_running(not self.paused, self.finished and name != "restart")
        self._mark_dirty()

    # -- publishing (its own thread) -------------------------------------------------------------
    def steps_per_second(self) -> float:
        r = list(self._rate)
        if len(r) < 2 or r[-1][0] <= r[0][0]:
            return 0.0
        return (r[-1][1] - r[0][1]) / (r[-1][0] - r[0][0])

    def _status(self, frame) -> dict:
        m = self.sim.model
        state = "finished" if self.finished else ("paused" if self.paused else "running")
        return {
            "state": state,
            "t": f"{frame.t:.5f} s",
            "step": f"{frame.step}",
            "dt": f"{frame.dt:.3e} s",
            "PPE iterations": f"{frame.ppe_iterations}",
            "steps/s": f"{self.steps_per_second():.1f}" if state == "running" else "-",
            "particles": f"{m.n_fluid} fluid, {m.n_wall} wall, {m.n_dummy} dummy",
            "device": str(self.sim.device),
        }

    def _publish_loop(self):
        last_plot = 0.0
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._closed or self._frame is not None or self._history_dirty, 0.5)
                if self._closed:
                    return
                frame, self._frame = self._frame, None
                plot = self._history_dirty and time.perf_counter() - last_plot > 0.5
                if plot:
                    self._history_dirty = False
                    history, columns = list(self._history), list(self._columns)
            try:
                if frame is not None:
                    self.scene.show(frame.points, frame.colors, frame.field, frame.lo, frame.hi,
                                    frame.tank_offset, self._status(frame))
                if plot:
                    last_plot = time.perf_counter()
                    t = np.array([h[0] for h in history])
                    vals = np.array([h[1] for h in history]).reshape(len(history), -1)
                    self.scene.plot_probes(t, {n: vals[:, j] for j, n in enumerate(columns)})
            except Exception as err:  # noqa: BLE001 - the viewer must never stop the run
                print(f"warpsph: viewer: {type(err).__name__}: {err}", file=sys.stderr, flush=True)
                time.sleep(0.5)
            if not plot and frame is None:
                time.sleep(0.01)

    # -- the whole session -----------------------------------------------------------------------
    def serve(self, run) -> int:
        """Run to the end (again after each Restart), then keep the page up until Ctrl-C.
        Returns the run's exit code."""
        print(f"warpsph: viewer at {self.url} (open it in a browser)", file=sys.stderr, flush=True)
        while True:
            try:
                code = run.execute()
            except RestartRequested:
                run.restart()
                self.paused = False
                continue
            if code == 130:  # Ctrl-C
                self.close()
                return code
            self.finished = True
            self.paused = False
            self.scene.set_running(False, finished=True)
            self._mark_dirty()
            self._render(time.perf_counter())
            if not self.quiet:
                print(f"warpsph: run ended (exit {code}); the viewer stays at {self.url}: Restart runs the case "
                      "again, Ctrl-C quits", file=sys.stderr, flush=True)
            try:
                while not self._restart:
                    time.sleep(0.1)
                    if self._dirty:
                        self._render(time.perf_counter())
            except KeyboardInterrupt:
                self.close()
                return code
            self._restart = False
            self.finished = False
            run.restart()

    def close(self):
        with self._cond:
            self._closed = True
            self._cond.notify()
        stop_server(self.server)

