"""Velocity correction by the pressure gradient (paper Eq. 11), drift (Eq. 12), and the two guards of
impermeability: fluid-fluid collisions (optional) and the wall backstop."""

import warp as wp

from .common import FLUID, ROW_UNKNOWN, SPHParams, is_air, kernel_grad_w, neighbor
from .neighbors import ThinPlate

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
        j = neighbor(nbr, i, k, params)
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
def collide_and_drift(
    x: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    kind: wp.array(dtype=wp.int32),
    nbr: wp.array(dtype=wp.int32),
    nbr_count: wp.array(dtype=wp.int32),
    dt: wp.array(dtype=float),
    params: SPHParams,
    # outputs
    v_out: wp.array(dtype=wp.vec2),
    x_new: wp.array(dtype=wp.vec2),
):
    """Collisions of fluid pairs, then drift (replaces the drift of ``correct_and_drift``).

    A fluid pair whose positions after this step, x + dt V^{n+1}, would lie nearer than
    ``collision_distance`` and which is closing loses its closing speed, keeping the share
    ``collision_restitution`` of it reversed (the collision model of MPS: Lee et al. 2011). Free-surface
    particles carry p = 0, so nothing else stops two of them from meeting. Equal masses: momentum
    is kept. The drift of ``correct_and_drift`` is then done again here (one cheap line, kept so
    that the stage costs nothing when collisions are off).
    v: V^{n+1} [m/s] of the correction; v_out: after the collisions; x_new = x + dt v_out [m].
    """
    i = wp.tid()
    d = dt[0]
    x_i = x[i]
    v_i = v[i]
    y_i = x_i + d * v_i
    dv = wp.vec2(0.0, 0.0)
    k_coll = 0.5 * (1.0 + params.collision_restitution)
    for k in range(nbr_count[i]):
        j = neighbor(nbr, i, k, params)
        if j == i or kind[j] != FLUID:
            continue
        y_ij = y_i - (x[j] + d * v[j])
        r_ij = wp.length(y_ij)
        if r_ij < params.collision_distance and r_ij > 0.0:
            e_ij = y_ij / r_ij
            u = wp.dot(v_i - v[j], e_ij)
            if u < 0.0:
                dv -= (k_coll * u) * e_ij
    v_new = v_i + dv
    v_out[i] = v_new
    x_new[i] = x_i + d * v_new


@wp.func
def count_contacts(contacts: wp.array(dtype=wp.int32), hit: int, escaped: int, inner: bool):
    """The backstop's counts: contacts[0] put back, contacts[1] of them inner fluid, contacts[2]
    through a wall."""
    if escaped != 0:
        wp.atomic_add(contacts, 2, 1)
    if hit != 0:
        wp.atomic_add(contacts, 0, 1)
        if inner:
            wp.atomic_add(contacts, 1, 1)


@wp.kernel
def keep_inside_tank(
    row_type: wp.array(dtype=wp.int32),
    tank_offset: wp.array(dtype=wp.vec2),
    wall_velocity: wp.array(dtype=wp.vec2),
    tank_length: float,
    tank_lid: float,
    baffles: wp.array(dtype=wp.vec4),
    params: SPHParams,
    # outputs
    x_new: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    contacts: wp.array(dtype=wp.int32),
):
    """Impermeability backstop [m, m/s]. A fluid particle nearer a tank wall than the lattice puts it
    (dx/2) loses its velocity into the wall (relative to the wall, wall_velocity[0]); one nearer than
    dx/4 is put back at dx/4. contacts[0] counts the particles put back, contacts[1] those of them that
    are inner fluid (row_type ROW_UNKNOWN): a free-surface particle carries no divergence constraint
    and lands on a wall in a splash, an inner one means the projection let the fluid into the wall.
    contacts[2] counts the particles whose new position, before the put-back, lies in a solid (past
    a tank face or inside a baffle's faces): the fluid went through a wall and only the backstop
    holds it (the guard ``max_outside_fraction`` reads this count, not the positions after it).

    The pressure solve keeps the inner fluid off the walls, but a free-surface particle carries no
    divergence constraint: a thin, fast film (the dam-break toe) falls onto the bottom with nothing
    to stop it but hydrostatic support. The count goes into summary.json.
    """
    i = wp.tid()
    q = x_new[i] - tank_offset[0]
    w = wall_velocity[0]
    u = v[i] - w  # relative to the walls
    near = 0.5 * params.dx
    gap = 0.25 * params.dx
    hit = int(0)
    escaped = int(0)
    if q[0] < 0.0 or q[0] > tank_length or q[1] < 0.0 or q[1] > tank_lid:
        escaped = 1
    if q[0] < near:
        u = wp.vec2(wp.max(u[0], 0.0), u[1])
        if q[0] < gap:
            q = wp.vec2(gap, q[1])
            hit = 1
    if q[0] > tank_length - near:
        u = wp.vec2(wp.min(u[0], 0.0), u[1])
        if q[0] > tank_length - gap:
            q = wp.vec2(tank_length - gap, q[1])
            hit = 1
    if q[1] < near:
        u = wp.vec2(u[0], wp.max(u[1], 0.0))
        if q[1] < gap:
            q = wp.vec2(q[0], gap)
            hit = 1
    if q[1] > tank_lid - near:
        u = wp.vec2(u[0], wp.min(u[1], 0.0))
        if q[1] > tank_lid - gap:
            q = wp.vec2(q[0], tank_lid - gap)
            hit = 1
    for b in range(baffles.shape[0]):  # (x0, y0, x1, y1) in the tank frame: the same, from outside
        r = baffles[b]
        if q[0] > r[0] and q[0] < r[2] and q[1] > r[1] and q[1] < r[3]:
            escaped = 1
        if q[0] > r[0] - near and q[0] < r[2] + near and q[1] > r[1] - near and q[1] < r[3] + near:
            d_left = q[0] - (r[0] - near)
            d_right = (r[2] + near) - q[0]
            d_down = q[1] - (r[1] - near)
            d_up = (r[3] + near) - q[1]
            m = wp.min(wp.min(d_left, d_right), wp.min(d_down, d_up))
            if m == d_left:
                u = wp.vec2(wp.min(u[0], 0.0), u[1])
                if q[0] > r[0] - gap:
                    q = wp.vec2(r[0] - gap, q[1])
                    hit = 1
            elif m == d_right:
                u = wp.vec2(wp.max(u[0], 0.0), u[1])
                if q[0] < r[2] + gap:
                    q = wp.vec2(r[2] + gap, q[1])
                    hit = 1
            elif m == d_down:
                u = wp.vec2(u[0], wp.min(u[1], 0.0))
                if q[1] > r[1] - gap:
                    q = wp.vec2(q[0], r[1] - gap)
                    hit = 1
            else:
                u = wp.vec2(u[0], wp.max(u[1], 0.0))
                if q[1] < r[3] + gap:
                    q = wp.vec2(q[0], r[3] + gap)
                    hit = 1
    x_new[i] = q + tank_offset[0]
    v[i] = u + w
    count_contacts(contacts, hit, escaped, row_type[i] == ROW_UNKNOWN)


@wp.kernel
def keep_off_thin_plates(
    x_old: wp.array(dtype=wp.vec2),
    row_type: wp.array(dtype=wp.int32),
    tank_offset: wp.array(dtype=wp.vec2),
    wall_velocity: wp.array(dtype=wp.vec2),
    plates: wp.array(dtype=ThinPlate),
    params: SPHParams,
    # outputs
    x_new: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    contacts: wp.array(dtype=wp.int32),
):
    """keep_inside_tank for thin plates, whose two faces may be one line: the face a particle must
    stay off is the one on the side it was on at the start of the step (x_old [m]), not the nearest.
    Beside the plate (within its length), a particle nearer that face than dx/2 loses its
    velocity into it, one nearer than dx/4 (or past it) is put back at dx/4 and counted; one whose
    step took it past the mid-line counts as through a wall (contacts[2]). Over a plate of some
    thickness, a particle that was past its end stays off the end face the same way."""
    i = wp.tid()
    o = tank_offset[0]
    q = x_new[i] - o
    q0 = x_old[i] - o
    w = wall_velocity[0]
    u = v[i] - w
    near = 0.5 * params.dx
    gap = 0.25 * params.dx
    hit = int(0)
    escaped = int(0)
    for k in range(plates.shape[0]):
        pl = plates[k]
        r = pl.rect
        a = pl.axis
        b = 1 - a
        lo = r[a]
        hi = r[a + 2]
        over = q[a] > lo and q[a] < hi  # over a plate of some thickness: its end faces
        if over and q0[b] >= r[b + 2] and q[b] < r[b + 2] + near:
            if u[b] < 0.0:
                u[b] = 0.0
            if q[b] < r[b + 2] + gap:
                q[b] = r[b + 2] + gap
                hit = 1
        elif over and q0[b] <= r[b] and q[b] > r[b] - near:
            if u[b] > 0.0:
                u[b] = 0.0
            if q[b] > r[b] - gap:
                q[b] = r[b] - gap
                hit = 1
        elif q[b] > r[b] and q[b] < r[b + 2]:  # beside it: stay on the side it was on
            if q0[a] < pl.mid:
                if q[a] > lo - near:
                    if u[a] > 0.0:
                        u[a] = 0.0
                    if q[a] > pl.mid:
                        escaped = 1
                    if q[a] > lo - gap:
                        q[a] = lo - gap
                        hit = 1
            else:
                if q[a] < hi + near:
                    if u[a] < 0.0:
                        u[a] = 0.0
                    if q[a] < pl.mid:
                        escaped = 1
                    if q[a] < hi + gap:
                        q[a] = hi + gap
                        hit = 1
    x_new[i] = q + o
    v[i] = u + w
    count_contacts(contacts, hit, escaped, row_type[i] == ROW_UNKNOWN)
