"""Per-particle geometry of the neighbourhood: Bonet-Lok correction tensor, div r, PPE row types.

One pass computes ``M_i = sum_j V_j x_ij (x) grad_w_ij`` (uncorrected). Then
``B_i = -M_i^-1`` (Bonet & Lok 1999; B = I in a full support) and ``div r_i = -trace(M_i)``,
which is div r with the UNcorrected gradient: with B applied it would be identically 2 and detect
nothing. A wall particle is a PPE unknown when wetted (its pressure, last solved or extrapolated,
above ``wet_pressure``, half a spacing of hydrostatic head); a dry one, above the free surface,
takes the fluid's pressure field extended linearly (``boundary.extrapolate_wall_pressure``).
"""

import warp as wp

from .common import ROW_KNOWN, ROW_UNKNOWN, ROW_ZERO, SPHParams, kernel_grad_w, neighbor

wp.set_module_options({"enable_backward": False})


@wp.kernel
def compute_geometry(
    x: wp.array(dtype=wp.vec2),
    p: wp.array(dtype=float),
    nbr: wp.array(dtype=wp.int32),
    nbr_count: wp.array(dtype=wp.int32),
    params: SPHParams,
    # outputs
    corr: wp.array(dtype=wp.mat22),
    div_r: wp.array(dtype=float),
    row_type: wp.array(dtype=wp.int32),
):
    """For all particles (dummies too: their pair terms enter the pressure equation).

    corr: B_i [-], shape (n,); div_r [-], shape (n,);
    row_type: fluid ROW_ZERO (free surface, p = 0) or ROW_UNKNOWN; wall ROW_KNOWN (dry) or ROW_UNKNOWN.
    """
    i = wp.tid()
    x_i = x[i]
    m = wp.mat22(0.0, 0.0, 0.0, 0.0)
    for k in range(nbr_count[i]):
        j = neighbor(nbr, i, k, params.max_neighbors)
        x_ij = x_i - x[j]
        r_ij = wp.length(x_ij)
        if r_ij < params.h:
            grad_w_ij = kernel_grad_w(x_ij, r_ij, params.h, params.w0)
            m += params.vol * wp.outer(x_ij, grad_w_ij)
    div = -(m[0, 0] + m[1, 1])
    div_r[i] = div
    b = wp.identity(n=2, dtype=float)
    det = wp.determinant(m)
    # a near-singular M (a few scattered neighbours) keeps the plain gradient
    if params.kernel_correction != 0 and wp.abs(det) > 0.05:
        b = -wp.inverse(m)
    corr[i] = b
    rt = ROW_UNKNOWN
    if i < params.n_fluid:
        if div < params.fs_threshold:
            rt = ROW_ZERO
    elif p[i] <= params.wet_pressure:
        rt = ROW_KNOWN
    if i < params.n_rows:
        row_type[i] = rt
