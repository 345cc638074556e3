"""SPH operators several stages share, over a particle's neighbour list with the corrected kernel
gradient ``B_i grad_w_ij`` (``geometry.compute_correction``; B = I without kernel correction).

- ``pressure_gradient``: the velocity correction (Eq. 11) and the shift's Taylor term (Eq. 16);
- ``velocity_gradient``: the Smagorinsky model (Eq. 8) and the shift's Taylor term.
"""

import warp as wp

from .common import NeighborList, Particles, SPHParams, kernel_grad_w, neighbor, pair_share

wp.set_module_options({"enable_backward": False})


@wp.func
def corrected_grad_w(b_i: wp.mat22, x_ij: wp.vec2, r_ij: float, params: SPHParams):
    """B_i grad_i W(x_ij) [1/m^3]."""
    return b_i * kernel_grad_w(x_ij, r_ij, params.h, params.w0)


@wp.func
def pressure_gradient(i: int, pa: Particles, nl: NeighborList, params: SPHParams):
    """Corrected <grad p / rho>_i = sum_j V_j (p_j - p_i)/rho B_i grad_w_ij [m/s^2] (air left out;
    a wall in the wet/dry band with its share of the volume, ``common.share``)."""
    x_i = pa.x[i]
    p_i = pa.p[i]
    b_i = pa.corr[i]
    g = wp.vec2(0.0, 0.0)
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        s_j = pair_share(nl, i, k, j, pa, params)
        if s_j <= 0.0:
            continue
        x_ij = x_i - pa.x[j]
        r_ij = wp.length(x_ij)
        if r_ij < params.h:
            g += (s_j * params.vol * (pa.p[j] - p_i)) * corrected_grad_w(b_i, x_ij, r_ij, params)
    return g / params.rho


@wp.func
def velocity_gradient(i: int, pa: Particles, nl: NeighborList, params: SPHParams):
    """Corrected <grad v>_i [1/s]: G[a, b] = d v_a / d x_b, over the pairs B_i is built from (air left
    out, a wall in the wet/dry band with its share): the walls above the water, summed against a B
    built without them, bent the gradient of a linear field by 21 % at the surface beside a wall
    (tests/test_operators.py)."""
    x_i = pa.x[i]
    v_i = pa.v[i]
    b_i = pa.corr[i]
    g = wp.mat22(0.0, 0.0, 0.0, 0.0)
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        s_j = pair_share(nl, i, k, j, pa, params)
        if s_j <= 0.0:
            continue
        x_ij = x_i - pa.x[j]
        r_ij = wp.length(x_ij)
        if r_ij < params.h:
            g += (s_j * params.vol) * wp.outer(pa.v[j] - v_i, corrected_grad_w(b_i, x_ij, r_ij, params))
    return g
