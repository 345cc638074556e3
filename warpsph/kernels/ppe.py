"""Pressure Poisson equation (paper Eq. 9), matrix-free on the neighbour lists.

Unknowns: the pressures of the inner fluid particles. Free-surface particles are Dirichlet, with the
pressure half a spacing under the water's surface (``free_surface.surface_pressure``; p = 0 on the
surface itself).
Wall and dummy particles carry known pressures: the Neumann condition, set from the fluid by
``boundary.extrapolate_wall_pressure`` (walls) and Eq. 18 (dummies); the solver alternates a solve and
that update a few times a step (``[solver] wall_iterations``), so the walls follow the fluid within
the step. Walls above the free surface count as air and are left out, those in the wet/dry band
with the share of their volume the fluid sees (``common.share``).

For each fluid row i the operator is ``(A p)_i = sum_j a_ij (p_i - p_j)`` with
``a_ij = -2 V_j e_ij.(B grad_w_ij) / r_ij >= 0`` and the equation is ``A p = -rho div V*_i / dt``.
``B`` is ``B_i`` (the paper's form, not symmetric: Jacobi) or ``(B_i + B_j)/2`` (symmetric
positive-definite: the form CG needs); known neighbours move ``a_ij p_j`` to the right-hand side.

Linear consistency: with a truncated support (rows under the free surface) the pair sum does not
vanish on a linear field, ``sum_j a_ij (p_i - p_j) = c_i . grad p`` with ``c_i = sum_j a_ij x_ij``,
and hydrostatics would sag (measured: the surface sank 4 % of the depth in a second). The right-hand
side therefore carries ``c_i . rho (g - a)``, the hydrostatic gradient of the effective gravity
(``wall_force``), which keeps ``A`` symmetric and makes hydrostatics an exact discrete solution.
An earlier form used the current pressure's own gradient ``<grad p>_i``: a feedback from one wall
iteration to the next that ran away at rows under a disordered surface (measured: a still tank with
its particles jittered by +-dx/4 blew up at 0.2 s with it, and stays below 1.5 m/s without it).

Optional source terms beside the divergence (each off by default and then absent from the sums):
the density-invariant term (``density_relaxation_time``), the volume term (``volume_relaxation_time``:
the measured area drift in ``StepInputs.volume_error``) and the wall term (``wall_damping``), all in
``assemble_ppe``.

Storage (``PPEArrays``): ``weight`` a_ij of an unknown coupling (0 otherwise), per neighbour slot of
the fluid (n_fluid * max_neighbors,); ``diag`` and ``rhs`` [Pa/m^2] per fluid row. The solvers'
kernels (Jacobi, CG and their device scalars) are in ``krylov.py``.
"""

import warp as wp

from .common import FLUID, ROW_UNKNOWN, NeighborList, Particles, SPHParams, StepInputs
from .common import kernel_grad_w, kernel_w, neighbor, pair_share, weight_slot

wp.set_module_options({"enable_backward": False})


@wp.struct
class PPEArrays:
    """The assembled pressure equation of the fluid rows (solver.pressure.PPESystem allocates it once):
    what assemble_ppe writes and the solvers read."""

    rows: int  # the unknowns' rows: the fluid, i < n_fluid
    weight: wp.array(dtype=float)  # a_ij per neighbour slot (weight_slot), (n_fluid * max_neighbors,)
    diag: wp.array(dtype=float)  # A_ii [1/m^2], (n_fluid,)
    rhs: wp.array(dtype=float)  # b [Pa/m^2], (n_fluid,)
    rhs_base: wp.array(dtype=float)  # b without the known neighbours' pressures [Pa/m^2], (n_fluid,)
    div_v: wp.array(dtype=float)  # div V* [1/s], (n_fluid,)


@wp.kernel
def assemble_ppe(
    pa: Particles,
    nl: NeighborList,
    v_star: wp.array(dtype=wp.vec2),
    step: StepInputs,
    kernel_sum_ref: wp.array(dtype=float),
    params: SPHParams,
    # outputs
    system: PPEArrays,
):
    """Weights, diagonal, right-hand side [Pa/m^2] without the known neighbours' pressures
    (add_known_pressures adds them) and div V* [1/s] of each fluid row (i < n_fluid) into system
    (all but rhs). Weights: a_ij > 0 of an unknown neighbour, -a_ij of a wall or dummy, 0 otherwise.

    pa.v: V^n [m/s] (walls: their velocity), for the divergence relaxation; step.wall_force[0]: g - a
    [m/s^2], the effective gravity of the linear-consistency term; kernel_sum_ref: each fluid
    particle's own kernel sum at t = 0 [-], (n_fluid,) (reference_kernel_sums), the density term's
    target."""
    i = wp.tid()
    x = pa.x
    v_old = pa.v
    kind = pa.kind
    row_type = pa.row_type
    corr = pa.corr
    weight = system.weight
    dt = step.dt
    n = nl.count[i]
    if row_type[i] != ROW_UNKNOWN:
        for k in range(n):
            weight[weight_slot(nl, i, k)] = 0.0
        system.diag[i] = 1.0
        system.rhs_base[i] = 0.0
        system.div_v[i] = 0.0
        return
    x_i = x[i]
    v_i = v_star[i]
    b_i = corr[i]
    d = float(0.0)
    div = float(0.0)
    div_old = float(0.0)
    vo_i = v_old[i]
    c_i = wp.vec2(0.0, 0.0)  # sum_j a_ij x_ij: zero in a full support
    s_i = params.vol * kernel_w(0.0, params.h, params.w0)  # kernel sum (the density term)
    full = int(1)  # no free-surface particle or air in the support
    d_wall = params.wall_damping_distance  # the nearest solid particle within the wall term's reach
    j_wall = int(-1)
    for k in range(n):
        j = neighbor(nl, i, k)
        x_ij = x_i - x[j]
        r_ij = wp.length(x_ij)
        w = float(0.0)
        s_j = pair_share(nl, i, k, j, pa, params)
        air = s_j <= 0.0
        if params.density_rate > 0.0 and r_ij < params.h:  # the density term's sum (nothing when off)
            if s_j < 1.0 or (kind[j] == FLUID and row_type[j] != ROW_UNKNOWN):
                full = 0
            elif r_ij > 0.0:
                s_i += params.vol * kernel_w(r_ij, params.h, params.w0)
        if params.wall_damping > 0.0 and kind[j] != FLUID and not air and r_ij < d_wall:  # (nothing when off)
            d_wall = r_ij
            j_wall = j
        if r_ij < params.h and r_ij > 0.0 and not air:
            grad_w = kernel_grad_w(x_ij, r_ij, params.h, params.w0)
            grad_w_ij = b_i * grad_w
            div += s_j * params.vol * wp.dot(v_star[j] - v_i, grad_w_ij)
            div_old += s_j * params.vol * wp.dot(v_old[j] - vo_i, grad_w_ij)
            if params.symmetric_laplacian != 0 and j < params.n_fluid:
                grad_w_ij = 0.5 * (b_i + corr[j]) * grad_w
            e_ij = x_ij / r_ij
            a_ij = wp.max(-2.0 * s_j * params.vol * wp.dot(e_ij, grad_w_ij) / r_ij, 0.0)
            c_i += a_ij * x_ij
            d += a_ij
            if kind[j] == FLUID and row_type[j] == ROW_UNKNOWN:
                w = a_ij
            else:  # wall, dummy or free-surface particle: known, stored negative (add_known_pressures)
                w = -a_ij
        weight[weight_slot(nl, i, k)] = w
    system.diag[i] = d
    system.div_v[i] = div
    # the divergence V^n still has (the projection is approximate) is removed at the share
    # divergence_relaxation a step (1: the paper's full correction), and at steps shorter than
    # step.divergence_time over that time (dt / time a step; the Simulation writes the time each
    # chunk, at most the default cfl's step): a full correction at a small step gives an inner row
    # among surface rows a pressure rho div / dt, a kick a step whatever dt
    gamma = params.divergence_relaxation
    tau = step.divergence_time[0]
    if tau > 0.0:
        gamma = wp.min(gamma, dt[0] / tau)
    rhs = -params.rho * (div - (1.0 - gamma) * div_old) / dt[0] + params.rho * wp.dot(c_i, step.wall_force[0])
    # density-invariant term (Shao & Lo 2003 in the mixed form of Asai et al. 2012): where the
    # particles have spread (s_i below a full lattice's) the source draws them in, over the time
    # 1 / density_rate; rows whose support the surface cuts are left out (their s_i is low anyway).
    # The target is the particle's own kernel sum at the start: each keeps the volume it was given
    if params.density_rate > 0.0 and full != 0:
        rhs -= params.rho * params.density_rate * (1.0 - s_i / kernel_sum_ref[i]) / dt[0]
    # volume term: the fluid's measured area drift e (between chunks) removed over 1 / volume_rate by
    # the same compression rate on every inner row (a source of -volume_rate e [1/s])
    if params.volume_rate > 0.0:
        rhs -= params.rho * params.volume_rate * step.volume_error[0] / dt[0]
    # wall term (wall_damping kappa): a particle within reach of its nearest wall or dummy particle
    # and closing on it at v_n (its V^n relative to the wall's) gets the source of the expansion rate
    # kappa v_n / y, y its gap to the wall's face (wall particles stand half a spacing behind it): its
    # pressure slows the approach within the projection. One-way: a particle moving away gets nothing
    # (docs/walls.md)
    if j_wall >= 0:
        v_n = wp.dot(vo_i - v_old[j_wall], (x_i - x[j_wall]) / d_wall)  # V^n: gravity's V* is no approach
        if v_n < 0.0:
            gap = wp.max(d_wall - 0.5 * params.dx, 0.05 * params.dx)
            rhs -= params.rho * params.wall_damping * v_n / gap / dt[0]
    system.rhs_base[i] = rhs


@wp.kernel
def reference_kernel_sums(
    pa: Particles,
    nl: NeighborList,
    params: SPHParams,
    # outputs
    kernel_sum_ref: wp.array(dtype=float),
):
    """The density term's target of each fluid particle [-]: its kernel sum s_i = sum_j V_j W_ij over
    the particles that are not air, in the layout it starts from, where its support is full (no
    free-surface particle or air in it), else a full lattice's (params.kernel_sum_rest). A lattice
    start gives every inner particle the lattice's value; a start whose particles stand closer or
    wider (a surface stretched over a wave, say) keeps that, so the term holds each particle's
    volume rather than pressing the fluid back onto a lattice."""
    i = wp.tid()
    kind = pa.kind
    row_type = pa.row_type
    x_i = pa.x[i]
    s_i = params.vol * kernel_w(0.0, params.h, params.w0)
    full = int(1)
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        r_ij = wp.length(x_i - pa.x[j])
        if r_ij < params.h and r_ij > 0.0:
            if pair_share(nl, i, k, j, pa, params) < 1.0 or (kind[j] == FLUID and row_type[j] != ROW_UNKNOWN):
                full = 0
            else:
                s_i += params.vol * kernel_w(r_ij, params.h, params.w0)
    if row_type[i] != ROW_UNKNOWN:
        full = 0
    if full != 0:
        kernel_sum_ref[i] = s_i
    else:
        kernel_sum_ref[i] = params.kernel_sum_rest


@wp.kernel
def add_known_pressures(
    nl: NeighborList,
    p: wp.array(dtype=float),
    # outputs
    system: PPEArrays,
):
    """system.rhs = rhs_base + sum_j a_ij p_j [Pa/m^2] over the known (wall, dummy, free-surface)
    neighbours, whose weights assemble_ppe stored negative: the only part of the system a wall
    iteration changes. p: pressure [Pa], shape (n,)."""
    i = wp.tid()
    b = float(0.0)
    for k in range(nl.count[i]):
        w = system.weight[weight_slot(nl, i, k)]
        if w < 0.0:
            b -= w * p[neighbor(nl, i, k)]
    system.rhs[i] = system.rhs_base[i] + b
