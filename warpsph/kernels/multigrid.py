"""Aggregation multigrid on a background grid: the preconditioner of CG for the PPE (issue 5).

Level 0 is the PPE itself (fluid rows, ``ppe.py``). Level 1 is a Cartesian grid of cells 2 dx wide over
the tank: each unknown fluid row belongs to the cell its particle lies in (``cell0``; -1 for other
rows and for particles off the grid), and the level's operator is the Galerkin product P^T A P of the
piecewise-constant aggregation P: a cell's row sums its particles' rows, couplings between cells sum
the pair weights between them. Cells 2 dx wide and a support of at most 4 dx keep every coupling
within two cells: a 5 x 5 stencil per cell (``STENCIL`` slots, centre 12). Level l + 1 aggregates
2 x 2 cells of level l the same way (its stencil stays within 5 x 5). The coarse operators inherit
the fine one's symmetry and diagonal dominance (an M-matrix): damped Jacobi smooths every level.

The V-cycle (``solver/multigrid.py``) is symmetric, so CG may use it: on each level one damped
Jacobi sweep from zero, the residual restricted, the coarse correction (scaled by ``alpha``, the
over-correction unsmoothed aggregation needs) and one damped Jacobi sweep after it. The first sweep's
iterate omega b / d is never stored: the kernels that need it recompute it for each neighbour.
The coarsest level is solved by symmetric Gauss-Seidel sweeps in one thread.

Cells: ``c = cx + cy * nx``; stencil slot of offset (ox, oy): ``(ox + 2) * 5 + oy + 2``.
"""

import warp as wp

from .common import ROW_UNKNOWN, NeighborList, neighbor, weight_slot
from .krylov import SolveControl
from .ppe import PPEArrays

wp.set_module_options({"enable_backward": False})

STENCIL = wp.constant(25)  # slots of a cell's row of a level's operator: a[c * STENCIL + slot]
CENTRE = wp.constant(12)  # the diagonal's slot, offset (0, 0)


@wp.struct
class ParticleLevel:
    """The V-cycle's link between the particles (level 0) and level 1 (solver.multigrid.Multigrid
    allocates it once): cell0, each fluid row's level-1 cell (-1: none), (n_fluid,); y1, level 1's
    correction, (cells,); omega: the damped-Jacobi weight [-]; alpha: the coarse correction's scale
    [-]."""

    cell0: wp.array(dtype=wp.int32)
    y1: wp.array(dtype=float)
    omega: float
    alpha: float


@wp.func
def stencil_slot(ox: int, oy: int):
    return (ox + 2) * 5 + oy + 2


@wp.kernel
def assign_cells(
    x: wp.array(dtype=wp.vec2),
    row_type: wp.array(dtype=wp.int32),
    origin: wp.vec2,
    inv_cell: float,
    nx: int,
    ny: int,
    # outputs
    cell0: wp.array(dtype=wp.int32),
):
    """cell0[i]: the level-1 cell of unknown fluid row i, -1 for known rows and particles off the grid.

    x: positions [m], shape (n,); origin: the grid's lower-left corner [m]; inv_cell: 1 / cell width [1/m]."""
    i = wp.tid()
    c = int(-1)
    if row_type[i] == ROW_UNKNOWN:
        q = (x[i] - origin) * inv_cell
        cx = int(wp.floor(q[0]))
        cy = int(wp.floor(q[1]))
        if cx >= 0 and cx < nx and cy >= 0 and cy < ny:
            c = cx + cy * nx
    cell0[i] = c


@wp.kernel
def galerkin_from_particles(
    system: PPEArrays,
    nl: NeighborList,
    cell0: wp.array(dtype=wp.int32),
    nx: int,
    # outputs
    a1: wp.array(dtype=float),
):
    """a1 += P^T A P (a1 zeroed first): row i adds A_ii to its cell's centre and -a_ij to the slot of
    j's cell. a1: shape (cells * STENCIL,)."""
    i = wp.tid()
    ci = cell0[i]
    if ci < 0:
        return
    wp.atomic_add(a1, ci * STENCIL + CENTRE, system.diag[i])
    ix = ci % nx
    iy = ci // nx
    for k in range(nl.count[i]):
        w = system.weight[weight_slot(nl, i, k)]
        if w > 0.0:
            cj = cell0[neighbor(nl, i, k)]
            if cj >= 0:
                ox = cj % nx - ix
                oy = cj // nx - iy
                if ox >= -2 and ox <= 2 and oy >= -2 and oy <= 2:
                    wp.atomic_add(a1, ci * STENCIL + stencil_slot(ox, oy), -w)


@wp.kernel
def galerkin_coarsen(
    a_fine: wp.array(dtype=float),
    nx: int,
    nx_coarse: int,
    # outputs
    a_coarse: wp.array(dtype=float),
):
    """a_coarse += the 2 x 2 aggregation of a_fine (zeroed first); one thread a fine cell."""
    c = wp.tid()
    cx = c % nx
    cy = c // nx
    px = cx // 2
    py = cy // 2
    parent = px + py * nx_coarse
    for ox in range(-2, 3):
        for oy in range(-2, 3):
            a = a_fine[c * STENCIL + stencil_slot(ox, oy)]
            if a != 0.0:
                qx = (cx + ox) // 2 - px
                qy = (cy + oy) // 2 - py
                wp.atomic_add(a_coarse, parent * STENCIL + stencil_slot(qx, qy), a)


@wp.func
def first_sweep(b: wp.array(dtype=float), a: wp.array(dtype=float), c: int, omega: float):
    """The first damped Jacobi iterate from zero at cell c: omega b_c / A_cc (0 for an empty cell)."""
    d = a[c * STENCIL + CENTRE]
    if d > 0.0:
        return omega * b[c] / d
    return 0.0


@wp.kernel
def restrict_from_particles(
    r: wp.array(dtype=float),
    system: PPEArrays,
    nl: NeighborList,
    level: ParticleLevel,
    # outputs
    b1: wp.array(dtype=float),
):
    """b1 += P^T (r - A z), z = omega D^-1 r the pre-smoothed correction (b1 zeroed first); r: the
    residual on the fluid rows, (n_fluid,)."""
    i = wp.tid()
    ci = level.cell0[i]
    if i >= system.rows or ci < 0:
        return
    diag = system.diag
    omega = level.omega
    az = omega * r[i]
    for k in range(nl.count[i]):
        w = system.weight[weight_slot(nl, i, k)]
        if w > 0.0:
            j = neighbor(nl, i, k)
            az -= w * omega * r[j] / diag[j]
    wp.atomic_add(b1, ci, r[i] - az)


@wp.kernel
def restrict_cells(
    b: wp.array(dtype=float),
    a: wp.array(dtype=float),
    nx: int,
    omega: float,
    nx_coarse: int,
    # outputs
    b_coarse: wp.array(dtype=float),
):
    """b_coarse[parent] += b - A x, x = omega D^-1 b the pre-smoothed solution (b_coarse zeroed first)."""
    c = wp.tid()
    if a[c * STENCIL + CENTRE] <= 0.0:
        return
    cx = c % nx
    cy = c // nx
    ax = float(0.0)
    for ox in range(-2, 3):
        for oy in range(-2, 3):
            a_co = a[c * STENCIL + stencil_slot(ox, oy)]
            if a_co != 0.0:
                ax += a_co * first_sweep(b, a, c + ox + oy * nx, omega)
    wp.atomic_add(b_coarse, cx // 2 + (cy // 2) * nx_coarse, b[c] - ax)


@wp.func
def corrected(
    b: wp.array(dtype=float),
    a: wp.array(dtype=float),
    c: int,
    nx: int,
    omega: float,
    alpha: float,
    y_coarse: wp.array(dtype=float),
    nx_coarse: int,
):
    """The pre-smoothed solution at cell c plus the scaled coarse correction of its parent."""
    cx = c % nx
    cy = c // nx
    return first_sweep(b, a, c, omega) + alpha * y_coarse[cx // 2 + (cy // 2) * nx_coarse]


@wp.kernel
def post_smooth_cells(
    b: wp.array(dtype=float),
    a: wp.array(dtype=float),
    nx: int,
    omega: float,
    alpha: float,
    y_coarse: wp.array(dtype=float),
    nx_coarse: int,
    # outputs
    y: wp.array(dtype=float),
):
    """y = x + omega D^-1 (b - A x), x = omega D^-1 b + alpha P y_coarse: the level's result."""
    c = wp.tid()
    d = a[c * STENCIL + CENTRE]
    if d <= 0.0:
        y[c] = 0.0
        return
    x_c = corrected(b, a, c, nx, omega, alpha, y_coarse, nx_coarse)
    ax = float(0.0)
    for ox in range(-2, 3):
        for oy in range(-2, 3):
            a_co = a[c * STENCIL + stencil_slot(ox, oy)]
            if a_co != 0.0:
                ax += a_co * corrected(b, a, c + ox + oy * nx, nx, omega, alpha, y_coarse, nx_coarse)
    y[c] = x_c + omega * (b[c] - ax) / d


@wp.kernel
def solve_coarsest(
    b: wp.array(dtype=float),
    a: wp.array(dtype=float),
    nx: int,
    cells: int,
    sweeps: int,
    # outputs
    y: wp.array(dtype=float),
):
    """One thread: y from zero by ``sweeps`` symmetric Gauss-Seidel sweeps (forward, then backward)."""
    for c in range(cells):
        y[c] = 0.0
    for s in range(2 * sweeps):
        for m in range(cells):
            c = m
            if s % 2 == 1:
                c = cells - 1 - m
            d = a[c * STENCIL + CENTRE]
            if d > 0.0:
                acc = b[c]
                for ox in range(-2, 3):
                    for oy in range(-2, 3):
                        if ox != 0 or oy != 0:
                            a_co = a[c * STENCIL + stencil_slot(ox, oy)]
                            if a_co != 0.0:
                                acc -= a_co * y[c + ox + oy * nx]
                y[c] = acc / d


@wp.func
def particle_corrected(
    j: int, r: wp.array(dtype=float), diag: wp.array(dtype=float), cell0: wp.array(dtype=wp.int32),
    omega: float, alpha: float, y1: wp.array(dtype=float),
):
    """Pre-smoothed correction of row j plus the scaled level-1 correction of its cell."""
    z = omega * r[j] / diag[j]
    cj = cell0[j]
    if cj >= 0:
        z += alpha * y1[cj]
    return z


@wp.kernel
def post_smooth_particles(
    r: wp.array(dtype=float),
    system: PPEArrays,
    nl: NeighborList,
    level: ParticleLevel,
    slot: int,
    # outputs
    z: wp.array(dtype=float),
    solve: SolveControl,
):
    """z = M r, the V-cycle's result on the particles: x + omega D^-1 (r - A x) with x the pre-smoothed
    correction plus alpha P y1; solve.scalars[slot] += r.z (rows i < system.rows; whole blocks, one
    atomic a block)."""
    if solve.go[0] == 0:
        return
    i = wp.tid()
    rz = float(0.0)
    diag = system.diag
    cell0 = level.cell0
    omega = level.omega
    alpha = level.alpha
    y1 = level.y1
    if i < system.rows:
        d_i = diag[i]
        x_i = particle_corrected(i, r, diag, cell0, omega, alpha, y1)
        ax = d_i * x_i
        for k in range(nl.count[i]):
            w = system.weight[weight_slot(nl, i, k)]
            if w > 0.0:
                ax -= w * particle_corrected(neighbor(nl, i, k), r, diag, cell0, omega, alpha, y1)
        z_i = x_i + omega * (r[i] - ax) / d_i
        z[i] = z_i
        rz = r[i] * z_i
    scalars = solve.scalars  # (a struct's field is no tile_atomic_add target; a local is)
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rz)), offset=slot)
