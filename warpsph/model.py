"""Model (static data of a simulation) and State (what changes every step), newton-style."""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .builder import BAFFLE0, ParticleSet, baffle_rectangles, lattice_cells, snapped
from .kernels.common import NeighborList, SPHParams
from .kernels.correction import N_CONTACTS, N_REMOVED
from .schema import resolve_preconditioner
from .kernels.neighbors import ThinPlate


class State:
    """Evolving data of a simulation, newton-style: what a step reads and writes besides the Model's
    constants and the Control's inputs; a checkpoint is a State plus the driver's counters.

    Attributes (particles ordered [fluid | wall | dummy]):
        x: positions [m], shape (n,), vec2.
        v: velocities [m/s], shape (n,), vec2 (walls and dummies move with the tank).
        p: gauge pressure [Pa], shape (n,) (the next pressure solve's warm start).
        row_type: each fluid and wall particle's row in the pressure equation of the last step
            (kernels.common.ROW_*: unknown, free surface, wall above the surface), shape (n_rows,), int32.
        tank_offset: the tank's displacement [m] in the solve frame, shape (1,), vec2.
        wall_velocity: the walls' velocity [m/s] in the solve frame, shape (1,), vec2.
        wall_force: g - the walls' acceleration [m/s^2] (Eq. 18's effective gravity), shape (1,), vec2.
        wall_contacts: the wall backstop's and the collisions' counters since the start (slots
            correction.CONTACTS_*), int32.
        removed_energy: the kinetic energy the backstop and the collisions took out since the start
            [J/m, per unit depth] (slots correction.REMOVED_*), float64.
        t: simulated time [s] (host float; kernels read the Control's dt).
        step: steps taken.
    """

    def __init__(self, x: np.ndarray, p: np.ndarray, device, n_rows: int | None = None,
                 gravity: tuple[float, float] = (0.0, 0.0)):
        self.x = wp.array(x.astype(np.float32), dtype=wp.vec2, device=device)
        self.v = wp.zeros(len(x), dtype=wp.vec2, device=device)
        self.p = wp.array(p.astype(np.float32), dtype=float, device=device)
        self.row_type = wp.zeros(len(x) if n_rows is None else n_rows, dtype=wp.int32, device=device)
        self.tank_offset = wp.zeros(1, dtype=wp.vec2, device=device)
        self.wall_velocity = wp.zeros(1, dtype=wp.vec2, device=device)
        self.wall_force = wp.array([wp.vec2(*gravity)], dtype=wp.vec2, device=device)
        self.wall_contacts = wp.zeros(N_CONTACTS, dtype=wp.int32, device=device)
        self.removed_energy = wp.zeros(N_REMOVED, dtype=wp.float64, device=device)
        self.t = 0.0
        self.step = 0

    def numpy(self) -> dict:
        """Host copies of x, v, p (a device sync: call between steps, never inside one)."""
        return {"x": self.x.numpy(), "v": self.v.numpy(), "p": self.p.numpy()}


class Model:
    """Static description: particle counts and kinds, wall pairing, kernel parameters, tank.

    Attributes:
        params: SPHParams passed to every kernel.
        kind: particle kind (FLUID 0, WALL 1, DUMMY 2), shape (n,), int32.
        dummy_wall: wall particle of each dummy, shape (n_dummy,), int32.
        wall_normal: unit normal of each wall particle into the fluid, shape (n_wall,), vec2.
        wall_face: wetted faces of each wall particle, area vector per unit depth [m] into the fluid,
            shape (n_wall,), vec2 (force probes).
        wall_group: wall group of each wall particle (builder.TANK_LEFT .. TANK_LID, BAFFLE0 + b),
            shape (n_wall,), int32; n_wall_groups = 4 + number of baffles.
        side_tag: 0, or 1 + 2 k + s for the walls and dummies of side s of thin plate k, shape (n,),
            int32; thin_plates: the builder.ThinPlate list, thin_plate_array the same on the device
            (kernels.neighbors.ThinPlate); wall_wet: 1 for a thin plate's wall past its free end
            (geometry.classify_walls), shape (n_wall,), int32.
        gravity: (gx, gy) [m/s^2].
        preconditioner: CG's preconditioner, "jacobi" (the diagonal) or "multigrid", resolved from the
            case's ("auto": by the fluid's size and the device).
    """

    def __init__(self, case, particles: ParticleSet, device):
        self.case = case
        self.device = wp.get_device(device)
        self.n_fluid = particles.n_fluid
        self.n_wall = particles.n_wall
        self.n_dummy = particles.n_dummy
        self.n = particles.n
        self.n_rows = self.n_fluid + self.n_wall
        self.dummy_rows = particles.dummy_rows
        self.dx = case.particles.spacing
        self.h = case.particles.support_ratio * self.dx
        self.tank_length = case.tank.length
        self.tank_height = case.tank.height
        self.tank_lid = case.tank.height if getattr(case.tank, "closed", False) else 1.0e30  # [m]
        # where the solids' faces stand: the lattice holds whole spacings (builder.build_particles
        # rounds the tank to them), so a tank of 1.8215 m at 10.85 mm has its right wall's face at
        # 168 dx = 1.8228 m; the backstop and the spring keep the fluid off these faces, not off the
        # nominal ones (measured: the nominal face put the last column 0.38 dx off it, inside the
        # spring's reach from the first step and within the clip's at rest) [m]
        nx, ny = lattice_cells(case)
        self.face_length = nx * self.dx
        self.face_lid = ny * self.dx if getattr(case.tank, "closed", False) else 1.0e30
        self.gravity = tuple(case.fluid_properties.gravity)
        self.density = case.fluid_properties.density
        self.kind = wp.array(particles.kind, dtype=wp.int32, device=self.device)
        self.kind_host = particles.kind
        # baffle faces as the lattice builds them (cells whose centres lie inside, so +- dx/2)
        self.baffle_rectangles = [snapped(r, self.dx) for r in baffle_rectangles(case)]
        # thin plates (builder.ThinPlate): each side its own walls; side_tag of every particle
        self.thin_plates = list(particles.thin or [])
        tags = particles.side_tag if particles.side_tag is not None else np.zeros(particles.n, np.int32)
        self.side_tag = wp.array(tags.astype(np.int32), dtype=wp.int32, device=self.device)
        wet = particles.wall_wet if particles.wall_wet is not None else np.zeros(particles.n_wall, np.int32)
        self.wall_wet = wp.array(wet.astype(np.int32), dtype=wp.int32, device=self.device)
        self.thin_plate_array = wp.array([_thin_plate(t) for t in self.thin_plates], dtype=ThinPlate,
                                         device=self.device)
        self.dummy_wall = wp.array(particles.dummy_wall, dtype=wp.int32, device=self.device)
        self.wall_normal = wp.array(particles.wall_normal.astype(np.float32), dtype=wp.vec2, device=self.device)
        self.wall_face = wp.array(particles.wall_face.astype(np.float32), dtype=wp.vec2, device=self.device)
        self.wall_group = wp.array(particles.wall_group, dtype=wp.int32, device=self.device)
        self.n_wall_groups = BAFFLE0 + len(self.baffle_rectangles)
        self._initial = particles

        s = case.solver
        prm = SPHParams()
        prm.h = self.h
        prm.dx = self.dx
        prm.vol = self.dx * self.dx
        prm.rho = self.density
        prm.nu = case.fluid_properties.viscosity
        prm.cs_dx_sq = (s.smagorinsky_constant * self.dx) ** 2
        prm.w0 = 7.0 / (math.pi * self.h * self.h)
        prm.fs_threshold = s.free_surface_threshold
        prm.shift_fickian = {"paper": 0, "fickian": 1, "velocity": 2, "rate": 3, "default_step": 4}[s.shifting_model]
        prm.shift_eps = s.shifting * {0: 1.0, 1: self.h * self.h, 2: self.h, 3: self.h * self.h, 4: self.h * self.h}[prm.shift_fickian]
        prm.max_shift = s.max_shift * self.dx
        prm.kernel_correction = 1 if s.kernel_correction else 0
        prm.correction_floor = s.correction_floor
        prm.symmetric_laplacian = 1 if s.pressure == "cg" else 0
        prm.divergence_relaxation = s.divergence_relaxation
        prm.density_rate = 1.0 / s.density_relaxation_time if s.density_relaxation_time > 0 else 0.0
        prm.volume_rate = 1.0 / s.volume_relaxation_time if s.volume_relaxation_time > 0 else 0.0
        prm.wall_damping = s.wall_damping
        prm.wall_damping_distance = s.wall_damping_distance * self.dx
        prm.kernel_sum_rest = lattice_kernel_sum(case.particles.support_ratio)
        prm.collision_distance = s.collision_distance * self.dx
        prm.collision_restitution = s.collision_restitution
        prm.wall_clip = s.wall_clip_distance * self.dx
        prm.wall_spring = s.wall_spring_frequency**2
        prm.wall_spring_reach = s.wall_spring_distance * self.dx
        prm.wall_spring_damping = 2.0 * s.wall_spring_damping * s.wall_spring_frequency
        prm.wet_band = s.wall_wet_band
        prm.n_fluid = self.n_fluid
        prm.n_rows = self.n_rows
        prm.max_neighbors = cap = case.particles.max_neighbors
        layout = case.particles.neighbor_layout
        if layout == "auto":
            layout = "slot" if self.device.is_cuda else "particle"
        self.neighbor_layout = layout
        if layout == "slot":  # slot k of every particle together: coalesced reads across threads
            self.neighbor_strides = (1, self.n, self.n_fluid)
        else:  # each particle's list contiguous
            self.neighbor_strides = (cap, 1, 1)
        self.params = prm
        # CG's preconditioner, resolved once: "auto" by the fluid's size and the device (schema.resolve_preconditioner)
        self.preconditioner = resolve_preconditioner(case.solver.preconditioner, self.n_fluid, self.device.is_cuda)

    def neighbor_list(self, index, count, sight=None) -> NeighborList:
        """The NeighborList around index (n * max_neighbors,) and count (n,), int32, in this model's
        layout (row, slot and PPE-weight strides: ``neighbor_strides``); sight: the pairs' shares of
        sight past thin plates, float (n * max_neighbors,), or None (a tank without them: a
        one-element array, never read)."""
        nl = NeighborList()
        nl.index, nl.count = index, count
        nl.sighted = 0 if sight is None else 1
        nl.sight = sight if sight is not None else wp.zeros(1, dtype=float, device=self.device)
        nl.row_stride, nl.slot_stride, nl.weight_slot_stride = self.neighbor_strides
        return nl

    def rest_positions(self) -> np.ndarray:
        """Initial positions [m], shape (n, 2) (walls and dummies: the tank at rest)."""
        return self._initial.x.astype(np.float32)

    def reach(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower-left and upper-right corners [m] of where particles can be in the solve frame: the
        particles at rest, widened sideways by the tank's travel when the walls move (a sine's
        amplitude; a table's motion: up to the tank length)."""
        mo = self.case.motion
        x = self.rest_positions()
        travel = 0.0
        if mo.kind != "none" and mo.frame == "inertial":
            travel = mo.amplitude if mo.kind == "sine" else self.tank_length
        pad = np.array([travel, 0.0])
        return x.min(axis=0) - pad, x.max(axis=0) + pad


    def grid_dims(self, max_cells: int = 1 << 24) -> tuple[int, int]:
        """Hash-grid cells (nx, ny) of width h over every place a particle can be (``reach``) and two
        cells a side. A smaller grid wraps: far cells share a bucket and every query walks both
        (measured cost grows with the particle count); the grid never needs more than ``max_cells``."""
        lo, hi = self.reach()
        nx = int(np.ceil((hi[0] - lo[0]) / self.h)) + 4
        ny = int(np.ceil((hi[1] - lo[1] + 2.0 * self.dx) / self.h)) + 4  # splashes above a lid-less tank wrap
        while nx * ny > max_cells:
            nx, ny = (nx + 1) // 2, (ny + 1) // 2
        return max(nx, 1), max(ny, 1)
    def state(self) -> State:
        """A new State at the initial particle layout (hydrostatic warm-start pressure)."""
        return State(self._initial.x, self._initial.p, self.device, self.n_rows, self.gravity)




def lattice_kernel_sum(support_ratio: float) -> float:
    """sum_j V_j W_ij [-] over a full square lattice (spacing 1, support radius support_ratio), i included."""
    r = int(math.ceil(support_ratio))
    k = np.arange(-r, r + 1, dtype=float)
    q = np.hypot(k[:, None], k[None, :]) / support_ratio
    w = np.where(q < 1.0, (1.0 - q) ** 4 * (4.0 * q + 1.0), 0.0) * 7.0 / (math.pi * support_ratio**2)
    return float(w.sum())


def _thin_plate(t) -> ThinPlate:
    """The device struct of a builder.ThinPlate."""
    d = ThinPlate()
    d.axis, d.mid, d.rect = t.axis, t.mid, wp.vec4(*t.rect)
    d.block = wp.vec4(*t.block)
    d.band, d.tol = t.band, t.tol
    return d
