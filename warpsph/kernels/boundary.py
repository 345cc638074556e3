"""Wall and dummy particles: their pressure (the Neumann condition, paper Eq. 18) and velocity.

The pressure gradient at a wall is ``grad p = rho (g - dV_wall/dt)`` (viscous term neglected, as the
paper suggests). Submerged wall particles take it from their fluid neighbours, dummies from their
wall particle (Eq. 18); walls above the surface count as air (p = 0).
"""

import warp as wp

from .common import FLUID, ROW_UNKNOWN, NeighborList, Particles, SPHParams, StepInputs, kernel_w, neighbor, sight_of

wp.set_module_options({"enable_backward": False})

# the tank's state of the coming step, tank (3,) vec2 (x components; y = 0); the schedule holds
# TANK_SLOTS entries a step in the same order
TANK_DISPLACEMENT = wp.constant(0)  # [m]
TANK_VELOCITY = wp.constant(1)  # [m/s]
TANK_ACCELERATION = wp.constant(2)  # [m/s^2]
TANK_SLOTS = wp.constant(3)


@wp.kernel
def extrapolate_wall_pressure(
    pa: Particles,
    nl: NeighborList,
    step: StepInputs,
    params: SPHParams,
    # outputs
    p: wp.array(dtype=float),
):
    """p_wall = sum_j W_wj (p_j + rho (g - a).(x_w - x_j)) / sum_j W_wj over fluid j [Pa], into p
    (pa.p's array: the fluid's read, the walls' written); g - a: step.wall_force[0].

    Launch over the wall particles (n_fluid <= i < n_rows). A wall above the free surface counts
    as air: p = 0. Below it, the hydrostatic extension carries on linearly across the surface level,
    so the surface particles beside the wall see the same linear field as those in mid-tank.
    """
    i = params.n_fluid + wp.tid()
    x = pa.x
    if pa.row_type[i] != ROW_UNKNOWN:
        p[i] = 0.0
        return
    x_i = x[i]
    f = step.wall_force[0]
    num = float(0.0)
    den = float(0.0)
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        if pa.kind[j] == FLUID:
            x_ij = x_i - x[j]
            r_ij = wp.length(x_ij)
            if r_ij < params.h:
                w = sight_of(nl, i, k) * kernel_w(r_ij, params.h, params.w0)
                num += w * (p[j] + params.rho * wp.dot(f, x_ij))
                den += w
    value = float(0.0)
    if den > 0.0:
        value = num / den
    p[i] = value


@wp.kernel
def update_dummy_pressure(
    x: wp.array(dtype=wp.vec2),
    dummy_wall: wp.array(dtype=wp.int32),
    step: StepInputs,
    params: SPHParams,
    # outputs
    p: wp.array(dtype=float),
):
    """Paper Eq. 18: p_dummy = p_wall + rho (g - dV_wall/dt).(x_dummy - x_wall) [Pa].

    dummy_wall: wall particle of each dummy, shape (n_dummy,); step.wall_force[0] = g - a_wall [m/s^2].
    Launch over the dummies (i >= n_rows).
    """
    k = wp.tid()
    d = params.n_rows + k
    w = dummy_wall[k]
    p[d] = p[w] + params.rho * wp.dot(step.wall_force[0], x[d] - x[w])


@wp.kernel
def wall_intermediate_velocity(
    pa: Particles,
    wall_normal: wp.array(dtype=wp.vec2),
    nl: NeighborList,
    step: StepInputs,
    params: SPHParams,
    # outputs
    v_star: wp.array(dtype=wp.vec2),
):
    """V* of a wall particle [m/s] (launch over n_wall; after the fluid's predictor).

    Normal part: (V_wall + dt (g - a_wall)).n, the Neumann condition dp/dn = rho (g - a).n carried
    by the divergence of V* (with V*_wall = V_wall alone the wall adds a spurious source: measured,
    an 11 % steeper hydrostatic gradient at 15 rows). Tangential part: the fluid's, interpolated, so
    that fluid sliding along the wall or falling away from it sees no divergence, hence no suction.
    wall_normal: (n_wall,); reads v_star of the fluid (the predictor's), writes the walls'.
    """
    k = wp.tid()
    x = pa.x
    v = pa.v
    dt = step.dt
    wall_force = step.wall_force
    i = params.n_fluid + k
    n = wall_normal[k]
    v_n = wp.dot(v[i] + dt[0] * wall_force[0], n)
    num = wp.vec2(0.0, 0.0)
    den = float(0.0)
    for q in range(nl.count[i]):
        j = neighbor(nl, i, q)
        if pa.kind[j] == FLUID:
            r = wp.length(x[i] - x[j])
            if r < params.h:
                w = sight_of(nl, i, q) * kernel_w(r, params.h, params.w0)
                num += w * v_star[j]
                den += w
    v_t = v[i] + dt[0] * wall_force[0]
    if den > 0.0:
        v_t = num / den
    v_star[i] = v_t - wp.dot(v_t, n) * n + v_n * n


@wp.kernel
def dummy_intermediate_velocity(
    dummy_wall: wp.array(dtype=wp.int32),
    params: SPHParams,
    # outputs
    v_star: wp.array(dtype=wp.vec2),
):
    """A dummy moves with its wall particle: V*_dummy = V*_wall (launch over n_dummy)."""
    k = wp.tid()
    v_star[params.n_rows + k] = v_star[dummy_wall[k]]


@wp.kernel
def zero_known_rows(row_type: wp.array(dtype=wp.int32), p: wp.array(dtype=float)):
    """p = 0 on free-surface particles and on walls above the surface, before a solve (i < n_rows)."""
    i = wp.tid()
    if row_type[i] != ROW_UNKNOWN:
        p[i] = 0.0


@wp.kernel
def clamp_negative_pressure(p: wp.array(dtype=float)):
    """p = max(p, 0) on the fluid [Pa]: the liquid takes no tension (no cavitation model).

    Without it a thinning, fast film (the dam-break toe) solves to large negative pressures that
    pull it into the bottom wall and then blow up (measured: -1.4 kPa at the toe at t = 0.105 s, a
    blow-up at 0.14 s with 59 kPa spikes).
    """
    i = wp.tid()
    p[i] = wp.max(p[i], 0.0)


@wp.kernel
def apply_tank_motion(
    tank: wp.array(dtype=wp.vec2),
    gravity: wp.vec2,
    tank_frame: int,
    params: SPHParams,
    # outputs
    v: wp.array(dtype=wp.vec2),
    step: StepInputs,
):
    """Tank kinematics of the coming step: tank (3,) at t + dt, slots TANK_DISPLACEMENT [m],
    TANK_VELOCITY [m/s], TANK_ACCELERATION [m/s^2]; gravity [m/s^2]. Launch over the boundary
    particles (i >= n_fluid): their velocity v, and step's tank_offset, wall_velocity, body_force
    and wall_force.

    Inertial frame: walls and dummies move with the tank; the fluid feels gravity; the Neumann
    condition uses g - a. Tank frame: walls stay; the fluid feels g - a (the inertial force -x'').
    """
    k = wp.tid()
    tank_offset = step.tank_offset
    wall_velocity = step.wall_velocity
    body_force = step.body_force
    wall_force = step.wall_force
    a = tank[TANK_ACCELERATION]
    if tank_frame != 0:
        v[params.n_fluid + k] = wp.vec2(0.0, 0.0)
    else:
        v[params.n_fluid + k] = tank[TANK_VELOCITY]
    if k == 0:
        wall_force[0] = gravity - a
        if tank_frame != 0:
            tank_offset[0] = wp.vec2(0.0, 0.0)
            wall_velocity[0] = wp.vec2(0.0, 0.0)
            body_force[0] = gravity - a
        else:
            tank_offset[0] = tank[TANK_DISPLACEMENT]
            wall_velocity[0] = tank[TANK_VELOCITY]
            body_force[0] = gravity


@wp.kernel
def move_boundary(
    x0: wp.array(dtype=wp.vec2),
    tank_offset: wp.array(dtype=wp.vec2),
    params: SPHParams,
    # outputs
    x: wp.array(dtype=wp.vec2),
):
    """Walls and dummies at their rest position plus the tank's displacement [m] (i >= n_fluid)."""
    k = wp.tid()
    x[params.n_fluid + k] = x0[k] + tank_offset[0]
