"""Control: the solver's per-step inputs on the device (newton's Control), and the log its steps write.

The driver (``solver/stepper.py``) writes them between chunks of steps; a step only reads them,
counts itself and logs its pressure solves, so a captured step stays valid for every chunk.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels import boundary, schedule


class Control:
    """Per-step inputs of ``ISPHSolver.step`` (device arrays, allocated once).

    Attributes:
        dt: the steps' time step [s], shape (1,).
        tank_schedule: the tank's displacement [m], velocity [m/s] and acceleration [m/s^2] at the
            end of each step of the chunk, shape (TANK_SLOTS * max_chunk,), vec2 (slots boundary.TANK_*).
        tank: the running step's entry of it, shape (TANK_SLOTS,), vec2 (``schedule.select_tank_state``).
        step: the running step's index in the chunk, shape (1,), int32.
        ppe_log: what each step's pressure solves report, shape (LOG_SLOTS * max_chunk,), int32
            (slots schedule.LOG_*: iterations, unconverged solves).
        moving: the tank moves (host flag: the motion stages run); frame: "inertial" or "tank".
    """

    def __init__(self, device, max_chunk: int = 64):
        self.device, self.max_chunk = device, max_chunk
        self.dt = wp.zeros(1, dtype=float, device=device)
        self.tank_schedule = wp.zeros(boundary.TANK_SLOTS * max_chunk, dtype=wp.vec2, device=device)
        self.tank = wp.zeros(boundary.TANK_SLOTS, dtype=wp.vec2, device=device)
        self.step = wp.zeros(1, dtype=wp.int32, device=device)
        self.ppe_log = wp.zeros(schedule.LOG_SLOTS * max_chunk, dtype=wp.int32, device=device)
        self.moving = False
        self.frame = "inertial"

    @property
    def tank_frame(self) -> int:
        """1 in the tank's frame (walls at rest, the fluid feels -x''), 0 in the inertial frame."""
        return 1 if self.frame == "tank" else 0

    def set_tank(self, x: float, v: float, a: float, frame: str = "inertial") -> None:
        """The tank's displacement [m], velocity [m/s] and acceleration [m/s^2] for the coming step
        (at t + dt), written to ``tank`` (host write). Never called for a tank at rest: then the
        motion stages cost nothing."""
        self.moving, self.frame = True, frame
        self.tank.assign(np.array([[x, 0.0], [v, 0.0], [a, 0.0]], dtype=np.float32))

    def begin_chunk(self, dt: float, tank_states=None) -> None:
        """Inputs of the coming steps (host writes, before them): dt [s] for all of them;
        tank_states, one (x, v, a) a step (the tank at the end of that step), for a moving tank.
        Zeroes the step index and the log."""
        self.dt.fill_(dt)
        self.step.zero_()
        self.ppe_log.zero_()
        if self.moving and tank_states is not None:
            if len(tank_states) > self.max_chunk:
                raise ValueError(f"{len(tank_states)} steps in a chunk, at most {self.max_chunk}")
            rows = np.zeros((boundary.TANK_SLOTS * self.max_chunk, 2), dtype=np.float32)
            rows[: boundary.TANK_SLOTS * len(tank_states), 0] = np.asarray(tank_states, dtype=np.float32).reshape(-1)
            self.tank_schedule.assign(rows)

    def log(self, n: int) -> tuple[list[int], list[bool]]:
        """PPE iterations (summed over the wall iterations) and convergence of each of the chunk's
        first n steps (one host read: between chunks)."""
        log = self.ppe_log.numpy()[: schedule.LOG_SLOTS * n].reshape(n, schedule.LOG_SLOTS)
        its, unconverged = log[:, schedule.LOG_ITERATIONS], log[:, schedule.LOG_UNCONVERGED]
        return [int(k) for k in its], [bool(u == 0) for u in unconverged]
