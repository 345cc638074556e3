"""Pressure Poisson equation (paper Eq. 9), matrix-free on the neighbour lists.

The unknowns are the pressures of the inner fluid particles and of the wetted wall particles. For
each such row i the operator is ``(A p)_i = sum_j a_ij (p_i - p_j)`` with
``a_ij = -2 V_j e_ij.(B grad_w_ij) / r_ij >= 0`` and the equation is ``A p = -rho div V*_i / dt``
(wall rows use the wall's V*, which carries the Neumann condition: ``boundary.py``).
``B`` is ``B_i`` (the paper's form, not symmetric: Jacobi) or ``(B_i + B_j)/2`` (symmetric
positive-definite: the form CG needs). Known pressures leave the unknowns: free-surface rows are
identity rows with ``p = 0``, dry-wall rows identity rows keeping their extrapolated value, and the
dummies carry the pressure of Eq. 18 set after the last solve (the wall pressure at step n, as the
paper writes it); their ``a_ij p_j`` moves to the right-hand side.

Linear consistency: with a truncated support (rows under the free surface) ``A`` does not vanish
on a linear field, ``A p_lin = c_i . grad p`` with ``c_i = sum_j a_ij x_ij``, and the solution
sags below hydrostatics; the surface then sinks. The right-hand side therefore carries
``c_i . <grad p>_i`` of the warm-start pressure, a lagged correction that keeps ``A`` symmetric
and makes hydrostatics an exact discrete solution.

Storage: ``diag`` (n_rows,) and ``offdiag`` (n_rows * max_neighbors,) aligned with the neighbour list.
"""

import warp as wp

from .common import ROW_KNOWN, ROW_UNKNOWN, SPHParams, kernel_grad_w, neighbor

wp.set_module_options({"enable_backward": False})


@wp.kernel
def assemble_ppe(
    x: wp.array(dtype=wp.vec2),
    v_star: wp.array(dtype=wp.vec2),
    p: wp.array(dtype=float),
    row_type: wp.array(dtype=wp.int32),
    corr: wp.array(dtype=wp.mat22),
    nbr: wp.array(dtype=wp.int32),
    nbr_count: wp.array(dtype=wp.int32),
    dt: wp.array(dtype=float),
    params: SPHParams,
    # outputs
    diag: wp.array(dtype=float),
    offdiag: wp.array(dtype=float),
    rhs: wp.array(dtype=float),
    div_v: wp.array(dtype=float),
):
    """Weights, right-hand side [Pa/m^2] and div V* [1/s] of every row (fluid and wall, i < n_rows)."""
    i = wp.tid()
    cap = params.max_neighbors
    n = nbr_count[i]
    if row_type[i] != ROW_UNKNOWN:
        diag[i] = 1.0
        rhs[i] = 0.0
        if row_type[i] == ROW_KNOWN:
            rhs[i] = p[i]
        div_v[i] = 0.0
        for k in range(n):
            offdiag[i * cap + k] = 0.0
        return
    x_i = x[i]
    v_i = v_star[i]
    p_i = p[i]
    b_i = corr[i]
    d = float(0.0)
    known = float(0.0)
    div = float(0.0)
    c_i = wp.vec2(0.0, 0.0)  # sum_j a_ij x_ij: zero in a full support
    grad_p = wp.vec2(0.0, 0.0)  # <grad p>_i of the warm-start pressure
    for k in range(n):
        j = neighbor(nbr, i, k, cap)
        x_ij = x_i - x[j]
        r_ij = wp.length(x_ij)
        a_ij = float(0.0)
        if r_ij < params.h and r_ij > 0.0:
            grad_w_ij = b_i * kernel_grad_w(x_ij, r_ij, params.h, params.w0)
            div += params.vol * wp.dot(v_star[j] - v_i, grad_w_ij)
            grad_p += (params.vol * (p[j] - p_i)) * grad_w_ij
            e_ij = x_ij / r_ij
            if params.symmetric_laplacian != 0 and j < params.n_rows:
                grad_w_ij = 0.5 * (b_i + corr[j]) * kernel_grad_w(x_ij, r_ij, params.h, params.w0)
            a_ij = wp.max(-2.0 * params.vol * wp.dot(e_ij, grad_w_ij) / r_ij, 0.0)
        d += a_ij
        c_i += a_ij * x_ij
        o = float(0.0)
        if j >= params.n_rows:
            known += a_ij * p[j]  # dummy
        elif row_type[j] == ROW_UNKNOWN:
            o = a_ij
        else:
            known += a_ij * p[j]  # free surface (0) or dry wall
        offdiag[i * cap + k] = o
    diag[i] = d
    div_v[i] = div
    rhs[i] = -params.rho * div / dt[0] + known + wp.dot(c_i, grad_p)


@wp.kernel
def ppe_matvec(
    diag: wp.array(dtype=float),
    offdiag: wp.array(dtype=float),
    nbr: wp.array(dtype=wp.int32),
    nbr_count: wp.array(dtype=wp.int32),
    cap: int,
    x: wp.array(dtype=float),
    y: wp.array(dtype=float),
    alpha: float,
    beta: float,
    # outputs
    z: wp.array(dtype=float),
):
    """z = alpha A x + beta y (Warp's LinearOperator convention)."""
    i = wp.tid()
    s = diag[i] * x[i]
    for k in range(nbr_count[i]):
        o = offdiag[i * cap + k]
        if o != 0.0:
            s -= o * x[nbr[i * cap + k]]
    r = alpha * s
    if beta != 0.0:
        r += beta * y[i]
    z[i] = r


@wp.kernel
def jacobi_sweep(
    diag: wp.array(dtype=float),
    offdiag: wp.array(dtype=float),
    nbr: wp.array(dtype=wp.int32),
    nbr_count: wp.array(dtype=wp.int32),
    cap: int,
    rhs: wp.array(dtype=float),
    p_in: wp.array(dtype=float),
    omega: float,
    # outputs
    p_out: wp.array(dtype=float),
    res_sq: wp.array(dtype=float),
):
    """One damped Jacobi sweep p <- (1-w) p + w (b + sum_j o_ij p_j) / d; res_sq[0] += r_i^2 of p_in."""
    i = wp.tid()
    s = rhs[i]
    for k in range(nbr_count[i]):
        o = offdiag[i * cap + k]
        if o != 0.0:
            s += o * p_in[nbr[i * cap + k]]
    p_i = p_in[i]
    r = s - diag[i] * p_i
    wp.atomic_add(res_sq, 0, r * r)
    p_out[i] = p_i + omega * r / diag[i]


@wp.kernel
def sum_squares(a: wp.array(dtype=float), out: wp.array(dtype=float)):
    """out[0] += sum a_i^2."""
    i = wp.tid()
    wp.atomic_add(out, 0, a[i] * a[i])


@wp.kernel
def inverse_diagonal(diag: wp.array(dtype=float), inv_diag: wp.array(dtype=float)):
    """Jacobi preconditioner of CG: 1 / A_ii."""
    i = wp.tid()
    inv_diag[i] = 1.0 / diag[i]
