"""Shared pieces of every SPH kernel: the parameter struct, the bundles most kernels take
(``NeighborList``, ``Particles``, ``StepInputs``), particle kinds and the Wendland C2 kernel.

Conventions (PySPH's vocabulary): ``i`` is the particle, ``j`` its neighbour, ``x_ij = x_i - x_j``,
``r_ij = |x_ij|``, ``e_ij = x_ij / r_ij``, ``grad_w_ij = grad_i W(x_ij)``, ``vol_j`` the particle volume.
``h`` is the kernel SUPPORT radius (W = 0 for r >= h), not the smoothing length.
"""

import warp as wp

from .. import kinds

wp.set_module_options({"enable_backward": False})

# Particle kinds (warpsph/kinds.py), stored per particle as int32, ordered [fluid | wall | dummy]
FLUID = wp.constant(kinds.FLUID)
WALL = wp.constant(kinds.WALL)
DUMMY = wp.constant(kinds.DUMMY)

# Row types (per fluid or wall particle, in row_type)
ROW_UNKNOWN = wp.constant(0)  # fluid: pressure solved by the PPE; wall: submerged
ROW_ZERO = wp.constant(1)  # Dirichlet p = 0: a free-surface particle
ROW_KNOWN = wp.constant(2)  # wall: above the free surface (p = 0, left out as air)


@wp.struct
class SPHParams:
    """Constant parameters of one simulation (set once in setup, passed to every kernel)."""

    h: float  # kernel support radius [m]
    dx: float  # particle spacing [m]
    vol: float  # particle volume dx^2 [m^2] (2D)
    rho: float  # fluid density [kg/m^3]
    nu: float  # kinematic viscosity [m^2/s]
    cs_dx_sq: float  # (c_s dx)^2 of the Smagorinsky model [m^2]
    w0: float  # Wendland C2 normalisation 7 / (pi h^2) [1/m^2]
    fs_threshold: float  # free surface where div r < fs_threshold [-]
    shift_eps: float  # shifting coefficient eps (paper) [-] or A h^2 (fickian) [m^2]
    shift_fickian: int  # 1: dr = -A h^2 sum_j V_j grad_w_ij (Lind et al. 2012), 2: -A h |u_i| dt sum_j V_j grad_w_ij (Skillen et al. 2013), 0: the paper's Eq. 13-14, 3: -A h^2 (dt / 1 ms) sum_j V_j grad_w_ij (the Fickian as a rate), 4: the Fickian times dt over the default step (shifting.default_step_share)
    max_shift: float  # largest shift in one step [m]
    kernel_correction: int  # 1: Bonet-Lok corrected gradients, 0: plain gradients
    correction_floor: float  # inner rows: B_i inverts -M_i with its eigenvalues floored at this [-]
    symmetric_laplacian: int  # 1: pair-averaged B in the PPE (SPD, for CG), 0: the paper's B_i form
    divergence_relaxation: float  # share of div V^n the PPE removes in one step (1: all, the paper) [-]
    density_rate: float  # 1 / tau of the density-invariant source term [1/s] (0: off)
    volume_rate: float  # 1 / tau of the volume term [1/s] (0: off)
    wall_damping: float  # kappa of the PPE's wall term [-] (0: off)
    wall_damping_distance: float  # the wall term's reach from the nearest solid particle [m]
    kernel_sum_rest: float  # sum_j V_j W_ij of a full lattice support [-] (the density term's reference)
    collision_distance: float  # fluid pairs nearer than this and closing collide [m] (0: off)
    collision_restitution: float  # coefficient of restitution of such a collision [-]
    wall_clip: float  # a fluid particle nearer a solid than this loses its wall-ward velocity [m]
    wall_spring: float  # omega^2 of the wall spring [1/s^2] (0: off)
    wall_spring_reach: float  # the wall spring acts nearer a solid's face than this [m]
    wall_spring_damping: float  # the wall spring's dashpot, 2 zeta omega [1/s] (0: undamped)
    wet_band: float  # width of a wall's wet/dry band, in spacings [-] (0: a hard switch)
    n_fluid: int  # number of fluid particles
    n_rows: int  # fluid + wall particles (the PPE unknowns)
    max_neighbors: int  # neighbour-list slots per particle


@wp.struct
class NeighborList:
    """The neighbour lists of one step (``neighbors.find_neighbors`` writes them, every later stage
    reads them) and their memory layout (``Model.neighbor_list`` sets the strides; see neighbor_slot).
    Built once by the solver around its arrays."""

    index: wp.array(dtype=wp.int32)  # the neighbour in slot (i, k), shape (n * max_neighbors,)
    count: wp.array(dtype=wp.int32)  # neighbours listed per particle, shape (n,)
    row_stride: int  # slot (i, k) lives at i * row_stride + k * slot_stride in index
    slot_stride: int
    weight_slot_stride: int  # ... and at i * row_stride + k * weight_slot_stride in the PPE weights
    sight: wp.array(dtype=float)  # the pair's share of sight past thin plates [-], as index (sighted)
    sighted: int  # 1: sight holds the shares (a tank with thin plates); 0: every pair sees all


@wp.struct
class Particles:
    """The arrays most kernels read: one State's and the solver's classification of it (built by
    ``ISPHSolver.particles(state)``, once per state: the same array objects every step). A kernel
    that writes one of these arrays takes it again, by name, among its outputs."""

    x: wp.array(dtype=wp.vec2)  # positions [m], shape (n,)
    v: wp.array(dtype=wp.vec2)  # velocities [m/s], shape (n,)
    p: wp.array(dtype=float)  # pressure [Pa], shape (n,)
    kind: wp.array(dtype=wp.int32)  # FLUID, WALL or DUMMY, shape (n,)
    row_type: wp.array(dtype=wp.int32)  # ROW_UNKNOWN, ROW_ZERO or ROW_KNOWN, shape (n_rows,)
    dummy_wall: wp.array(dtype=wp.int32)  # wall particle of each dummy, shape (n_dummy,)
    corr: wp.array(dtype=wp.mat22)  # B_i, the kernel-gradient correction [-], shape (n,)
    wet: wp.array(dtype=float)  # share of a wall particle's volume the fluid sees [-], shape (n_rows,)


@wp.struct
class StepInputs:
    """The step's device scalars, one-element arrays: dt is the Control's (``Control.begin_chunk``
    writes it), the rest the solver's: the tank stage (``boundary.apply_tank_motion``) writes the
    tank's, the Simulation writes volume_error and divergence_time between chunks."""

    dt: wp.array(dtype=float)  # the time step [s], (1,)
    body_force: wp.array(dtype=wp.vec2)  # gravity plus any frame force on the fluid [m/s^2], (1,)
    wall_force: wp.array(dtype=wp.vec2)  # g - the walls' acceleration [m/s^2] (Eq. 18), (1,)
    tank_offset: wp.array(dtype=wp.vec2)  # the tank's displacement [m], (1,)
    wall_velocity: wp.array(dtype=wp.vec2)  # the walls' velocity in the solve frame [m/s], (1,)
    volume_error: wp.array(dtype=float)  # the fluid's area drift A / A_0 - 1 [-] (the volume term), (1,)
    divergence_time: wp.array(dtype=float)  # [s] > 0: a step removes at most dt / it of div V^n, (1,)


def particles_struct(x, v, p, kind, row_type, dummy_wall=None, corr=None, wet=None) -> Particles:
    """A Particles around these arrays (tools and tests; the solver's come from ``ISPHSolver.particles``)."""
    pa = Particles()
    given = (x, v, p, kind, row_type, dummy_wall, corr, wet)
    for name, a in zip(("x", "v", "p", "kind", "row_type", "dummy_wall", "corr", "wet"), given):
        if a is not None:  # left out: a null array (the kernel must not read it)
            setattr(pa, name, a)
    return pa


@wp.func
def kernel_w(r: float, h: float, w0: float):
    """Wendland C2 kernel W(r) [1/m^2] in 2D, support radius h (zero from r = h on: a = 0)."""
    q = r / h
    a = wp.max(1.0 - q, 0.0)
    return w0 * a * a * a * a * (4.0 * q + 1.0)


@wp.func
def kernel_dw(r: float, h: float, w0: float):
    """Radial derivative dW/dr [1/m^3] of the Wendland C2 kernel (<= 0; zero from r = h on)."""
    q = r / h
    a = wp.max(1.0 - q, 0.0)
    return -20.0 * w0 * q * a * a * a / h


@wp.func
def kernel_grad_w(x_ij: wp.vec2, r: float, h: float, w0: float):
    """grad_i W(x_i - x_j) [1/m^3]; zero at r = 0."""
    if r <= 0.0:
        return wp.vec2(0.0, 0.0)
    return x_ij * (kernel_dw(r, h, w0) / r)


@wp.func
def neighbor_slot(nl: NeighborList, i: int, k: int):
    """Where the k-th neighbour of particle i is listed: particle-major on the CPU (a particle's list
    is contiguous: one core walks it), slot-major on CUDA (neighbouring threads read neighbouring
    words: coalesced). ``model.neighbor_layout`` sets the strides."""
    return i * nl.row_stride + k * nl.slot_stride


@wp.func
def weight_slot(nl: NeighborList, i: int, k: int):
    """Where the PPE weight of slot (i, k) of fluid row i lives (as neighbor_slot, over fluid rows)."""
    return i * nl.row_stride + k * nl.weight_slot_stride


@wp.func
def neighbor(nl: NeighborList, i: int, k: int):
    """Index of the k-th listed neighbour of particle i."""
    return nl.index[neighbor_slot(nl, i, k)]


@wp.func
def row_of(j: int, dummy_wall: wp.array(dtype=wp.int32), params: SPHParams):
    """The pressure row of particle j: its own (fluid, wall), or its wall particle's (dummy)."""
    if j >= params.n_rows:
        return dummy_wall[j - params.n_rows]
    return j


@wp.func
def is_air(j: int, pa: Particles, params: SPHParams):
    """A wall particle above the free surface, or one of its dummies: the fluid leaves it out.

    The air above the surface has no particles; the wall beside it does. Kept in, such particles
    (at p = 0 where the fluid's linear profile would continue below zero) put a kink in the
    pressure at a contact line and push the fluid off the wall.
    """
    if pa.kind[j] == FLUID:
        return False
    return pa.row_type[row_of(j, pa.dummy_wall, params)] == ROW_KNOWN


@wp.func
def sight_of(nl: NeighborList, i: int, k: int):
    """The share of sight of slot (i, k) past thin plates [-] (1 in a tank without them)."""
    if nl.sighted == 0:
        return 1.0
    return nl.sight[neighbor_slot(nl, i, k)]


@wp.func
def pair_share(nl: NeighborList, i: int, k: int, j: int, pa: Particles, params: SPHParams):
    """The share of neighbour j's (slot (i, k)) volume that particle i sees [-]: its wetness (share)
    times the pair's sight past thin plates (sight_of)."""
    return share(j, pa, params) * sight_of(nl, i, k)


@wp.func
def share(j: int, pa: Particles, params: SPHParams):
    """The share of particle j's volume the fluid sees [-]: 1 for fluid, the wetness of a wall particle
    (or of a dummy's wall particle) otherwise: 0 above the surface, 1 below it, smooth between."""
    if pa.kind[j] == FLUID:
        return 1.0
    return pa.wet[row_of(j, pa.dummy_wall, params)]
