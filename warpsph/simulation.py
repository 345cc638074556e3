"""Simulation: a case built on a device and stepped, with its guards (``runner.Run`` adds the outputs).

The step loop runs in chunks of at most ``CHUNK`` steps of one time step each; between chunks the
runner reads a few reduced numbers (max speed, non-finite and escaped particles) and the chunk's
PPE log: the only host reads of the loop. A chunk's inputs (dt, the tank's state at each step) go
to the device once before it, so the steps themselves run without the host (on CUDA: a captured
graph replayed step after step). The time step of a chunk comes from the CFL, force and viscous limits, and
chunks end exactly on output times.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .builder import build_particles
from .config import Case, effective_max_speed
from .model import Model
from .motion import TankMotion
from .volume import VolumeMonitor
from .probes import ProbeSet
from .control import Control
from .solver import ISPHSolver, readback
from .solver.stepper import Stepper
from . import guards
from .guards import Unstable  # noqa: F401 - the API's exception, where it always was

CHUNK = 10  # steps between host reads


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
        self.control = Control(self.device)
        self.solver = ISPHSolver(self.model, self.control)
        self.stepper = Stepper(self.solver, self.control)
        self.probes = ProbeSet(self.model, case.probes)
        self.motion = TankMotion(case.motion)
        if self.motion.moving:
            self._set_tank(0.0)
        self.solver.prepare(self.state)
        self.volume = VolumeMonitor(self.model, self.solver)
        self.volume_worst = {"area_drift": 0.0, "kernel_sum_drift": 0.0, "level_drift": 0.0}
        self.volume_last = self.measure_volume(reference=True)  # t = 0: the drifts' zero
        m = self.model
        self.max_speed_guard = effective_max_speed(case)
        self.g_mag = math.hypot(*m.gravity)
        self.max_speed = 0.0
        self.max_speed_peak = 0.0  # the largest max_speed any guard check read [m/s]
        self.dt = 0.0
        self.ppe_iterations: list[int] = []
        self.unconverged_run = 0
        self.diagnosis = ""

    # -- time step ---------------------------------------------------------------------------
    def time_step_limits(self, speed: float | None = None) -> dict:
        """Time-step limits [s] for a speed [m/s] (default: the last measured max speed)."""
        c, m = self.case, self.model
        v_ref = self._reference_speed(self.max_speed if speed is None else speed)
        nu = c.fluid_properties.viscosity
        if c.solver.turbulence == "sps":  # nu_t <= (cs dx)^2 |S| with |S| ~ 2 v / dx
            nu += (c.solver.smagorinsky_constant**2) * m.dx * 2.0 * v_ref
        limits = {"cfl": c.time.cfl * m.dx / v_ref, "dt_max": c.time.dt_max}
        if self.g_mag > 0:
            limits["force"] = c.time.force_number * math.sqrt(m.dx / self.g_mag)
        if nu > 0:
            limits["viscous"] = c.time.viscous_number * m.dx * m.dx / nu
        if c.solver.wall_spring_frequency > 0:  # the spring's kick, omega dt <= 1 (stable to 2)
            limits["wall_spring"] = 1.0 / c.solver.wall_spring_frequency
        return limits

    def _reference_speed(self, v: float) -> float:
        """[m/s] the speed the step limits divide by: v, at least a tenth of sqrt(g dx) (a fluid at rest)."""
        return max(v, 0.1 * math.sqrt(self.g_mag * self.model.dx), 1e-6)

    def chunk_speed(self) -> float:
        """[m/s] the speed the coming chunk's step is taken from: the last measured max speed, allowing
        for it to grow by |g| dt a step over the chunk."""
        return self.max_speed + self.g_mag * CHUNK * self.dt

    def _next_dt(self, speed: float | None = None) -> float:
        return min(self.time_step_limits(self.chunk_speed() if speed is None else speed).values())

    # -- stepping ----------------------------------------------------------------------------
    def advance(self, t_target: float, on_chunk=None, on_step=None) -> None:
        """Step until state.t == t_target [s] (to rounding); raises Unstable when a guard trips.
        on_chunk(sim) is called after each chunk of steps, on_step(sim) after each step."""
        s = self.state
        while t_target - s.t > 1e-9 * max(1.0, t_target):
            v = self.chunk_speed()
            dt = nominal = self._next_dt(v)
            remaining = t_target - s.t
            n = max(1, math.ceil(remaining / dt - 1e-9))
            last = n <= CHUNK
            if last:
                dt = remaining / n
            else:
                n = CHUNK
            self.dt = dt
            self._feed_divergence_time(v, dt, nominal)
            tank, t = None, s.t
            if self.motion.moving:  # the tank at the end of each step, t accumulated as the steps do
                tank = []
                for _ in range(n):
                    tank.append(self.motion.state(t + dt))
                    t += dt
            self.stepper.begin_chunk(dt, tank)
            if on_step is None:
                self.stepper.run_steps(s, n)
                for iterations, converged in zip(*self.stepper.chunk_log(n)):
                    self._check_pressure_solve(iterations, converged)
            else:  # a step at a time, its log read after it (the hook looks at each step)
                for k in range(n):
                    self.stepper.run_steps(s, 1)
                    its, ok = self.stepper.chunk_log(k + 1)
                    self._check_pressure_solve(its[k], ok[k])
                    on_step(self)
            if last:  # land exactly on the output time
                s.t = t_target
            self.check_guards()
            self._feed_volume_term()
            if on_chunk is not None:
                on_chunk(self)

    def _set_tank(self, t: float):
        x, v, a = self.motion.state(t)
        self.stepper.set_tank(x, v, a, self.motion.frame)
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
        """Read the reduced fluid statistics and stop the run on a failed guard (guards.check)."""
        st = guards.check(self)
        self.max_speed = st["max_speed"]
        self.max_speed_peak = max(self.max_speed_peak, self.max_speed)
        return st

    def _trip(self, why: str, what: str = ""):
        guards.trip(self, why, what)

    # -- reading the state (host copies) ------------------------------------------------------
    def probe_values(self) -> dict:
        """{probe name: value} now (SI units: Pa, m; Python floats, NaN where a probe is dry)."""
        self.solver.build_grid(self.state)
        offset = (self.tank_offset(), 0.0)
        return {name: float(v) for name, v in zip(self.probes.names, self.probes.sample(self.state, self.solver, offset))}

    def divergence_time(self, speed: float | None = None) -> float:
        """[s] the time the leftover divergence is removed over at this speed [m/s] (default: the
        speed the coming chunk's step is taken from): ``divergence_relaxation_time``, at most
        ``divergence_relaxation_cfl`` dx / speed when that is on (0: no time, the share alone)."""
        s = self.case.solver
        tau = s.divergence_relaxation_time
        if s.divergence_relaxation_cfl > 0.0 and tau > 0.0:
            v_ref = self._reference_speed(self.chunk_speed() if speed is None else speed)
            tau = min(tau, s.divergence_relaxation_cfl * self.model.dx / v_ref)
        return tau

    def _feed_divergence_time(self, speed: float, dt: float, full: float) -> None:
        """The chunk's divergence time [s] written to the solver's device scalar (a host write a chunk).
        dt: the chunk's step [s]; full: the step its limits give [s] (dt is shorter for the chunk cut
        to land on an output time). The time is scaled with dt / full, so those steps remove the share
        the full step would: landing on an output time changes no step's share. Where the full step
        is at least the time, 0 goes in (the full correction, as with no time, not a share rounded
        to 0.99999994)."""
        tau = self.divergence_time(speed)
        if tau > 0.0 and full < tau * (1.0 - 1e-6):
            self.solver.divergence_time.fill_(tau * dt / full)
        else:
            self.solver.divergence_time.zero_()

    def _feed_volume_term(self) -> None:
        """The volume term's input (``[solver] volume_relaxation_time``): the area drift now, written to
        the solver's device scalar between chunks (one host read a chunk; nothing when the term is off)."""
        if self.model.params.volume_rate > 0.0:
            e = self.measure_volume()["area_drift"]
            self.solver.volume_error.assign(np.array([e if np.isfinite(e) else 0.0], dtype=np.float32))

    def measure_volume(self, grid_ready: bool = False, reference: bool = False) -> dict:
        """The fluid's area and mean-level drift now ([-], volume.VolumeMonitor; a host read), and the
        largest |drift| so far in ``volume_worst``; the area guard reads it. grid_ready: the hash grid
        already holds the current positions (right after probe_values), so it is not built again;
        reference: the reading at t = 0 that the drifts are measured from (no guard, no worst)."""
        if not grid_ready:
            self.solver.build_grid(self.state)
        v = self.volume.measure(self.state, self.tank_offset())
        self.volume_last = v
        if reference:
            return v
        worst = self.volume_worst
        for k in worst:
            if np.isfinite(v[k]) and abs(v[k]) > abs(worst[k]):
                worst[k] = v[k]
        guards.check_volume(self, v)
        return v

    def particles(self) -> dict:
        """Host copies: x [m] (n,2), v [m/s] (n,2), p [Pa] (n,), kind (n,), free_surface (n,) uint8."""
        d = self.state.numpy()
        fs = np.zeros(self.model.n, dtype=np.uint8)
        fs[: self.model.n_fluid] = readback.free_surface_flags(self.solver, self.state) != 0
        d["kind"] = self.model.kind_host
        d["free_surface"] = fs
        return d

    def checkpoint_state(self) -> tuple[dict, dict]:
        """Everything a restart needs to continue bit for bit (host copies: a device sync)."""
        s = self.state
        arrays = {"x": s.x.numpy(), "v": s.v.numpy(), "p": s.p.numpy(),
                  "ppe_iterations": np.asarray(self.ppe_iterations, dtype=np.int64)}
        scalars = {"t": s.t, "step": s.step, "dt": self.dt, "max_speed": self.max_speed,
                   "max_speed_peak": self.max_speed_peak, "unconverged_run": self.unconverged_run,
                   **self._crutch_scalars(),
                   **{f"volume_{k}": v for k, v in self.volume.reference().items()},
                   **{f"volume_worst_{k}": v for k, v in self.volume_worst.items()}}
        return arrays, scalars

    def _crutch_scalars(self) -> dict:
        c = readback.crutch_counts(self.state)
        energy = c.pop("energy_removed")
        return {**c, **{f"energy_removed_{k}": v for k, v in energy.items()}}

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
        self.max_speed_peak = float(scalars.get("max_speed_peak", self.max_speed))
        self.unconverged_run = int(scalars["unconverged_run"])
        self.ppe_iterations = [int(i) for i in arrays["ppe_iterations"]]
        readback.restore_crutch_counts(s, scalars)
        if "volume_s0" in scalars:  # measured from the run's own start
            self.volume.restore({"s0": scalars["volume_s0"], "level0": scalars["volume_level0"],
                                 "area0": scalars.get("volume_area0")})
            self.volume_worst = {k: float(scalars.get(f"volume_worst_{k}", 0.0)) for k in self.volume_worst}
            if scalars.get("volume_area0") is None:  # a checkpoint from before the wet area: measure from here
                self.volume.area0 = None
                self.volume.area0 = self.measure_volume()["area"]
        self._feed_volume_term()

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
