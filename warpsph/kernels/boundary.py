"""Wall and dummy particles: the Neumann pressure condition (paper Eq. 18) and wall kinematics."""

import warp as wp

from .common import SPHParams, kernel_w

wp.set_module_options({"enable_backward": False})


@wp.kernel
def update_dummy_pressure(
    x: wp.array(dtype=wp.vec2),
    dummy_wall: wp.array(dtype=wp.int32),
    wall_force: wp.array(dtype=wp.vec2),
    params: SPHParams,
    first_dummy: int,
    # outputs
    p: wp.array(dtype=float),
):
    """p_dummy = p_wall + rho (g - dV_wall/dt).(x_dummy - x_wall) [Pa].

    dummy_wall: index of each dummy's wall particle, shape (n_dummy,); wall_force[0]: g - a_wall [m/s^2].
    The viscous term of Eq. 18 is neglected (as the paper suggests).
    """
    k = wp.tid()
    d = first_dummy + k
    w = dummy_wall[k]
    p[d] = p[w] + params.rho * wp.dot(wall_force[0], x[d] - x[w])


@wp.kernel
def flag_row_pressure(row_type: wp.array(dtype=wp.int32), p: wp.array(dtype=float)):
    """Zero the pressure of Dirichlet rows (free surface, dry walls) before a Jacobi solve."""
    i = wp.tid()
    if row_type[i] != 0:
        p[i] = 0.0


@wp.kernel
def wall_intermediate_velocity(
    v: wp.array(dtype=wp.vec2),
    wall_force: wp.array(dtype=wp.vec2),
    dt: wp.array(dtype=float),
    first_wall: int,
    # outputs
    v_star: wp.array(dtype=wp.vec2),
):
    """V*_wall = V_wall + dt (g - a_wall) for walls and dummies [m/s].

    With this, div V* near a wall already holds the Neumann condition dp/dn = rho (g - a).n: a fluid
    at rest has div V* = 0 and the pressure solve returns hydrostatics exactly. With V*_wall = V_wall
    the wall layer would add a spurious source (an 11 % steeper hydrostatic gradient at 15 rows).
    """
    k = wp.tid()
    i = first_wall + k
    v_star[i] = v[i] + dt[0] * wall_force[0]


@wp.kernel
def extrapolate_wall_pressure(
    x: wp.array(dtype=wp.vec2),
    p: wp.array(dtype=float),
    kind: wp.array(dtype=wp.int32),
    nbr: wp.array(dtype=wp.int32),
    nbr_count: wp.array(dtype=wp.int32),
    wall_force: wp.array(dtype=wp.vec2),
    params: SPHParams,
    p_wall: wp.array(dtype=float),
):
    k = wp.tid()
    i = params.n_fluid + k
    num = float(0.0)
    den = float(0.0)
    for q in range(nbr_count[i]):
        j = nbr[i * params.max_neighbors + q]
        if kind[j] == 0:
            x_ij = x[i] - x[j]
            r = wp.length(x_ij)
            if r < params.h:
                w = kernel_w(r, params.h, params.w0)
                num += w * (p[j] + params.rho * wp.dot(wall_force[0], x_ij))
                den += w
    val = float(0.0)
    if den > 0.0:
        val = num / den
    p_wall[k] = val


@wp.kernel
def copy_wall_pressure(p_wall: wp.array(dtype=float), first: int, p: wp.array(dtype=float)):
    k = wp.tid()
    p[first + k] = p_wall[k]
