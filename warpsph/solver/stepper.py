"""Chunks of steps: the Control written once a chunk, the step captured as one CUDA graph and
replayed, the log read once a chunk. The solver (``isph.py``) knows nothing of chunks or graphs."""

from __future__ import annotations

import warnings

import warp as wp

from ..control import Control
from ..model import State


class Stepper:
    """Drives ``solver.step(state, state, control)`` in chunks of at most ``control.max_chunk`` steps.

    ``use_graph``: on CUDA (with conditional graph nodes) the step runs as one captured graph,
    captured at its first use for a state's arrays; elsewhere, or where the capture fails, the
    launches run one by one. ``pressure_iterations`` / ``pressure_converged``: the last single
    ``step``'s solves.
    """

    def __init__(self, solver, control: Control):
        self.solver, self.control = solver, control
        self.use_graph = control.device.is_cuda and wp.is_conditional_graph_supported()
        self._graph = None  # (state, captured step)
        self._dt = 0.0
        self._tank_host = (0.0, 0.0, 0.0)
        self.pressure_iterations = 0
        self.pressure_converged = True

    def set_tank(self, x: float, v: float, a: float, frame: str = "inertial") -> None:
        """The tank for the coming step (Control.set_tank), also kept for ``step``'s one-step chunk."""
        self._tank_host = (x, v, a)
        self.control.set_tank(x, v, a, frame)

    def begin_chunk(self, dt: float, tank_states=None) -> None:
        """Control.begin_chunk: dt [s] and the tank's state at the end of each step of the chunk."""
        self._dt = dt
        self.control.begin_chunk(dt, tank_states)

    def run_steps(self, s: State, n: int) -> None:
        """n steps of the chunk begun by begin_chunk (n <= max_chunk): the captured step replayed n
        times on CUDA, the launches on the CPU. s.t and s.step advance on the host."""
        if n > self.control.max_chunk:
            raise ValueError(f"{n} steps in a chunk, at most {self.control.max_chunk}")
        graph = self._captured_step(s) if self.use_graph else None
        for _ in range(n):
            if graph is not None:
                wp.capture_launch(graph)
            else:
                self.solver.step(s, s, self.control)
            s.t += self._dt
            s.step += 1

    def chunk_log(self, n: int) -> tuple[list[int], list[bool]]:
        """PPE iterations and convergence of each of the chunk's first n steps (Control.log)."""
        return self.control.log(n)

    def step(self, s: State, dt: float) -> None:
        """Advance s by dt [s] in place: a chunk of one step (the tank as set_tank left it), then
        ``pressure_iterations`` and ``pressure_converged`` from its log (one host read)."""
        self.begin_chunk(dt, [self._tank_host])
        self.run_steps(s, 1)
        its, ok = self.chunk_log(1)
        self.pressure_iterations, self.pressure_converged = its[0], ok[0]

    def _captured_step(self, s: State):
        """The step as a CUDA graph for this state's arrays; None, and the launches from then on,
        where the capture fails."""
        if self._graph is None or self._graph[0] is not s:
            try:
                with wp.ScopedCapture(device=self.control.device) as capture:
                    self.solver.step(s, s, self.control)
            except Exception as err:  # noqa: BLE001 - a driver without conditional nodes, say
                warnings.warn(f"warpsph: CUDA graph capture of the step failed ({err}); running it uncaptured")
                self.use_graph = False
                return None
            # a capture records the launches without running them: the state is as it was
            self._graph = (s, capture.graph)
        return self._graph[1]
