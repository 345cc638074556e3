"""Probes evaluated on the device at output times: pressure points, wave gauges, the dam-break front,
wall forces."""

import warp as wp

from .common import FLUID, ROW_UNKNOWN, Particles, SPHParams, kernel_w, share
from .neighbors import Sight, sees

wp.set_module_options({"enable_backward": False})


@wp.struct
class GaugeLines:
    """Vertical lines of sample points (tank frame): line g at x[g] [m], shape (n_lines,), its
    points at y0 + k dy [m]."""

    x: wp.array(dtype=float)
    y0: float
    dy: float


@wp.kernel
def sample_pressure(
    sight: Sight,
    pa: Particles,
    probe_x: wp.array(dtype=wp.vec2),
    params: SPHParams,
    # outputs
    value: wp.array(dtype=float),
):
    """Shepard-interpolated pressure at each probe point [Pa] (probe_x in the tank frame [m]).

    Fluid and submerged wall and dummy particles take part (a point on a wall is then at the centre
    of a symmetric support, and a linear field is read without bias), those the point sees past
    thin plates (neighbors.sight_share: its own side's, with its share); NaN when fluid covers less than 10 % of the
    kernel support there (no fluid near the probe). sight: its grid holds the current positions.
    """
    k = wp.tid()
    x = pa.x
    q = probe_x[k] + sight.offset
    q3 = wp.vec3(q[0], q[1], 0.0)
    num = float(0.0)
    den = float(0.0)
    fluid = float(0.0)
    for j in wp.hash_grid_query(sight.grid, q3, params.h):
        r = wp.length(q - x[j])
        s_j = share(j, pa, params)  # a wall in the wet/dry band with its share
        if r < params.h and s_j > 0.0:
            s_j *= sees(sight, probe_x[k], j, x[j])  # past thin plates, the share in sight
        if r < params.h and s_j > 0.0:
            w = s_j * params.vol * kernel_w(r, params.h, params.w0)
            num += w * pa.p[j]
            den += w
            if pa.kind[j] == FLUID:
                fluid += w
    if fluid < 0.1:
        value[k] = wp.nan
    else:
        value[k] = num / den


@wp.kernel
def sample_fluid_fraction(
    sight: Sight,
    x: wp.array(dtype=wp.vec2),
    gauges: GaugeLines,
    params: SPHParams,
    # outputs
    fraction: wp.array2d(dtype=float),
):
    """Wave gauges: the fluid's kernel sum sum_j V_j W(q - x_j) [-] at the points q of each gauge line
    (tank frame [m]), the fluid in sight past thin plates; launch dim (n_gauges, n_points); x: (n,)
    [m], the positions sight's grid holds. About 1 in the water, 1/2 on a flat surface, below 0.35
    around a lone drop."""
    g, k = wp.tid()
    q_t = wp.vec2(gauges.x[g], gauges.y0 + float(k) * gauges.dy)
    q = q_t + sight.offset
    s = float(0.0)
    for j in wp.hash_grid_query(sight.grid, wp.vec3(q[0], q[1], 0.0), params.h):
        if j < params.n_fluid:  # (a fluid particle's side tag is 0)
            r = wp.length(q - x[j])
            if r < params.h:
                s += (sees(sight, q_t, j, x[j]) * params.vol) * kernel_w(r, params.h, params.w0)
    fraction[g, k] = s


@wp.kernel
def sample_front(
    grid: wp.uint64,
    x: wp.array(dtype=wp.vec2),
    offset: wp.vec2,
    direction: float,
    min_neighbors: int,
    params: SPHParams,
    # outputs
    front: wp.array(dtype=float),
):
    """Leading edge of the water [m], tank frame: max of direction * x (+ dx/2) over the fluid particles
    with at least min_neighbors other fluid particles within 1.5 dx (0: every fluid particle), so
    that drops and spray shed ahead of the water's edge are not read; front[0] preset to -inf.
    Launch over n_fluid; grid holds x (n,) [m]."""
    i = wp.tid()
    x_i = x[i]
    count = int(0)
    if min_neighbors > 0:
        reach = 1.5 * params.dx
        for j in wp.hash_grid_query(grid, wp.vec3(x_i[0], x_i[1], 0.0), reach):
            if j < params.n_fluid and j != i and wp.length(x_i - x[j]) < reach:
                count += 1
    if count >= min_neighbors:
        wp.atomic_max(front, 0, direction * (x_i[0] - offset[0]) + 0.5 * params.dx)


@wp.kernel
def sum_wall_forces(
    p: wp.array(dtype=float),
    row_type: wp.array(dtype=wp.int32),
    wall_group: wp.array(dtype=wp.int32),
    wall_face: wp.array(dtype=wp.vec2),
    wall_force: wp.array(dtype=wp.vec2),
    params: SPHParams,
    # outputs
    force: wp.array(dtype=wp.vec2),
):
    """Pressure force of the fluid on each wall group [N/m, per unit depth]: force[g] += -p_f a_w over
    the submerged wall particles w of group g (a_w: wall_face, the wetted area vector [m] pointing into
    the fluid, so the force points out of it). Walls above the surface (air, p = 0) are left out.

    p_f is the pressure on the face, half a spacing from the particle towards the fluid, by the
    Neumann condition: p_f = p_w + rho (dx / 2) f.n per face (f = g - a_wall, wall_force[0]). The
    faces are axis-aligned, so summed over a particle's faces this is rho (dx / 2) (f_x |a_x|, f_y |a_y|).
    Launch over n_wall; force (n_groups,) zeroed before."""
    k = wp.tid()
    i = params.n_fluid + k
    if row_type[i] == ROW_UNKNOWN:
        a = wall_face[k]
        f = wall_force[0]
        to_face = 0.5 * params.rho * params.dx * wp.vec2(f[0] * wp.abs(a[0]), f[1] * wp.abs(a[1]))
        wp.atomic_add(force, wall_group[k], -(p[i] * a + to_face))
