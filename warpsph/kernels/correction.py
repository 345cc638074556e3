"""Velocity correction by the pressure gradient (paper Eq. 11) and drift (Eq. 12)."""

import warp as wp

from .common import SPHParams, is_air, kernel_grad_w, neighbor

wp.set_module_options({"enable_backward": False})


@wp.func
def pressure_gradient(
    i: int,
    x: wp.array(dtype=wp.vec2),
    p: wp.array(dtype=float),
    kind: wp.array(dtype=wp.int32),
    row_type: wp.array(dtype=wp.int32),
    dummy_wall: wp.array(dtype=wp.int32),
    corr: wp.array(dtype=wp.mat22),
    nbr: wp.array(dtype=wp.int32),
    nbr_count: wp.array(dtype=wp.int32),
    params: SPHParams,
):
    """Corrected <grad p / rho>_i = sum_j V_j (p_j - p_i)/rho B_i grad_w_ij [m/s^2] (air left out)."""
    x_i = x[i]
    p_i = p[i]
    b_i = corr[i]
    g = wp.vec2(0.0, 0.0)
    for k in range(nbr_count[i]):
        j = neighbor(nbr, i, k, params.max_neighbors)
        if is_air(j, kind, row_type, dummy_wall, params):
            continue
        x_ij = x_i - x[j]
        r_ij = wp.length(x_ij)
        if r_ij < params.h:
            g += (params.vol * (p[j] - p_i)) * (b_i * kernel_grad_w(x_ij, r_ij, params.h, params.w0))
    return g / params.rho


@wp.kernel
def correct_and_drift(
    p: wp.array(dtype=float),
    kind: wp.array(dtype=wp.int32),
    row_type: wp.array(dtype=wp.int32),
    dummy_wall: wp.array(dtype=wp.int32),
    v_star: wp.array(dtype=wp.vec2),
    corr: wp.array(dtype=wp.mat22),
    nbr: wp.array(dtype=wp.int32),
    nbr_count: wp.array(dtype=wp.int32),
    dt: wp.array(dtype=float),
    params: SPHParams,
    # outputs
    x: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    x_new: wp.array(dtype=wp.vec2),
):
    """V^{n+1} = V* - dt <grad p/rho>; r^{n+1} = r^n + dt V^{n+1}, fluid only.

    Writes the new position to x_new (neighbours still read x); the caller copies it back.
    """
    i = wp.tid()
    v_new = v_star[i] - dt[0] * pressure_gradient(i, x, p, kind, row_type, dummy_wall, corr, nbr, nbr_count, params)
    v[i] = v_new
    x_new[i] = x[i] + dt[0] * v_new


@wp.kernel
def keep_inside_tank(
    tank_offset: wp.array(dtype=wp.vec2),
    tank_length: float,
    params: SPHParams,
    # outputs
    x_new: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    contacts: wp.array(dtype=wp.int32),
):
    """Impermeability backstop: a fluid particle closer than dx/4 to a tank wall is put back at dx/4
    and loses its velocity into the wall [m, m/s]. contacts[0] counts these events.

    The pressure solve keeps particles off the walls; a thin, fast film (the dam-break toe, where
    every particle is a free-surface particle and carries no divergence constraint) can still be
    driven into the wall row in a few steps. The count goes into summary.json.
    """
    i = wp.tid()
    q = x_new[i] - tank_offset[0]
    u = v[i]
    gap = 0.25 * params.dx
    hit = int(0)
    if q[0] < gap:
        q = wp.vec2(gap, q[1])
        u = wp.vec2(wp.max(u[0], 0.0), u[1])
        hit = 1
    if q[0] > tank_length - gap:
        q = wp.vec2(tank_length - gap, q[1])
        u = wp.vec2(wp.min(u[0], 0.0), u[1])
        hit = 1
    if q[1] < gap:
        q = wp.vec2(q[0], gap)
        u = wp.vec2(u[0], wp.max(u[1], 0.0))
        hit = 1
    if hit != 0:
        x_new[i] = q + tank_offset[0]
        v[i] = u
        wp.atomic_add(contacts, 0, 1)
