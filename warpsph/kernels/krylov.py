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


@wp.struct
class CGVectors:
    """CG's vectors over the fluid rows, each (n_fluid,) (solver.pressure.PressureSolver allocates
    them once; x is the solve's pressure, set at its start): x the iterate [Pa], r = b - A x the
    residual [Pa/m^2], z = M^-1 r [Pa], d the search direction [Pa], ad = A d [Pa/m^2] (A x at
    the start)."""

    x: wp.array(dtype=float)
    r: wp.array(dtype=float)
    z: wp.array(dtype=float)
    d: wp.array(dtype=float)
    ad: wp.array(dtype=float)


@wp.func
def row_coupling(i: int, x: wp.array(dtype=float), weight: wp.array(dtype=float), nl: NeighborList):
    """sum_j a_ij x_j over the unknown neighbours of row i."""
    s = float(0.0)
    for k in range(nl.count[i]):
        w = weight[weight_slot(nl, i, k)]
        if w > 0.0:  # an unknown neighbour (known ones are stored negative)
            s += w * x[neighbor(nl, i, k)]
    return s


@wp.func
def row_product(i: int, x: wp.array(dtype=float), system: PPEArrays, nl: NeighborList):
    """(A x)_i = A_ii x_i - sum_j a_ij x_j [Pa/m^2] for x [Pa] over the fluid rows."""
    return system.diag[i] * x[i] - row_coupling(i, x, system.weight, nl)


# -- the reductions: each block sums its threads' terms in shared memory (wp.tile_sum) and adds the
# block's sum with one atomic, instead of one same-address atomic a row (which the GPU serialises).
# Those kernels take the row count n and are launched over whole blocks; on the CPU a block is one
# thread and the sums run in row order, as before.
REDUCE_BLOCK = 256  # threads a block on CUDA


def reduce_dim(n: int) -> int:
    """Launch size of a reducing kernel over n rows: whole blocks of REDUCE_BLOCK."""
    return -(-n // REDUCE_BLOCK) * REDUCE_BLOCK


@wp.func
def add_block_sum(solve: SolveControl, slot: int, term: float):
    """solve.scalars[slot] += the sum of every thread's term over the block (one atomic a block).
    Every thread of the block must reach it (no early return before)."""
    scalars = solve.scalars  # (a struct's field is no tile_atomic_add target; a local is)
    wp.tile_atomic_add(scalars, wp.tile_sum(wp.tile(term)), offset=slot)


@wp.func
def go_on(solve: SolveControl, capped: bool):
    """One thread, at the end of a round: go on (go[0] = 1) unless r.r <= tol^2 b.b (CG_TARGET) or
    capped (the iteration limit); files the count (SOLVE_ITERATIONS) and, going on, zeroes r.r for
    the next round's sum."""
    scalars = solve.scalars
    go = solve.go
    more = int(1)
    if scalars[CG_RR] <= scalars[CG_TARGET] or capped:
        more = 0
    go[0] = more
    scalars[SOLVE_ITERATIONS] = float(solve.iters[0])
    if more != 0:
        scalars[CG_RR] = 0.0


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
    r = alpha * row_product(i, x, system, nl)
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
    add_block_sum(solve, slot, rr)


@wp.kernel
def jacobi_finish_pair(
    max_iterations: int,
    # outputs
    solve: SolveControl,
):
    """One thread, after two sweeps: count them, stop on |r|^2 <= tol^2 |b|^2 (residual of the second
    sweep's input) or max_iterations."""
    iters = solve.iters
    if solve.go[0] == 0:
        return
    iters[0] = iters[0] + 2
    solve.scalars[JACOBI_RR_FIRST] = 0.0
    go_on(solve, iters[0] >= max_iterations)


# -- preconditioned conjugate gradients, with the scalars on the device (SolveControl) -------------


@wp.func
def diagonal_step(i: int, r_i: float, system: PPEArrays, cg: CGVectors):
    """z_i = r_i / A_ii, the diagonal preconditioner's row [Pa]; returns it."""
    z_i = r_i / system.diag[i]
    cg.z[i] = z_i
    return z_i


@wp.func
def add_residual_sums(solve: SolveControl, rr: float, diagonal: int, rz_slot: int, rz: float):
    """The block sums of a new residual: r.r into CG_RR and, with the diagonal preconditioner
    (diagonal != 0: the kernel gave z), r.z into rz_slot."""
    add_block_sum(solve, CG_RR, rr)
    if diagonal != 0:
        add_block_sum(solve, rz_slot, rz)


@wp.kernel
def cg_start(
    system: PPEArrays,
    diagonal: int,
    # outputs
    cg: CGVectors,
    solve: SolveControl,
):
    """r = b - A x (A x in cg.ad) for rows i < system.rows; accumulates r.r and b.b (scalars zeroed
    first); with diagonal != 0 (the diagonal preconditioner) also z = M^-1 r, d = z and r.z (other
    preconditioners give those after it). Launched over whole blocks (``reduce_dim``): every thread
    reaches the block sums."""
    i = wp.tid()
    rhs = system.rhs
    rz = float(0.0)
    rr = float(0.0)
    bb = float(0.0)
    if i < system.rows:
        r_i = rhs[i] - cg.ad[i]
        cg.r[i] = r_i
        rr = r_i * r_i
        bb = rhs[i] * rhs[i]
        if diagonal != 0:
            z_i = diagonal_step(i, r_i, system, cg)
            cg.d[i] = z_i
            rz = r_i * z_i
    add_residual_sums(solve, rr, diagonal, CG_RZ, rz)
    add_block_sum(solve, CG_BB, bb)


@wp.kernel
def cg_matvec_dot(
    system: PPEArrays,
    nl: NeighborList,
    # outputs
    cg: CGVectors,
    solve: SolveControl,
):
    """cg.ad = A d and scalars[CG_PAP] += d.Ad (rows i < system.rows; whole blocks, one atomic a block)."""
    if solve.go[0] == 0:
        return
    i = wp.tid()
    dad = float(0.0)
    if i < system.rows:
        a = row_product(i, cg.d, system, nl)
        cg.ad[i] = a
        dad = cg.d[i] * a
    add_block_sum(solve, CG_PAP, dad)


@wp.func
def cg_advance(i: int, scalars: wp.array(dtype=float), cg: CGVectors):
    """Row i of CG's update: x_i += alpha d_i, r_i -= alpha (A d)_i, alpha = r.z / d.Ad (0 when d.Ad
    is not positive); returns the new r_i."""
    pap = scalars[CG_PAP]
    alpha = float(0.0)
    if pap > 0.0:
        alpha = scalars[CG_RZ] / pap
    x = cg.x
    r = cg.r
    x[i] = x[i] + alpha * cg.d[i]
    r_i = r[i] - alpha * cg.ad[i]
    r[i] = r_i
    return r_i


@wp.kernel
def cg_update_xr(
    system: PPEArrays,
    diagonal: int,
    # outputs
    cg: CGVectors,
    solve: SolveControl,
):
    """alpha = r.z / d.Ad; x += alpha d; r -= alpha Ad; accumulates the new r.r and, with diagonal != 0
    (the diagonal preconditioner), z = M^-1 r and the new r.z (other preconditioners give those after it)."""
    if solve.go[0] == 0:
        return
    i = wp.tid()
    rz = float(0.0)
    rr = float(0.0)
    if i < system.rows:
        r_i = cg_advance(i, solve.scalars, cg)
        rr = r_i * r_i
        if diagonal != 0:
            rz = r_i * diagonal_step(i, r_i, system, cg)
    add_residual_sums(solve, rr, diagonal, CG_RZ_NEW, rz)


@wp.kernel
def cg_update_d(
    solve: SolveControl,
    # outputs
    cg: CGVectors,
):
    """d = z + beta d, beta = r.z_new / r.z."""
    if solve.go[0] == 0:
        return
    i = wp.tid()
    scalars = solve.scalars
    d = cg.d
    beta = float(0.0)
    if scalars[CG_RZ] > 0.0:
        beta = scalars[CG_RZ_NEW] / scalars[CG_RZ]
    d[i] = cg.z[i] + beta * d[i]


@wp.kernel
def cg_finish_iteration(
    max_iterations: int,
    # outputs
    solve: SolveControl,
):
    """One thread: rotate r.z, test |r|^2 <= tol^2 |b|^2, count, and zero the accumulators."""
    scalars = solve.scalars
    iters = solve.iters
    if solve.go[0] == 0:
        return
    iters[0] = iters[0] + 1
    scalars[CG_RZ] = scalars[CG_RZ_NEW]
    scalars[CG_PAP] = 0.0
    scalars[CG_RZ_NEW] = 0.0
    go_on(solve, iters[0] >= max_iterations)


@wp.kernel
def cg_set_target(
    tol_sq: float,
    max_iterations: int,
    # outputs
    solve: SolveControl,
):
    """One thread, after cg_start: the stopping threshold and whether to iterate at all."""
    scalars = solve.scalars
    scalars[CG_TARGET] = tol_sq * scalars[CG_BB]
    solve.iters[0] = 0
    go_on(solve, max_iterations <= 0)
