"""Benchmark-only paths through a Simulation: steps with a device synchronize around each stage,
and the CG iteration on its own.

``StageTimer`` shadows the solver's stage methods on the instance (``solver.find_neighbors = ...``)
with wrappers that synchronize the device before and after and keep each stage's exclusive time
(a stage called from another, the grid build inside the neighbour search, is taken out of its
caller's figure). The step then runs as it always does and calls the wrappers; whatever it does
outside the listed stages is reported as ``other``. Works with solvers that have ``device_step``
(chunks, captured step) and with the earlier ones that only have ``step(state, dt)``.
"""

from __future__ import annotations

import time
from collections import defaultdict

import numpy as np
import warp as wp

# (label, object attribute path, method): in step order; the same label may appear twice
STAGES = [
    ("tank motion", "", "apply_tank_motion"),
    ("grid build", "", "build_grid"),
    ("neighbour lists", "", "find_neighbors"),
    ("geometry", "", "compute_geometry"),
    ("shifting", "", "shift_particles"),
    ("predictor", "", "predict"),
    ("PPE other", "", "solve_pressure"),  # zero / clamp / log launches around the solves
    ("PPE assemble", "", "assemble_pressure"),
    ("PPE assemble", "", "add_known_pressures"),  # the walls' part of b, each wall iteration
    ("multigrid set-up", "pressure", "prepare"),  # multigrid's levels, once a step
    ("PPE solve", "pressure", "start"),
    ("wall/dummy pressure", "", "update_boundary_pressure"),
    ("correction", "", "correct"),
    ("tank motion", "", "move_boundary"),
]


class StageTimer:
    """Exclusive wall time [s] and calls per stage label while installed on a solver."""

    def __init__(self, solver):
        self.solver = solver
        self.device = solver.model.device
        self.times: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[float] = []
        self._installed: list[tuple[object, str]] = []

    def _wrap(self, obj, name: str, label: str):
        fn = getattr(obj, name)

        def wrapped(*args, **kwargs):
            wp.synchronize_device(self.device)
            t0 = time.perf_counter()
            self._stack.append(0.0)
            try:
                return fn(*args, **kwargs)
            finally:
                wp.synchronize_device(self.device)
                elapsed = time.perf_counter() - t0
                inner = self._stack.pop()
                self.times[label] += elapsed - inner
                self.calls[label] += 1
                if self._stack:
                    self._stack[-1] += elapsed

        setattr(obj, name, wrapped)
        self._installed.append((obj, name))

    def __enter__(self):
        for label, path, name in STAGES:
            obj = getattr(self.solver, path) if path else self.solver
            if hasattr(obj, name):
                self._wrap(obj, name, label)
        return self

    def __exit__(self, *exc):
        for obj, name in reversed(self._installed):
            delattr(obj, name)  # the class's method shows through again
        self._installed.clear()


def _tank_states(sim, dt: float, n: int):
    if not sim.motion.moving:
        return None
    states, t = [], sim.state.t
    for _ in range(n):
        states.append(sim.motion.state(t + dt))
        t += dt
    return states


def staged_steps(sim, n: int) -> dict:
    """n steps, one stage at a time with a synchronize around each: {"step_s": [...], "stages":
    {label: s per step}, "calls": {label: calls per step}, "ppe_iterations": [...]}."""
    from warpsph.kernels import krylov

    so, s, dev = sim.solver, sim.state, sim.device
    dt = sim._next_dt()
    step_s, its = [], []
    timer = StageTimer(so)
    with timer:
        if hasattr(sim, "stepper"):  # step(state_in, state_out, control), chunks in the stepper
            if hasattr(sim, "_feed_divergence_time"):  # the chunk's divergence time, as advance() writes it
                sim._feed_divergence_time(sim.chunk_speed(), dt, dt)
            sim.stepper.begin_chunk(dt, _tank_states(sim, dt, n))
            for _ in range(n):
                wp.synchronize_device(dev)
                t0 = time.perf_counter()
                so.step(s, s, sim.control)
                wp.synchronize_device(dev)
                step_s.append(time.perf_counter() - t0)
                s.t += dt
                s.step += 1
            its = sim.stepper.chunk_log(n)[0]
        elif hasattr(so, "device_step"):
            so.begin_chunk(dt, _tank_states(sim, dt, n))
            for _ in range(n):
                wp.synchronize_device(dev)
                t0 = time.perf_counter()
                so.device_step(s)
                wp.synchronize_device(dev)
                step_s.append(time.perf_counter() - t0)
                s.t += dt
                s.step += 1
            its = so.chunk_log(n)[0]
        else:  # a solver from before the chunks: step(state, dt), the tank set before each step
            for _ in range(n):
                if sim.motion.moving:
                    sim._set_tank(s.t + dt)
                wp.synchronize_device(dev)
                t0 = time.perf_counter()
                so.step(s, dt)
                wp.synchronize_device(dev)
                step_s.append(time.perf_counter() - t0)
                its.append(so.pressure_iterations)
    sim.ppe_iterations.extend(its)
    total = float(np.sum(step_s))
    stages = {k: v / n for k, v in timer.times.items()}
    stages["other"] = max(total - sum(timer.times.values()), 0.0) / n
    return {"step_s": step_s, "stages": stages, "calls": {k: v / n for k, v in timer.calls.items()},
            "ppe_iterations": its}


def time_ppe_iterations(sim, k: int = 20, reps: int = 5) -> float:
    """Seconds per CG iteration, k iterations captured as one graph (CUDA) and replayed reps times.

    From the PPE the last step left: assembled and solved once more, then the stopping test is
    switched off (target -1) so that every iteration does its whole work. Changes the state's
    pressure: call after the timed steps."""
    from warpsph.kernels import krylov

    so, s, dev = sim.solver, sim.state, sim.device
    pr = so.pressure
    p = so._fluid_pressure(s)
    so.assemble_pressure(s)
    pr.start(p)
    saved = pr.max_iterations
    pr.max_iterations = 1 << 30
    sc = pr.scalars.numpy()
    sc[krylov.CG_TARGET] = -1.0  # never reached

    def arm():
        pr.scalars.assign(sc)
        pr.go.fill_(1)

    def body():
        for _ in range(k):
            pr._iterate()

    try:
        arm()
        body()  # warm-up (loads the modules)
        graph = None
        if dev.is_cuda:
            with wp.ScopedCapture(device=dev) as cap:
                body()
            graph = cap.graph
        arm()
        wp.synchronize_device(dev)
        t0 = time.perf_counter()
        for _ in range(reps):
            if graph is not None:
                wp.capture_launch(graph)
            else:
                body()
        wp.synchronize_device(dev)
        return (time.perf_counter() - t0) / (k * reps)
    finally:
        pr.max_iterations = saved
