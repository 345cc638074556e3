"""The pressure equation's solvers on the device (``solver/pressure.py`` drives them): the matrix-free
product with the assembled system (``ppe.assemble_ppe``: weights, diagonal, right-hand side),
damped Jacobi sweeps and preconditioned conjugate gradients whose scalars stay in a small device
array (slots below), so that a whole solve runs without the host and can be captured.
"""

import warp as wp

from .common import NeighborList, neighbor, weight_slot
from .ppe import PPEArrays

wp.set_module_options({"enable_backward": False})

# the solvers' scalars on the device, (8,): one slot a quantity
CG_RZ = wp.constant(0)  # r.z
CG_PAP = wp.constant(1)  # d.Ad
CG_RZ_NEW = wp.constant(2)  # the new r.z
CG_RR = wp.constant(3)  # r.r (Jacobi: the second sweep's residual)
CG_BB = wp.constant(4)  # b.b
CG_TARGET = wp.constant(5)  # tol^2 b.b: the solve stops at r.r below it
JACOBI_RR_FIRST = wp.constant(6)  # the first Jacobi sweep's residual (a pair of sweeps a round)
SOLVE_ITERATIONS = wp.constant(7)  # the iteration count, beside the residual: one host read per solve
N_SOLVER_SCALARS = 8


@wp.struct
class SolveControl:
    """A solve's state on the device (solver.pressure.PressureSolver allocates it once): scalars
    (N_SOLVER_SCALARS,) in the slots above; iters (1,) the iterations so far; go (1,) 1 while
    iterating (the condition of wp.capture_while: a captured graph loops on the device). Kernels
    after the first of a solve do nothing once go[0] is 0."""

    scalars: wp.array(dtype=float)
    iters: wp.array(dtype=wp.int32)
    go: wp.array(dtype=wp.int32)


@wp.func
def row_coupling(i: int, x: wp.array(dtype=float), weight: wp.array(dtype=float), nl: NeighborList):
    """sum_j a_ij x_j over the unknown neighbours of row i."""
    s = float(0.0)
    for k in range(nl.count[i]):
        w = weight[weight_slot(nl, i, k)]
        if w > 0.0:  # an unknown neighbour (known ones are stored negative)
            s += w * x[neighbor(nl, i, k)]
    return s


@wp.kernel
def ppe_matvec(
    system: PPEArrays,
    nl: NeighborList,
    x: wp.array(dtype=float),
    y: wp.array(dtype=float),
    alpha: float,
    beta: float,
    # outputs
    z: wp.array(dtype=float),
):
    """z = alpha A x + beta y (Warp's LinearOperator convention), rows i < n_fluid; x, y, z: (n_fluid,)."""
    i = wp.tid()
    s = system.diag[i] * x[i] - row_coupling(i, x, system.weight, nl)
    r = alpha * s
    if beta != 0.0:
        r += beta * y[i]
    z[i] = r


@wp.kernel
def jacobi_sweep(
    system: PPEArrays,
    nl: NeighborList,
    p_in: wp.array(dtype=float),
    omega: float,
    slot: int,
    # outputs
    p_out: wp.array(dtype=float),
    solve: SolveControl,
):
    """One damped Jacobi sweep p <- p + w (b - A p) / d [Pa]; solve.scalars[slot] += (b - A p_in)_i^2
    (rows i < system.rows; whole blocks, one atomic a block)."""
    if solve.go[0] == 0:
        return
    i = wp.tid()
    rr = float(0.0)
    diag = system.diag
    if i < system.rows:
        s = system.rhs[i] + row_coupling(i, p_in, system.weight, nl)
        p_i = p_in[i]
        r = s - diag[i] * p_i
        rr = r * r
        p_out[i] = p_i + omega * r / diag[i]
    scalars = solve.scalars  # (a struct's field is no tile_atomic_add target; a local is)
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rr)), offset=slot)


@wp.kernel
def jacobi_finish_pair(
    max_iterations: int,
    # outputs
    solve: SolveControl,
):
    """One thread, after two sweeps: count them, stop on |r|^2 <= tol^2 |b|^2 (residual of the second
    sweep's input) or max_iterations."""
    scalars = solve.scalars
    iters = solve.iters
    go = solve.go
    if go[0] == 0:
        return
    iters[0] = iters[0] + 2
    more = int(1)
    if scalars[CG_RR] <= scalars[CG_TARGET] or iters[0] >= max_iterations:
        more = 0
    go[0] = more
    scalars[SOLVE_ITERATIONS] = float(iters[0])
    scalars[JACOBI_RR_FIRST] = 0.0
    if more != 0:
        scalars[CG_RR] = 0.0


# -- the reductions: each block sums its threads' terms in shared memory (wp.tile_sum) and adds the
# block's sum with one atomic, instead of one same-address atomic a row (which the GPU serialises).
# Those kernels take the row count n and are launched over whole blocks; on the CPU a block is one
# thread and the sums run in row order, as before.
REDUCE_BLOCK = 256  # threads a block on CUDA


def reduce_dim(n: int) -> int:
    """Launch size of a reducing kernel over n rows: whole blocks of REDUCE_BLOCK."""
    return -(-n // REDUCE_BLOCK) * REDUCE_BLOCK


# -- preconditioned conjugate gradients, with the scalars on the device (SolveControl) -------------


@wp.kernel
def cg_start(
    system: PPEArrays,
    ax: wp.array(dtype=float),
    # outputs
    r: wp.array(dtype=float),
    z: wp.array(dtype=float),
    d: wp.array(dtype=float),
    solve: SolveControl,
):
    """r = b - A x, z = M^-1 r, d = z for rows i < system.rows; accumulates r.z, r.r and b.b (scalars
    zeroed first). Launched over whole blocks (``reduce_dim``): every thread reaches the block sums."""
    i = wp.tid()
    n = system.rows
    diag = system.diag
    rhs = system.rhs
    scalars = solve.scalars
    rz = float(0.0)
    rr = float(0.0)
    bb = float(0.0)
    if i < n:
        r_i = rhs[i] - ax[i]
        z_i = r_i / diag[i]
        r[i] = r_i
        z[i] = z_i
        d[i] = z_i
        rz = r_i * z_i
        rr = r_i * r_i
        bb = rhs[i] * rhs[i]
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rz)), offset=CG_RZ)
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rr)), offset=CG_RR)
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(bb)), offset=CG_BB)


@wp.kernel
def cg_matvec_dot(
    system: PPEArrays,
    nl: NeighborList,
    d: wp.array(dtype=float),
    # outputs
    ad: wp.array(dtype=float),
    solve: SolveControl,
):
    """ad = A d and scalars[CG_PAP] += d.Ad (rows i < system.rows; whole blocks, one atomic a block)."""
    if solve.go[0] == 0:
        return
    i = wp.tid()
    dad = float(0.0)
    if i < system.rows:
        a = system.diag[i] * d[i] - row_coupling(i, d, system.weight, nl)
        ad[i] = a
        dad = d[i] * a
    scalars = solve.scalars  # (a struct's field is no tile_atomic_add target; a local is)
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(dad)), offset=CG_PAP)


@wp.func
def cg_advance(
    i: int,
    scalars: wp.array(dtype=float),
    d: wp.array(dtype=float),
    ad: wp.array(dtype=float),
    x: wp.array(dtype=float),
    r: wp.array(dtype=float),
):
    """Row i of CG's update: x_i += alpha d_i, r_i -= alpha (A d)_i, alpha = r.z / d.Ad (0 when d.Ad
    is not positive); returns the new r_i."""
    pap = scalars[CG_PAP]
    alpha = float(0.0)
    if pap > 0.0:
        alpha = scalars[CG_RZ] / pap
    x[i] = x[i] + alpha * d[i]
    r_i = r[i] - alpha * ad[i]
    r[i] = r_i
    return r_i


@wp.kernel
def cg_update_xr(
    system: PPEArrays,
    d: wp.array(dtype=float),
    ad: wp.array(dtype=float),
    # outputs
    x: wp.array(dtype=float),
    r: wp.array(dtype=float),
    z: wp.array(dtype=float),
    solve: SolveControl,
):
    """alpha = r.z / d.Ad; x += alpha d; r -= alpha Ad; z = M^-1 r; accumulates the new r.z and r.r."""
    if solve.go[0] == 0:
        return
    i = wp.tid()
    scalars = solve.scalars
    rz = float(0.0)
    rr = float(0.0)
    if i < system.rows:
        r_i = cg_advance(i, scalars, d, ad, x, r)
        z_i = r_i / system.diag[i]
        z[i] = z_i
        rz = r_i * z_i
        rr = r_i * r_i
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rz)), offset=CG_RZ_NEW)
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rr)), offset=CG_RR)


@wp.kernel
def cg_start_residual(
    system: PPEArrays,
    ax: wp.array(dtype=float),
    # outputs
    r: wp.array(dtype=float),
    solve: SolveControl,
):
    """r = b - A x; accumulates r.r and b.b (a preconditioner other than the diagonal then gives z)."""
    i = wp.tid()
    n = system.rows
    rhs = system.rhs
    scalars = solve.scalars
    rr = float(0.0)
    bb = float(0.0)
    if i < n:
        r_i = rhs[i] - ax[i]
        r[i] = r_i
        rr = r_i * r_i
        bb = rhs[i] * rhs[i]
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rr)), offset=CG_RR)
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(bb)), offset=CG_BB)


@wp.kernel
def cg_update_xr_residual(
    system: PPEArrays,
    d: wp.array(dtype=float),
    ad: wp.array(dtype=float),
    # outputs
    x: wp.array(dtype=float),
    r: wp.array(dtype=float),
    solve: SolveControl,
):
    """cg_update_xr without z: x += alpha d; r -= alpha Ad; accumulates r.r (the preconditioner then
    gives z and the new r.z)."""
    if solve.go[0] == 0:
        return
    i = wp.tid()
    scalars = solve.scalars
    rr = float(0.0)
    if i < system.rows:
        r_i = cg_advance(i, scalars, d, ad, x, r)
        rr = r_i * r_i
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(rr)), offset=CG_RR)


@wp.kernel
def cg_update_d(
    z: wp.array(dtype=float),
    solve: SolveControl,
    # outputs
    d: wp.array(dtype=float),
):
    """d = z + beta d, beta = r.z_new / r.z."""
    if solve.go[0] == 0:
        return
    i = wp.tid()
    scalars = solve.scalars
    beta = float(0.0)
    if scalars[CG_RZ] > 0.0:
        beta = scalars[CG_RZ_NEW] / scalars[CG_RZ]
    d[i] = z[i] + beta * d[i]


@wp.kernel
def cg_finish_iteration(
    max_iterations: int,
    # outputs
    solve: SolveControl,
):
    """One thread: rotate r.z, test |r|^2 <= tol^2 |b|^2, count, and zero the accumulators."""
    scalars = solve.scalars
    iters = solve.iters
    go = solve.go
    if go[0] == 0:
        return
    iters[0] = iters[0] + 1
    scalars[CG_RZ] = scalars[CG_RZ_NEW]
    more = int(1)
    if scalars[CG_RR] <= scalars[CG_TARGET] or iters[0] >= max_iterations:
        more = 0
    go[0] = more
    scalars[SOLVE_ITERATIONS] = float(iters[0])
    scalars[CG_PAP] = 0.0
    scalars[CG_RZ_NEW] = 0.0
    if more != 0:
        scalars[CG_RR] = 0.0


@wp.kernel
def cg_set_target(
    tol_sq: float,
    max_iterations: int,
    # outputs
    solve: SolveControl,
):
    """One thread, after cg_start: the stopping threshold and whether to iterate at all."""
    scalars = solve.scalars
    iters = solve.iters
    go = solve.go
    scalars[CG_TARGET] = tol_sq * scalars[CG_BB]
    iters[0] = 0
    more = int(1)
    if scalars[CG_RR] <= scalars[CG_TARGET] or max_iterations <= 0:
        more = 0
    go[0] = more
    scalars[SOLVE_ITERATIONS] = float(iters[0])
    if more != 0:
        scalars[CG_RR] = 0.0
