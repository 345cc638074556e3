"""Velocity correction by the pressure gradient (paper Eq. 11), drift (Eq. 12), and the two guards of
impermeability: fluid-fluid collisions (optional) and the wall backstop."""

import warp as wp

from .common import FLUID, ROW_UNKNOWN, NeighborList, Particles, SPHParams, StepInputs, neighbor
from .neighbors import ThinPlate
from .operators import pressure_gradient

wp.set_module_options({"enable_backward": False})

# the backstop's counters, contacts (3,) int32
CONTACTS_PUT_BACK = wp.constant(0)  # particles put back off a wall
CONTACTS_INNER = wp.constant(1)  # ... of them inner fluid (row_type ROW_UNKNOWN)
CONTACTS_THROUGH = wp.constant(2)  # particles whose step ended in a solid (through a wall)
CONTACTS_CLIPPED = wp.constant(3)  # particles whose wall-ward velocity the backstop took (within wall_clip)
CONTACTS_COLLIDED = wp.constant(4)  # particles whose velocity a pair collision changed
CONTACTS_SPRUNG = wp.constant(5)  # particles the wall spring pushed (within wall_spring_reach of a face)
N_CONTACTS = 6
# the kinetic energy the crutches took out [J/m, per unit depth], removed (3,) float64
REMOVED_BACKSTOP = wp.constant(0)
REMOVED_COLLISIONS = wp.constant(1)
REMOVED_SPRING = wp.constant(2)  # negative where the spring gave more than it took
N_REMOVED = 3


@wp.struct
class Tank:
    """The solids the backstop keeps the fluid off (the solver builds it once): the tank's faces
    x = 0, x = length, y = 0, y = lid [m] (lid 1e30 for an open tank), the baffles' solid faces
    (x0, y0, x1, y1) [m] (not the thin plates), shape (n_baffles,), and the thin plates, all in the
    tank frame."""

    length: float
    lid: float
    baffles: wp.array(dtype=wp.vec4)
    plates: wp.array(dtype=ThinPlate)


@wp.struct
class Backstop:
    """What the backstop corrects and counts (the solver builds it once per state): x_new the
    fluid's positions at the end of the step [m], (n_fluid,); v the velocities [m/s], (n,);
    row_type, (n_rows,); contacts the counts (N_CONTACTS,) int32 (slots CONTACTS_*); removed the
    kinetic energy the backstop and the collisions took out [J/m], (N_REMOVED,) float64 (slots
    REMOVED_*); mass a fluid particle's mass per unit depth, rho dx^2 [kg/m]."""

    x_new: wp.array(dtype=wp.vec2)
    v: wp.array(dtype=wp.vec2)
    row_type: wp.array(dtype=wp.int32)
    contacts: wp.array(dtype=wp.int32)
    removed: wp.array(dtype=wp.float64)
    mass: float


@wp.kernel
def correct_and_drift(
    pa: Particles,
    nl: NeighborList,
    v_star: wp.array(dtype=wp.vec2),
    step: StepInputs,
    params: SPHParams,
    # outputs
    v: wp.array(dtype=wp.vec2),
    x_new: wp.array(dtype=wp.vec2),
):
    """V^{n+1} = V* - dt <grad p/rho> [m/s] into v (pa.v's array); r^{n+1} = r^n + dt V^{n+1} [m],
    fluid only, into x_new (neighbours still read pa.x); the caller copies it back."""
    i = wp.tid()
    dt = step.dt[0]
    v_new = v_star[i] - dt * pressure_gradient(i, pa, nl, params)
    v[i] = v_new
    x_new[i] = pa.x[i] + dt * v_new


@wp.kernel
def collide_and_drift(
    pa: Particles,
    nl: NeighborList,
    step: StepInputs,
    params: SPHParams,
    # outputs
    v_out: wp.array(dtype=wp.vec2),
    x_new: wp.array(dtype=wp.vec2),
    fix: Backstop,
):
    """Collisions of fluid pairs, then drift (replaces the drift of ``correct_and_drift``).

    A fluid pair whose positions after this step, x + dt V^{n+1}, would lie nearer than
    ``collision_distance`` and which is closing loses its closing speed, keeping the share
    ``collision_restitution`` of it reversed (the collision model of MPS: Lee et al. 2011). Free-surface
    particles carry p = 0, so nothing else stops two of them from meeting. Equal masses: momentum
    is kept. The drift of ``correct_and_drift`` is then done again here (one cheap line, kept so
    that the stage costs nothing when collisions are off).
    pa.v: V^{n+1} [m/s] of the correction; v_out: after the collisions; x_new = x + dt v_out [m];
    fix.contacts[CONTACTS_COLLIDED] counts the particles a collision changed, fix.removed
    [REMOVED_COLLISIONS] adds the kinetic energy the collisions took out [J/m].
    """
    i = wp.tid()
    x = pa.x
    v = pa.v
    d = step.dt[0]
    x_i = x[i]
    v_i = v[i]
    y_i = x_i + d * v_i
    dv = wp.vec2(0.0, 0.0)
    k_coll = 0.5 * (1.0 + params.collision_restitution)
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        if j == i or pa.kind[j] != FLUID:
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
    if dv[0] != 0.0 or dv[1] != 0.0:
        wp.atomic_add(fix.contacts, CONTACTS_COLLIDED, 1)
        lost = 0.5 * fix.mass * (wp.dot(v_i, v_i) - wp.dot(v_new, v_new))
        wp.atomic_add(fix.removed, REMOVED_COLLISIONS, wp.float64(lost))


@wp.func
def tank_frame(fix: Backstop, i: int, step: StepInputs):
    """Particle i's end position in the tank frame [m] and its velocity relative to the walls [m/s]."""
    return fix.x_new[i] - step.tank_offset[0], fix.v[i] - step.wall_velocity[0]


@wp.func
def spring_turn(u_n: float, d: float, dt: float, params: SPHParams) -> float:
    """The velocity [m/s] away from a face (u_n before, d [m] the distance to it, negative past it)
    after the wall spring over a step of dt [s]: within params.wall_spring_reach, (u_n + dt omega^2
    (reach - d)) / (1 + dt c), c = params.wall_spring_damping [1/s] (the dashpot, implicit: stable at
    any dt; 0 gives the undamped kick); outside the reach u_n."""
    if d < params.wall_spring_reach:
        return (u_n + dt * params.wall_spring * (params.wall_spring_reach - d)) / (1.0 + dt * params.wall_spring_damping)
    return u_n


@wp.func
def commit_spring(fix: Backstop, i: int, u: wp.vec2, step: StepInputs):
    """Particle i's velocity relative to the walls after the spring's kicks, u [m/s], into fix.v; counted
    in fix.contacts[CONTACTS_SPRUNG], its work in fix.removed[REMOVED_SPRING] [J/m]."""
    u0 = fix.v[i] - step.wall_velocity[0]
    if u[0] != u0[0] or u[1] != u0[1]:
        fix.v[i] = u + step.wall_velocity[0]
        wp.atomic_add(fix.contacts, CONTACTS_SPRUNG, 1)
        wp.atomic_add(fix.removed, REMOVED_SPRING, wp.float64(0.5 * fix.mass * (wp.dot(u0, u0) - wp.dot(u, u))))


@wp.func
def spring_off_tank(q: wp.vec2, u: wp.vec2, tank: Tank, dt: float, params: SPHParams) -> wp.vec2:
    """u [m/s] (relative to the walls) after the spring of the tank's faces and of the baffles' solid
    faces (each baffle's face the particle at q [m], tank frame, is nearest) over a step of dt [s]."""
    u = wp.vec2(-spring_turn(-spring_turn(u[0], q[0], dt, params), tank.length - q[0], dt, params),
                -spring_turn(-spring_turn(u[1], q[1], dt, params), tank.lid - q[1], dt, params))
    reach = params.wall_spring_reach
    baffles = tank.baffles
    for b in range(baffles.shape[0]):  # (x0, y0, x1, y1)
        r = baffles[b]
        if q[0] > r[0] - reach and q[0] < r[2] + reach and q[1] > r[1] - reach and q[1] < r[3] + reach:
            d_left = r[0] - q[0]
            d_right = q[0] - r[2]
            d_down = r[1] - q[1]
            d_up = q[1] - r[3]
            m = wp.max(wp.max(d_left, d_right), wp.max(d_down, d_up))
            if m == d_left:
                u = wp.vec2(-spring_turn(-u[0], d_left, dt, params), u[1])
            elif m == d_right:
                u = wp.vec2(spring_turn(u[0], d_right, dt, params), u[1])
            elif m == d_down:
                u = wp.vec2(u[0], -spring_turn(-u[1], d_down, dt, params))
            else:
                u = wp.vec2(u[0], spring_turn(u[1], d_up, dt, params))
    return u


@wp.func
def plate_face(pl: ThinPlate, q: wp.vec2, q0: wp.vec2, reach: float):
    """The face of thin plate pl that a particle at q [m] (q0 at the start of the step; tank frame)
    must stay off, when it is within reach [m] of it: (axis, +1 or -1 the way off the face, distance
    [m] off it, 1), else (0, 0, 0, 0). Over a plate of some thickness: its end faces, for a particle that
    was past the end; beside it: the face of the side it was on."""
    r = pl.rect
    a = pl.axis
    b = 1 - a
    over = q[a] > r[a] and q[a] < r[a + 2]
    if over and q0[b] >= r[b + 2] and q[b] < r[b + 2] + reach:
        return b, 1.0, q[b] - r[b + 2], 1
    if over and q0[b] <= r[b] and q[b] > r[b] - reach:
        return b, -1.0, r[b] - q[b], 1
    if q[b] > r[b] and q[b] < r[b + 2]:
        if q0[a] < pl.mid:
            if q[a] > r[a] - reach:
                return a, -1.0, r[a] - q[a], 1
        else:
            if q[a] < r[a + 2] + reach:
                return a, 1.0, q[a] - r[a + 2], 1
    return 0, 0.0, 0.0, 0


@wp.func
def put_back(fix: Backstop, i: int, q: wp.vec2, u: wp.vec2, hit: int, escaped: int, step: StepInputs):
    """Particle i back from the tank frame (q [m], u [m/s]: tank_frame's, corrected) and the counts
    (slots CONTACTS_*): put back (hit), of them inner fluid, through a wall (escaped), the velocity
    clipped (u changed; the kinetic energy that took out into fix.removed[REMOVED_BACKSTOP] [J/m])."""
    u0 = fix.v[i] - step.wall_velocity[0]
    fix.x_new[i] = q + step.tank_offset[0]
    fix.v[i] = u + step.wall_velocity[0]
    contacts = fix.contacts
    if u[0] != u0[0] or u[1] != u0[1]:
        wp.atomic_add(contacts, CONTACTS_CLIPPED, 1)
        wp.atomic_add(fix.removed, REMOVED_BACKSTOP, wp.float64(0.5 * fix.mass * (wp.dot(u0, u0) - wp.dot(u, u))))
    if escaped != 0:
        wp.atomic_add(contacts, CONTACTS_THROUGH, 1)
    if hit != 0:
        wp.atomic_add(contacts, CONTACTS_PUT_BACK, 1)
        if fix.row_type[i] == ROW_UNKNOWN:
            wp.atomic_add(contacts, CONTACTS_INNER, 1)


@wp.kernel
def keep_inside_tank(
    step: StepInputs,
    tank: Tank,
    params: SPHParams,
    # outputs
    fix: Backstop,
):
    """Impermeability backstop [m, m/s]. With the wall spring on (params.wall_spring > 0), a fluid
    particle nearer a tank face or a baffle's face than params.wall_spring_reach first gets its kick
    away from it (``spring_off_tank``; counted in [CONTACTS_SPRUNG]). A fluid particle nearer a tank wall than params.wall_clip (by
    default the lattice's dx/2) loses its velocity into the wall (relative to the wall, step.wall_velocity[0]); one nearer
    than dx/4 is put back at dx/4 (fix.x_new, fix.v). fix.contacts[CONTACTS_PUT_BACK] counts the
    particles put back, [CONTACTS_INNER] those of them that are inner fluid (row_type ROW_UNKNOWN): a
    free-surface particle carries no divergence constraint and lands on a wall in a splash, an inner
    one means the projection let the fluid into the wall. [CONTACTS_THROUGH] counts the
    particles whose new position, before the put-back, lies in a solid (past
    a tank face or inside a baffle's faces): the fluid went through a wall and only the backstop
    holds it (the guard ``max_outside_fraction`` reads this count, not the positions after it).

    The pressure solve keeps the inner fluid off the walls, but a free-surface particle carries no
    divergence constraint: a thin, fast film (the dam-break toe) falls onto the bottom with nothing
    to stop it but hydrostatic support. The count goes into summary.json.
    """
    i = wp.tid()
    tank_length = tank.length
    tank_lid = tank.lid
    baffles = tank.baffles
    q, u = tank_frame(fix, i, step)
    if params.wall_spring > 0.0:
        u = spring_off_tank(q, u, tank, step.dt[0], params)
        commit_spring(fix, i, u, step)
    near = params.wall_clip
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
    put_back(fix, i, q, u, hit, escaped, step)


@wp.kernel
def keep_off_thin_plates(
    x_old: wp.array(dtype=wp.vec2),
    step: StepInputs,
    tank: Tank,
    params: SPHParams,
    # outputs
    fix: Backstop,
):
    """keep_inside_tank for thin plates, whose two faces may be one line: the face a particle must
    stay off is the one on the side it was on at the start of the step (x_old [m]), not the nearest.
    Beside the plate (within its length), a particle nearer that face than params.wall_clip loses its
    velocity into it, one nearer than dx/4 (or past it) is put back at dx/4 and counted; one whose
    step took it past the mid-line counts as through a wall (fix.contacts[CONTACTS_THROUGH]). Over a plate
    of some thickness, a particle that was past its end stays off the end face the same way (the
    plates: tank.plates)."""
    i = wp.tid()
    plates = tank.plates
    q, u = tank_frame(fix, i, step)
    q0 = x_old[i] - step.tank_offset[0]
    if params.wall_spring > 0.0:
        for k in range(plates.shape[0]):
            c, way, d, found = plate_face(plates[k], q, q0, params.wall_spring_reach)
            if found != 0:
                u[c] = way * spring_turn(way * u[c], d, step.dt[0], params)
        commit_spring(fix, i, u, step)
    near = params.wall_clip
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
    put_back(fix, i, q, u, hit, escaped, step)
