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
from .krylov import SolveControl, add_block_sum
from .ppe import PPEArrays

wp.set_module_options({"enable_backward": False})

STENCIL = wp.constant(25)  # slots of a cell's row of a level's operator: a[c * STENCIL + slot]
CENTRE = wp.constant(12)  # the diagonal's slot, offset (0, 0)


@wp.struct
class ParticleLevel:
    """The V-cycle's link between the particles (level 0) and level 1 (solver.multigrid.Multigrid
    allocates it once; ``apply`` sets r and z): cell0, each fluid row's level-1 cell (-1: none),
    (n_fluid,); r the residual the cycle is applied to [Pa/m^2] and z = M r its result [Pa], both
    (n_fluid,); y1, level 1's correction, (cells,); omega: the damped-Jacobi weight [-]; alpha: the
    coarse correction's scale [-]."""

    cell0: wp.array(dtype=wp.int32)
    r: wp.array(dtype=float)
    z: wp.array(dtype=float)
    y1: wp.array(dtype=float)
    omega: float
    alpha: float


@wp.struct
class CellLevel:
    """A grid level of the V-cycle and its link to the next coarser one (solver.multigrid.Multigrid
    builds one a level but the coarsest, once): b the level's right-hand side, (cells,); a its
    operator, (cells * STENCIL,); nx its cells along x; y_coarse the next level's correction,
    (its cells,), nx_coarse its cells along x; omega, alpha: as ParticleLevel's [-]."""

    b: wp.array(dtype=float)
    a: wp.array(dtype=float)
    nx: int
    y_coarse: wp.array(dtype=float)
    nx_coarse: int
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
    level: ParticleLevel,
    nx: int,
    # outputs
    a1: wp.array(dtype=float),
):
    """a1 += P^T A P (a1 zeroed first): row i adds A_ii to its cell's centre (level.cell0) and -a_ij
    to the slot of j's cell. a1: shape (cells * STENCIL,); nx: level 1's cells along x."""
    i = wp.tid()
    cell0 = level.cell0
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
def parent(c: int, nx: int, nx_coarse: int):
    """The cell of the next coarser level that aggregates cell c (2 x 2 cells a parent)."""
    return (c % nx) // 2 + ((c // nx) // 2) * nx_coarse


@wp.func
def first_sweep(b: wp.array(dtype=float), a: wp.array(dtype=float), c: int, omega: float):
    """The first damped Jacobi iterate from zero at cell c: omega b_c / A_cc (0 for an empty cell)."""
    d = a[c * STENCIL + CENTRE]
    if d > 0.0:
        return omega * b[c] / d
    return 0.0


@wp.func
def smoothed(level: CellLevel, c: int, corrected: int):
    """The level's iterate at cell c: the pre-smoothed first_sweep, plus (corrected != 0) the scaled
    coarse correction of its parent, alpha y_coarse."""
    x = first_sweep(level.b, level.a, c, level.omega)
    if corrected != 0:
        x += level.alpha * level.y_coarse[parent(c, level.nx, level.nx_coarse)]
    return x


@wp.func
def stencil_product(level: CellLevel, c: int, corrected: int):
    """(A x)_c over cell c's 5 x 5 stencil, x = smoothed(level, ., corrected)."""
    ax = float(0.0)
    for ox in range(-2, 3):
        for oy in range(-2, 3):
            a_co = level.a[c * STENCIL + stencil_slot(ox, oy)]
            if a_co != 0.0:
                ax += a_co * smoothed(level, c + ox + oy * level.nx, corrected)
    return ax


@wp.func
def particle_smoothed(j: int, diag: wp.array(dtype=float), level: ParticleLevel, corrected: int):
    """Row j's pre-smoothed correction omega r_j / A_jj [Pa], plus (corrected != 0) the scaled
    level-1 correction alpha y1 of its cell."""
    z = level.omega * level.r[j] / diag[j]
    if corrected != 0:
        cj = level.cell0[j]
        if cj >= 0:
            z += level.alpha * level.y1[cj]
    return z


@wp.func
def coupling_term(w: float, j: int, diag: wp.array(dtype=float), level: ParticleLevel, corrected: int):
    """a_ij x_j for the neighbour j of weight w = a_ij, x = particle_smoothed(., corrected); without
    the correction in the restriction's own order of operations, w omega r_j / A_jj."""
    if corrected == 0:
        return w * level.omega * level.r[j] / diag[j]
    return w * particle_smoothed(j, diag, level, 1)


@wp.func
def less_couplings(acc: float, i: int, system: PPEArrays, nl: NeighborList, level: ParticleLevel, corrected: int):
    """acc - sum_j a_ij x_j over row i's unknown neighbours, x = particle_smoothed(., corrected)."""
    for k in range(nl.count[i]):
        w = system.weight[weight_slot(nl, i, k)]
        if w > 0.0:
            acc -= coupling_term(w, neighbor(nl, i, k), system.diag, level, corrected)
    return acc


@wp.kernel
def restrict_from_particles(
    system: PPEArrays,
    nl: NeighborList,
    level: ParticleLevel,
    # outputs
    b1: wp.array(dtype=float),
):
    """b1 += P^T (r - A z), z = omega D^-1 r the pre-smoothed correction (b1 zeroed first); r:
    level.r, the residual on the fluid rows."""
    i = wp.tid()
    ci = level.cell0[i]
    if i >= system.rows or ci < 0:
        return
    r = level.r
    az = less_couplings(level.omega * r[i], i, system, nl, level, 0)
    wp.atomic_add(b1, ci, r[i] - az)


@wp.kernel
def restrict_cells(
    level: CellLevel,
    # outputs
    b_coarse: wp.array(dtype=float),
):
    """b_coarse[parent] += b - A x, x = omega D^-1 b the pre-smoothed solution (b_coarse zeroed first);
    one thread a cell of the level."""
    c = wp.tid()
    if level.a[c * STENCIL + CENTRE] <= 0.0:
        return
    wp.atomic_add(b_coarse, parent(c, level.nx, level.nx_coarse), level.b[c] - stencil_product(level, c, 0))


@wp.kernel
def post_smooth_cells(
    level: CellLevel,
    # outputs
    y: wp.array(dtype=float),
):
    """y = x + omega D^-1 (b - A x), x = omega D^-1 b + alpha P y_coarse: the level's result, (cells,)."""
    c = wp.tid()
    d = level.a[c * STENCIL + CENTRE]
    if d <= 0.0:
        y[c] = 0.0
        return
    x_c = smoothed(level, c, 1)
    y[c] = x_c + level.omega * (level.b[c] - stencil_product(level, c, 1)) / d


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


@wp.kernel
def post_smooth_particles(
    system: PPEArrays,
    nl: NeighborList,
    level: ParticleLevel,
    slot: int,
    # outputs
    solve: SolveControl,
):
    """level.z = M level.r, the V-cycle's result on the particles: x + omega D^-1 (r - A x) with x the
    pre-smoothed correction plus alpha P y1; solve.scalars[slot] += r.z (rows i < system.rows; whole
    blocks, one atomic a block)."""
    if solve.go[0] == 0:
        return
    i = wp.tid()
    rz = float(0.0)
    if i < system.rows:
        d_i = system.diag[i]
        r_i = level.r[i]
        x_i = particle_smoothed(i, system.diag, level, 1)
        ax = less_couplings(d_i * x_i, i, system, nl, level, 1)
        z_i = x_i + level.omega * (r_i - ax) / d_i
        level.z[i] = z_i
        rz = r_i * z_i
    add_block_sum(solve, slot, rz)
