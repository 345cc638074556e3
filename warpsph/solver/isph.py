"""The improved ISPH time step (Shamsoddini 2018), one stage per kernel launch.

Per step, as in the paper: [tank motion] -> neighbours -> geometry (div r and free surface, wall
wetting, B) -> shifting with Taylor correction -> [eddy viscosity] -> predictor V* -> pressure Poisson
equation for the fluid, alternated with the walls' and dummies' Neumann pressure (Eq. 18) -> velocity
correction and drift -> [walls move]. Shifting runs at the start of a step, on that step's fresh
neighbour lists, rather than at the end of the previous one: the same sequence of operations with one
neighbour search a step instead of two. Bracketed stages run only when the case needs them.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..kernels import boundary, correction, diagnostics, free_surface, geometry, neighbors, ppe, predictor, schedule, shifting
from ..kernels.common import Particles, StepInputs, particles_struct
from ..control import Control
from ..model import Model, State
from .pressure import PRESSURE_SOLVERS, PPESystem


class ISPHSolver:
    """Advances a State by one step: ``step(state_in, state_out, control)`` (newton's form; the
    Model static, the State what changes, the Control the per-step inputs, ``warpsph/control.py``).
    Allocates everything once, here; chunks of steps and the captured graph are the driver's
    (``stepper.Stepper``).

    Scratch (device arrays): ``nbr``, ``nbr_count`` neighbour lists (n * max_neighbors,), (n,);
    ``corr`` B_i (n,) mat22; ``div_r`` (n,); ``row_type`` (n_rows,) int32; ``nu_t`` [m^2/s] (n_rows,);
    ``v_star`` [m/s] (n,) vec2; ``body_force`` [m/s^2] (1,) vec2: gravity plus any frame force on the
    fluid; ``wall_force`` [m/s^2] (1,) vec2: g - wall acceleration, for Eq. 18. ``dt`` is the
    Control's. The kernels take them bundled (``kernels/common.py``), each bundle built once here
    around the same arrays: ``nl`` (NeighborList), ``inputs`` (StepInputs: dt, the forces, the tank's
    offset and wall velocity), ``tank_solids`` (correction.Tank); ``particles(state)`` (Particles)
    once per State. A step reads and writes device memory only.
    """

    def __init__(self, model: Model, control: Control | None = None):
        self.model = model
        m, d = model, model.device
        self.control = control if control is not None else Control(d)
        ctl = self.control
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
        self.wet = wp.ones(m.n_rows, dtype=float, device=d)  # walls: the share of their volume the fluid sees
        self.div_r = wp.zeros(n, dtype=float, device=d)
        self.nu_t = wp.zeros(rows, dtype=float, device=d)
        self.v_star = wp.zeros(n, dtype=wp.vec2, device=d)
        self.x_new = wp.zeros(nf, dtype=wp.vec2, device=d)
        self.dr = wp.zeros(nf, dtype=wp.vec2, device=d)
        self.dv = wp.zeros(nf, dtype=wp.vec2, device=d)
        self.dp = wp.zeros(nf, dtype=float, device=d)
        sh = self.shift_arrays = shifting.Shift()  # the three above, the kernels' argument
        sh.dr, sh.dv, sh.dp = self.dr, self.dv, self.dp
        self.dt = ctl.dt  # the Control's: [s], (1,)
        g = wp.vec2(*m.gravity)
        self.body_force = wp.array([g], dtype=wp.vec2, device=d)
        self.volume_error = wp.zeros(1, dtype=float, device=d)  # written between chunks (Simulation)
        # the time the leftover divergence is removed over [s]: the case's `divergence_relaxation_time`
        # until Simulation writes the chunk's (bounded by `divergence_relaxation_cfl`) between chunks
        self.divergence_time = wp.array([cs.divergence_relaxation_time], dtype=float, device=d)
        self.stats = wp.zeros(diagnostics.N_STATS, dtype=float, device=d)  # solver/readback.py
        self.boundary_x0 = wp.array(model.rest_positions()[m.n_fluid:], dtype=wp.vec2, device=d)
        thin = {t.baffle for t in model.thin_plates}
        rects = np.array([r for b, r in enumerate(model.baffle_rectangles) if b not in thin],
                         dtype=np.float32).reshape(-1, 4)
        self.baffles = wp.array(rects, dtype=wp.vec4, device=d)  # solid faces of the baffles [m]
        # each pair's share of sight past thin plates (only with them: neighbors.sight_share)
        self.nbr_sight = wp.zeros(n * cap, dtype=float, device=d) if m.thin_plates else None
        self.nl = m.neighbor_list(self.nbr, self.nbr_count, self.nbr_sight)
        ts = self.tank_solids = correction.Tank()
        ts.length, ts.lid, ts.baffles, ts.plates = m.face_length, m.face_lid, self.baffles, m.thin_plate_array
        self._bundles = None  # (state, its Particles, its StepInputs, its correction.Backstop)
        self.system = PPESystem(m, self.nl)
        self.preconditioner = m.preconditioner  # resolved once, by the Model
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

    def _bundle(self, s: State):
        """The Particles, StepInputs and Backstop of state s, built at the first use for s and kept while s
        holds the same arrays (a captured step keeps the arrays it was captured with)."""
        c = self._bundles
        if c is None or c[0] is not s or c[1].x is not s.x or c[1].v is not s.v or c[1].p is not s.p:
            m = self.model
            st = StepInputs()
            st.dt, st.body_force, st.wall_force = self.dt, self.body_force, s.wall_force
            st.tank_offset, st.wall_velocity = s.tank_offset, s.wall_velocity
            st.volume_error, st.divergence_time = self.volume_error, self.divergence_time
            pa = particles_struct(s.x, s.v, s.p, m.kind, s.row_type, m.dummy_wall, self.corr, self.wet)
            fix = correction.Backstop()
            fix.x_new, fix.v, fix.row_type, fix.contacts = self.x_new, s.v, s.row_type, s.wall_contacts
            fix.removed, fix.mass = s.removed_energy, float(m.params.rho * m.dx * m.dx)
            c = self._bundles = (s, pa, st, fix)
        return c

    def particles(self, s: State) -> Particles:
        """The Particles of state s (its x, v, p and row types; the model's kinds and dummies' walls;
        this solver's B)."""
        return self._bundle(s)[1]

    def inputs(self, s: State) -> StepInputs:
        """The StepInputs of state s (the Control's dt, this solver's body force, s's tank offset,
        wall velocity and effective gravity)."""
        return self._bundle(s)[2]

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
                [self.grid.id, self.x3, m.side_tag, m.thin_plate_array, s.tank_offset, m.params],
                [self.nl, self.overflow],
            )
            return
        self._launch(neighbors.find_neighbors, m.n, [self.grid.id, self.x3, m.params], [self.nl, self.overflow])

    def compute_geometry(self, s: State):
        """Free surface (div r), submerged walls, then B over the neighbours that are not air."""
        m, nl = self.model, self.nl
        self._launch(geometry.detect_free_surface, m.n_fluid, [s.x, nl, m.params], [self.div_r, s.row_type])
        self._launch(
            geometry.classify_walls, m.n_wall, [s.x, m.kind, m.wall_normal, m.wall_wet, nl, self.inputs(s), m.params],
            [s.row_type, self.wet],
        )
        self._launch(geometry.compute_correction, m.n, [self.particles(s), nl, m.params], [self.corr])

    def shift_particles(self, s: State):
        m = self.model
        self._launch(shifting.compute_shift, m.n_fluid, [self.particles(s), self.nl, self.inputs(s), m.params],
                     [self.shift_arrays])
        self._launch(shifting.apply_shift, m.n_fluid, [self.shift_arrays], [s.x, s.v, s.p])
        # B at the shifted positions: every later sum of the step (predictor, PPE, correction) runs
        # over them, and B built before the shift leaves the gradient of a linear field inexact by
        # about the shift over the spacing (tests/test_operators.py)
        self._launch(geometry.compute_correction, m.n, [self.particles(s), self.nl, m.params], [self.corr])

    def predict(self, s: State):
        m, pa, nl = self.model, self.particles(s), self.nl
        if self.sps:
            self._launch(predictor.compute_eddy_viscosity, m.n_fluid, [pa, nl, m.params], [self.nu_t])
        self._launch(predictor.predict_velocity, m.n_fluid, [pa, self.nu_t, nl, self.inputs(s), m.params], [self.v_star])
        self._launch(boundary.wall_intermediate_velocity, m.n_wall, [pa, m.wall_normal, nl, self.inputs(s), m.params],
                     [self.v_star])
        self._launch(boundary.dummy_intermediate_velocity, m.n_dummy, [m.dummy_wall, m.params], [self.v_star])

    def solve_pressure(self, s: State):
        """Alternate the PPE solve for the fluid with the wall update from the fluid (Neumann), so
        that walls and dummies follow the fluid within the step; ``ppe_log`` sums their iterations."""
        m = self.model
        p_fluid = self._fluid_pressure(s)
        self._launch(boundary.zero_known_rows, m.n_fluid, [s.row_type], [p_fluid])
        self.update_surface_pressure(s)
        last = self.wall_iterations - 1
        for it in range(self.wall_iterations):
            if it == 0:
                self.assemble_pressure(s)
                self.pressure.prepare(s.x, s.row_type)
            else:  # the operator is the same for every wall iteration: only the walls' part of b changes
                self.add_known_pressures(s)
            self.pressure.start(p_fluid, self.wall_iteration_tolerance if it < last else None)
            if self.clamp:
                self._launch(boundary.clamp_negative_pressure, m.n_fluid, [], [p_fluid])
            self.pressure.record(self.control.step, self.control.ppe_log)
            self.update_surface_pressure(s)  # the solve leaves its known rows at 0
            self.update_boundary_pressure(s)

    def update_surface_pressure(self, s: State):
        """Free-surface particles: the effective gravity's hydrostatic p at half a spacing under the
        surface (free_surface.surface_pressure); with ``surface_pressure = "zero"`` they stay at p = 0.
        A solve writes 0 on its known rows: set before the first assembly and again after each solve."""
        if not self.surface_depth:
            return
        m = self.model
        self._launch(free_surface.surface_pressure, m.n_fluid, [s.row_type, s.wall_force, m.params], [s.p])

    def assemble_pressure(self, s: State):
        """The PPE for the fluid with the walls' current pressure (system: weights, diag, rhs)."""
        m = self.model
        self._launch(ppe.assemble_ppe, m.n_fluid,
                     [self.particles(s), self.nl, self.v_star, self.inputs(s), self.kernel_sum_ref, m.params],
                     [self.system.arrays])
        self.add_known_pressures(s)

    def add_known_pressures(self, s: State):
        """b = the assembled base plus the walls' and dummies' current pressures (after a wall update)."""
        self._launch(ppe.add_known_pressures, self.model.n_fluid, [self.nl, s.p], [self.system.arrays])

    def correct(self, s: State):
        m, pa, nl, st = self.model, self.particles(s), self.nl, self.inputs(s)
        self._launch(correction.correct_and_drift, m.n_fluid, [pa, nl, self.v_star, st, m.params], [s.v, self.x_new])
        fix = self._bundle(s)[3]  # x_new, s.v, s.row_type, s.wall_contacts, s.removed_energy
        if self.collide:
            self._launch(correction.collide_and_drift, m.n_fluid, [pa, nl, st, m.params],
                         [self.v_collided, self.x_new, fix])
            wp.copy(s.v, self.v_collided, count=m.n_fluid)
        self._launch(correction.keep_inside_tank, m.n_fluid, [st, self.tank_solids, m.params], [fix])
        if m.thin_plates:
            self._launch(correction.keep_off_thin_plates, m.n_fluid, [s.x, st, self.tank_solids, m.params], [fix])
        wp.copy(s.x, self.x_new, count=m.n_fluid)

    def update_boundary_pressure(self, s: State):
        """Submerged walls from the fluid (air walls: 0), then every dummy from its wall (Eq. 18)."""
        m = self.model
        self._launch(boundary.extrapolate_wall_pressure, m.n_wall, [self.particles(s), self.nl, self.inputs(s), m.params],
                     [s.p])
        self._launch(boundary.update_dummy_pressure, m.n_dummy, [s.x, m.dummy_wall, self.inputs(s), m.params], [s.p])

    def apply_tank_motion(self, s: State):
        m = self.model
        c = self.control
        self._launch(boundary.apply_tank_motion, m.n - m.n_fluid,
                     [c.tank, wp.vec2(*m.gravity), c.tank_frame, m.params], [s.v, self.inputs(s)])

    def move_boundary(self, s: State):
        m = self.model
        self._launch(boundary.move_boundary, m.n - m.n_fluid, [self.boundary_x0, s.tank_offset, m.params], [s.x])

    # -- the step -------------------------------------------------------------------------------
    def step(self, state_in: State, state_out: State, control: Control) -> None:
        """One step from state_in to state_out (the same State: in place) with control's inputs (dt,
        the tank's schedule, the step's index; ``stepper.Stepper`` writes them a chunk at a time):
        launches only, no host reads or writes, so that it can be captured. t and the step count
        are the driver's (on the host)."""
        if control is not self.control:
            raise ValueError("a solver steps with the Control it was built with (its arrays are bound at setup)")
        s = state_out
        if state_out is not state_in:
            for a in ("x", "v", "p"):
                wp.copy(getattr(state_out, a), getattr(state_in, a))
        if control.moving:
            self._launch(schedule.select_tank_state, 1, [control.step, control.tank_schedule], [control.tank])
            self.apply_tank_motion(s)
        self.find_neighbors(s)
        self.compute_geometry(s)
        if self.shift:
            self.shift_particles(s)
        self.predict(s)
        self.solve_pressure(s)
        self.correct(s)
        if control.moving:
            self.move_boundary(s)
        self._launch(schedule.next_step, 1, [], [control.step])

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
