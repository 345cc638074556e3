"""The improved ISPH time step (Shamsoddini 2018), one stage per kernel launch.

Per step, as in the paper: [tank motion] -> neighbours -> geometry (div r and free surface, wall
wetting, B) -> shifting with Taylor correction -> [eddy viscosity] -> predictor V* -> pressure Poisson
equation for the fluid, alternated with the walls' and dummies' Neumann pressure (Eq. 18) -> velocity
correction and drift -> [walls move]. Shifting runs at the start of a step, on that step's fresh
neighbour lists, rather than at the end of the previous one: the same sequence of operations with one
neighbour search a step instead of two. Bracketed stages run only when the case needs them.
"""

from __future__ import annotations

import warnings

import numpy as np
import warp as wp

from ..kernels import boundary, correction, diagnostics, free_surface, geometry, neighbors, ppe, predictor, schedule, shifting
from ..kernels.common import Particles, StepInputs, particles_struct
from ..config import resolve_preconditioner
from ..model import Model, State
from .pressure import PRESSURE_SOLVERS, PPESystem


class ISPHSolver:
    """Advances a State by one step: ``step(state, dt)``. Allocates everything once, here.

    Scratch (device arrays): ``nbr``, ``nbr_count`` neighbour lists (n * max_neighbors,), (n,);
    ``corr`` B_i (n,) mat22; ``div_r`` (n,); ``row_type`` (n_rows,) int32; ``nu_t`` [m^2/s] (n_rows,);
    ``v_star`` [m/s] (n,) vec2; ``dt`` [s] (1,); ``body_force`` [m/s^2] (1,) vec2: gravity plus any
    frame force on the fluid; ``wall_force`` [m/s^2] (1,) vec2: g - wall acceleration, for Eq. 18;
    ``tank`` (3,) vec2: the tank's displacement, velocity, acceleration for the coming step.
    The kernels take them bundled (``kernels/common.py``), each bundle built once here around the
    same arrays: ``nl`` (NeighborList), ``inputs`` (StepInputs: dt, the forces, the tank's offset and
    wall velocity), ``tank_solids`` (correction.Tank); ``particles(state)`` (Particles) once per State.

    Chunks of steps (``begin_chunk``, ``run_steps``, ``chunk_log``): ``step_counter`` (1,) int32, the
    step's index in the chunk; ``tank_schedule`` (boundary.TANK_SLOTS * max_chunk,) vec2, the tank's
    state for each step; ``ppe_log`` (schedule.LOG_SLOTS * max_chunk,) int32, PPE iterations and
    unconverged solves of each step (slots schedule.LOG_*). A step reads and writes device memory
    only: on CUDA it runs as one captured graph (``use_graph``).
    """

    def __init__(self, model: Model, max_chunk: int = 64):
        self.model = model
        m, d = model, model.device
        cs = m.case.solver
        cap = m.params.max_neighbors
        n, nf, rows = m.n, m.n_fluid, m.n_rows
        self.grid_dims = model.grid_dims()
        self.grid = wp.HashGrid(*self.grid_dims, 1, device=d)
        self.grid.reserve(n)
        self.x3 = wp.zeros(n, dtype=wp.vec3, device=d)
        self.nbr = wp.zeros(n * cap, dtype=wp.int32, device=d)
        self.nbr_count = wp.zeros(n, dtype=wp.int32, device=d)
        self.overflow = wp.zeros(1, dtype=wp.int32, device=d)
        self.corr = wp.zeros(n, dtype=wp.mat22, device=d)
        self.div_r = wp.zeros(n, dtype=float, device=d)
        self.row_type = wp.zeros(rows, dtype=wp.int32, device=d)
        self.nu_t = wp.zeros(rows, dtype=float, device=d)
        self.v_star = wp.zeros(n, dtype=wp.vec2, device=d)
        self.x_new = wp.zeros(nf, dtype=wp.vec2, device=d)
        self.dr = wp.zeros(nf, dtype=wp.vec2, device=d)
        self.dv = wp.zeros(nf, dtype=wp.vec2, device=d)
        self.dp = wp.zeros(nf, dtype=float, device=d)
        self.dt = wp.zeros(1, dtype=float, device=d)
        g = wp.vec2(*m.gravity)
        self.body_force = wp.array([g], dtype=wp.vec2, device=d)
        self.wall_force = wp.array([g], dtype=wp.vec2, device=d)
        self.stats = wp.zeros(diagnostics.N_STATS, dtype=float, device=d)  # solver/readback.py
        self.tank_offset = wp.zeros(1, dtype=wp.vec2, device=d)  # tank displacement [m]
        self.tank = wp.zeros(3, dtype=wp.vec2, device=d)  # displacement, velocity, acceleration at t + dt
        self.wall_velocity = wp.zeros(1, dtype=wp.vec2, device=d)  # walls' velocity in the solve frame [m/s]
        self.boundary_x0 = wp.array(model.rest_positions()[m.n_fluid:], dtype=wp.vec2, device=d)
        self.moving = False  # set_tank() switches the motion stages on
        thin = {t.baffle for t in model.thin_plates}
        rects = np.array([r for b, r in enumerate(model.baffle_rectangles) if b not in thin],
                         dtype=np.float32).reshape(-1, 4)
        self.baffles = wp.array(rects, dtype=wp.vec4, device=d)  # solid faces of the baffles [m]
        self.tank_frame = 0
        self.wall_contacts = wp.zeros(correction.N_CONTACTS, dtype=wp.int32, device=d)  # slots CONTACTS_*
        self.nl = m.neighbor_list(self.nbr, self.nbr_count)
        st = self.inputs = StepInputs()
        st.dt, st.body_force, st.wall_force = self.dt, self.body_force, self.wall_force
        st.tank_offset, st.wall_velocity = self.tank_offset, self.wall_velocity
        ts = self.tank_solids = correction.Tank()
        ts.length, ts.lid, ts.baffles, ts.plates = m.tank_length, m.tank_lid, self.baffles, m.thin_plate_array
        self._particles = None  # (state, its Particles)
        self.system = PPESystem(m, self.nl)
        self.preconditioner = resolve_preconditioner(cs.preconditioner, nf, d.is_cuda)
        self.pressure = PRESSURE_SOLVERS[cs.pressure](
            self.system, cs.tolerance, cs.max_iterations, omega=cs.jacobi_omega, preconditioner=self.preconditioner
        )
        self.sps = cs.turbulence == "sps"
        self.shift = cs.shifting > 0.0
        self.surface_depth = cs.surface_pressure == "depth"
        self.collide = cs.collision_distance > 0.0
        self.clamp = cs.clamp_pressure
        self.v_collided = wp.zeros(nf if self.collide else 0, dtype=wp.vec2, device=d)
        self._views = None
        self.wall_iterations = cs.wall_iterations
        self.wall_iteration_tolerance = cs.wall_iteration_tolerance or None  # the solves before the last
        self.pressure_iterations = 0
        self.pressure_converged = True
        self.max_chunk = max_chunk
        self.step_counter = wp.zeros(1, dtype=wp.int32, device=d)
        self.tank_schedule = wp.zeros(boundary.TANK_SLOTS * max_chunk, dtype=wp.vec2, device=d)
        self.ppe_log = wp.zeros(schedule.LOG_SLOTS * max_chunk, dtype=wp.int32, device=d)
        self._tank_host = (0.0, 0.0, 0.0)
        self._chunk_dt = 0.0
        self.use_graph = d.is_cuda and wp.is_conditional_graph_supported()
        self._graph = None  # (state, captured step)
        # the density term's target, each fluid particle's kernel sum in the initial layout [-]
        self.kernel_sum_ref = wp.full(nf, m.params.kernel_sum_rest, dtype=float, device=d)
        if m.params.density_rate > 0.0:
            self._reference_kernel_sums()

    def _reference_kernel_sums(self) -> None:
        """kernel_sum_ref from the model's initial layout (a scratch state: restarts get the same)."""
        m, s = self.model, self.model.state()
        self.find_neighbors(s)
        self.compute_geometry(s)
        self._launch(ppe.reference_kernel_sums, m.n_fluid, [self.particles(s), self.nl, m.params],
                     [self.kernel_sum_ref])

    def _launch(self, kernel, dim, inputs, outputs=()):
        if dim > 0:
            wp.launch(kernel, dim=dim, inputs=inputs, outputs=list(outputs), device=self.model.device)

    def particles(self, s: State) -> Particles:
        """The Particles of state s (its x, v, p; the model's kinds and dummies' walls; this solver's
        row types and B), built at the first use for s and kept while s holds the same arrays."""
        c = self._particles
        if c is None or c[0] is not s or c[1].x is not s.x or c[1].v is not s.v or c[1].p is not s.p:
            m = self.model
            c = self._particles = (s, particles_struct(s.x, s.v, s.p, m.kind, self.row_type, m.dummy_wall, self.corr))
        return c[1]

    # -- stages, in the order of the step ----------------------------------------------------
    def build_grid(self, s: State):
        """Hash grid of all particles at the positions of s (cell width = support radius)."""
        m = self.model
        self._launch(neighbors.copy_to_grid_points, m.n, [s.x], [self.x3])
        self.grid.build(self.x3, m.h)

    def find_neighbors(self, s: State):
        m = self.model
        self.build_grid(s)
        if m.thin_plates:  # each side of a thin plate sees its own walls only
            self._launch(
                neighbors.find_neighbors_sided,
                m.n,
                [self.grid.id, self.x3, m.side_tag, m.thin_plate_array, self.tank_offset, m.params],
                [self.nl, self.overflow],
            )
            return
        self._launch(neighbors.find_neighbors, m.n, [self.grid.id, self.x3, m.params], [self.nl, self.overflow])

    def compute_geometry(self, s: State):
        """Free surface (div r), submerged walls, then B over the neighbours that are not air."""
        m, nl = self.model, self.nl
        self._launch(geometry.detect_free_surface, m.n_fluid, [s.x, nl, m.params], [self.div_r, self.row_type])
        self._launch(
            geometry.classify_walls, m.n_wall, [s.x, m.kind, m.wall_normal, m.wall_wet, nl, self.inputs, m.params],
            [self.row_type],
        )
        self._launch(geometry.compute_correction, m.n, [self.particles(s), nl, m.params], [self.corr])

    def shift_particles(self, s: State):
        m = self.model
        self._launch(shifting.compute_shift, m.n_fluid, [self.particles(s), self.nl, self.inputs, m.params],
                     [self.dr, self.dv, self.dp])
        self._launch(shifting.apply_shift, m.n_fluid, [self.dr, self.dv, self.dp], [s.x, s.v, s.p])

    def predict(self, s: State):
        m, pa, nl = self.model, self.particles(s), self.nl
        if self.sps:
            self._launch(predictor.compute_eddy_viscosity, m.n_fluid, [pa, nl, m.params], [self.nu_t])
        self._launch(predictor.predict_velocity, m.n_fluid, [pa, self.nu_t, nl, self.inputs, m.params], [self.v_star])
        self._launch(boundary.wall_intermediate_velocity, m.n_wall, [pa, m.wall_normal, nl, self.inputs, m.params],
                     [self.v_star])
        self._launch(boundary.dummy_intermediate_velocity, m.n_dummy, [m.dummy_wall, m.params], [self.v_star])

    def solve_pressure(self, s: State):
        """Alternate the PPE solve for the fluid with the wall update from the fluid (Neumann), so
        that walls and dummies follow the fluid within the step; ``ppe_log`` sums their iterations."""
        m = self.model
        p_fluid = self._fluid_pressure(s)
        self._launch(boundary.zero_known_rows, m.n_fluid, [self.row_type], [p_fluid])
        self.update_surface_pressure(s)
        last = self.wall_iterations - 1
        for it in range(self.wall_iterations):
            if it == 0:
                self.assemble_pressure(s)
                self.pressure.prepare(s.x, self.row_type)
            else:  # the operator is the same for every wall iteration: only the walls' part of b changes
                self.add_known_pressures(s)
            self.pressure.start(p_fluid, self.wall_iteration_tolerance if it < last else None)
            if self.clamp:
                self._launch(boundary.clamp_negative_pressure, m.n_fluid, [], [p_fluid])
            self.pressure.record(self.step_counter, self.ppe_log)
            self.update_surface_pressure(s)  # the solve leaves its known rows at 0
            self.update_boundary_pressure(s)

    def update_surface_pressure(self, s: State):
        """Free-surface particles: the effective gravity's hydrostatic p at half a spacing under the
        surface (free_surface.surface_pressure); with ``surface_pressure = "zero"`` they stay at p = 0.
        A solve writes 0 on its known rows: set before the first assembly and again after each solve."""
        if not self.surface_depth:
            return
        m = self.model
        self._launch(free_surface.surface_pressure, m.n_fluid, [self.row_type, self.wall_force, m.params], [s.p])

    def assemble_pressure(self, s: State):
        """The PPE for the fluid with the walls' current pressure (system: weights, diag, rhs)."""
        m = self.model
        self._launch(ppe.assemble_ppe, m.n_fluid,
                     [self.particles(s), self.nl, self.v_star, self.inputs, self.kernel_sum_ref, m.params],
                     [self.system.arrays])
        self.add_known_pressures(s)

    def add_known_pressures(self, s: State):
        """b = the assembled base plus the walls' and dummies' current pressures (after a wall update)."""
        self._launch(ppe.add_known_pressures, self.model.n_fluid, [self.nl, s.p], [self.system.arrays])

    def correct(self, s: State):
        m, pa, nl, st = self.model, self.particles(s), self.nl, self.inputs
        self._launch(correction.correct_and_drift, m.n_fluid, [pa, nl, self.v_star, st, m.params], [s.v, self.x_new])
        if self.collide:
            self._launch(correction.collide_and_drift, m.n_fluid, [pa, nl, st, m.params],
                         [self.v_collided, self.x_new])
            wp.copy(s.v, self.v_collided, count=m.n_fluid)
        self._launch(correction.keep_inside_tank, m.n_fluid, [self.row_type, st, self.tank_solids, m.params],
                     [self.x_new, s.v, self.wall_contacts])
        if m.thin_plates:
            self._launch(correction.keep_off_thin_plates, m.n_fluid,
                         [s.x, self.row_type, st, self.tank_solids, m.params], [self.x_new, s.v, self.wall_contacts])
        wp.copy(s.x, self.x_new, count=m.n_fluid)

    def update_boundary_pressure(self, s: State):
        """Submerged walls from the fluid (air walls: 0), then every dummy from its wall (Eq. 18)."""
        m = self.model
        self._launch(boundary.extrapolate_wall_pressure, m.n_wall, [self.particles(s), self.nl, self.inputs, m.params],
                     [s.p])
        self._launch(boundary.update_dummy_pressure, m.n_dummy, [s.x, m.dummy_wall, self.wall_force, m.params], [s.p])

    def set_tank(self, x: float, v: float, a: float, frame: str = "inertial") -> None:
        """Tank displacement [m], velocity [m/s] and acceleration [m/s^2] for the coming step (at t + dt).

        Never called for a tank at rest: then the motion stages cost nothing.
        """
        self.moving = True
        self.tank_frame = 1 if frame == "tank" else 0
        self._tank_host = (x, v, a)
        self.tank.assign(np.array([[x, 0.0], [v, 0.0], [a, 0.0]], dtype=np.float32))

    def apply_tank_motion(self, s: State):
        m = self.model
        self._launch(boundary.apply_tank_motion, m.n - m.n_fluid,
                     [self.tank, wp.vec2(*m.gravity), self.tank_frame, m.params], [s.v, self.inputs])

    def move_boundary(self, s: State):
        m = self.model
        self._launch(boundary.move_boundary, m.n - m.n_fluid, [self.boundary_x0, self.tank_offset, m.params], [s.x])

    # -- chunks of steps: inputs written once, log read once, steps free of host reads ---------
    def begin_chunk(self, dt: float, tank_states=None) -> None:
        """Inputs of the coming steps: dt [s] for all of them; tank_states, one (x, v, a) a step
        (the tank at the end of that step, see set_tank), for a moving tank. Host writes, before
        the steps; zeroes the step counter and the PPE log."""
        self._chunk_dt = dt
        self.dt.fill_(dt)
        self.step_counter.zero_()
        self.ppe_log.zero_()
        if self.moving and tank_states is not None:
            if len(tank_states) > self.max_chunk:
                raise ValueError(f"{len(tank_states)} steps in a chunk, at most {self.max_chunk}")
            rows = np.zeros((boundary.TANK_SLOTS * self.max_chunk, 2), dtype=np.float32)
            rows[: boundary.TANK_SLOTS * len(tank_states), 0] = np.asarray(tank_states, dtype=np.float32).reshape(-1)
            self.tank_schedule.assign(rows)

    def run_steps(self, s: State, n: int) -> None:
        """n steps of the chunk begun by begin_chunk (n <= max_chunk): the captured step replayed n
        times on CUDA, the plain step on the CPU. s.t and s.step advance on the host."""
        if n > self.max_chunk:
            raise ValueError(f"{n} steps in a chunk, at most {self.max_chunk}")
        graph = self._captured_step(s) if self.use_graph else None
        for _ in range(n):
            if graph is not None:
                wp.capture_launch(graph)
            else:
                self.device_step(s)
            s.t += self._chunk_dt
            s.step += 1

    def chunk_log(self, n: int) -> tuple[list[int], list[bool]]:
        """PPE iterations (summed over the wall iterations) and convergence of each of the chunk's
        first n steps (one host read: between chunks)."""
        log = self.ppe_log.numpy()[: schedule.LOG_SLOTS * n].reshape(n, schedule.LOG_SLOTS)
        its, unconverged = log[:, schedule.LOG_ITERATIONS], log[:, schedule.LOG_UNCONVERGED]
        return [int(k) for k in its], [bool(u == 0) for u in unconverged]

    def _captured_step(self, s: State):
        """The step as a CUDA graph (captured at the first use, for this state's arrays); None, and
        the plain path from then on, where the capture fails."""
        if self._graph is None or self._graph[0] is not s:
            try:
                with wp.ScopedCapture(device=self.model.device) as capture:
                    self.device_step(s)
            except Exception as err:  # noqa: BLE001 - a driver without conditional nodes, say
                warnings.warn(f"warpsph: CUDA graph capture of the step failed ({err}); running it uncaptured")
                self.use_graph = False
                return None
            # a capture records the launches without running them: the state is as it was
            self._graph = (s, capture.graph)
        return self._graph[1]

    def step(self, s: State, dt: float) -> None:
        """Advance s by dt [s] in place: a chunk of one step (the tank as set_tank left it), then
        ``pressure_iterations`` and ``pressure_converged`` from its log (one host read)."""
        self.begin_chunk(dt, [self._tank_host])
        self.run_steps(s, 1)
        its, ok = self.chunk_log(1)
        self.pressure_iterations, self.pressure_converged = its[0], ok[0]

    def device_step(self, s: State) -> None:
        """One step on the device (t on the host aside): launches only, no host reads or writes, so
        that it can be captured. Inputs: dt, step_counter, tank_schedule (begin_chunk)."""
        if self.moving:
            self._launch(schedule.select_tank_state, 1, [self.step_counter, self.tank_schedule], [self.tank])
            self.apply_tank_motion(s)
        self.find_neighbors(s)
        self.compute_geometry(s)
        if self.shift:
            self.shift_particles(s)
        self.predict(s)
        self.solve_pressure(s)
        self.correct(s)
        if self.moving:
            self.move_boundary(s)
        self._launch(schedule.next_step, 1, [], [self.step_counter])

    def prepare(self, s: State) -> None:
        """Make a fresh state consistent before the first step: neighbours, flags, wall pressures."""
        self.find_neighbors(s)
        self.compute_geometry(s)
        self.update_surface_pressure(s)
        self.update_boundary_pressure(s)

    def _fluid_pressure(self, s: State):
        if self._views is None or self._views[0] is not s.p:
            self._views = (s.p, s.p[: self.model.n_fluid])
        return self._views[1]
