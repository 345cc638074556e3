"""Reductions the runner reads between steps: max speed, non-finite values, particles outside the
tank, collapsed pairs."""

import warp as wp

from .common import FLUID, ROW_UNKNOWN, NeighborList, Particles, SPHParams, kernel_w, neighbor, share
from .neighbors import Sight, sees

wp.set_module_options({"enable_backward": False})

# stats slots
STAT_MAX_SPEED = wp.constant(0)  # largest fluid speed [m/s]
STAT_NONFINITE = wp.constant(1)  # fluid particles with a NaN or inf in x, v or p
STAT_OUTSIDE = wp.constant(2)  # fluid particles outside the tank (beyond one spacing)
STAT_MAX_P = wp.constant(3)  # largest |p| [Pa]
STAT_PAIRED = wp.constant(4)  # fluid particles with a fluid neighbour nearer than a quarter spacing
N_STATS = 5

# sum_inner_kernel_sums' sums (2,)
SUM_KERNEL_SUMS = wp.constant(0)  # sum of s_i over the inner fluid rows [-]
SUM_ROWS = wp.constant(1)  # their count


@wp.kernel
def reduce_fluid_stats(
    x: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    p: wp.array(dtype=float),
    tank_lo: wp.vec2,
    tank_hi: wp.vec2,
    # outputs
    stats: wp.array(dtype=float),
):
    """stats must be zeroed first; tank_lo/tank_hi: tank box in the current frame [m], with margins."""
    i = wp.tid()
    x_i = x[i]
    v_i = v[i]
    p_i = p[i]
    ok = wp.isfinite(x_i[0]) and wp.isfinite(x_i[1]) and wp.isfinite(v_i[0]) and wp.isfinite(v_i[1])
    if not (ok and wp.isfinite(p_i)):
        wp.atomic_add(stats, STAT_NONFINITE, 1.0)
        return
    wp.atomic_max(stats, STAT_MAX_SPEED, wp.length(v_i))
    wp.atomic_max(stats, STAT_MAX_P, wp.abs(p_i))
    if x_i[0] < tank_lo[0] or x_i[1] < tank_lo[1] or x_i[0] > tank_hi[0] or x_i[1] > tank_hi[1]:
        wp.atomic_add(stats, STAT_OUTSIDE, 1.0)


@wp.kernel
def count_collapsed_pairs(
    pa: Particles,
    nl: NeighborList,
    params: SPHParams,
    # outputs
    stats: wp.array(dtype=float),
):
    """stats[STAT_PAIRED] += 1 for each fluid particle with a fluid neighbour (of the last list)
    nearer than dx/4: particles that collapse onto each other (pairing, clumping), which no other
    guard sees while the flow itself stays slow."""
    i = wp.tid()
    x_i = pa.x[i]
    for k in range(nl.count[i]):
        j = neighbor(nl, i, k)
        if pa.kind[j] == FLUID and wp.length(x_i - pa.x[j]) < 0.25 * params.dx:
            wp.atomic_add(stats, STAT_PAIRED, 1.0)
            return



@wp.kernel
def sum_inner_kernel_sums(
    sight: Sight,
    pa: Particles,
    params: SPHParams,
    # outputs
    sums: wp.array(dtype=float),
):
    """sums[SUM_KERNEL_SUMS] += s_i = sum_j V_j W_ij (j not air and in sight past thin plates, i
    itself included), sums[SUM_ROWS] += 1, over the inner fluid rows (row_type ROW_UNKNOWN: a full
    support of fluid and submerged walls). Launch over the fluid; sums (2,) zeroed before; sight: its
    grid holds the current positions. s_i is the particles' number density times V: its mean falls
    as the fluid spreads over more area."""
    i = wp.tid()
    x = pa.x
    if pa.row_type[i] != ROW_UNKNOWN:
        return
    x_i = x[i]
    q_i = x_i - sight.offset
    s = float(0.0)
    for j in wp.hash_grid_query(sight.grid, wp.vec3(x_i[0], x_i[1], 0.0), params.h):
        s_j = share(j, pa, params)  # a wall in the wet/dry band with its share
        if s_j <= 0.0:
            continue
        s_j *= sees(sight, q_i, j, x[j])
        if s_j <= 0.0:
            continue
        r_ij = wp.length(x_i - x[j])
        if r_ij < params.h:
            s += s_j * params.vol * kernel_w(r_ij, params.h, params.w0)
    wp.atomic_add(sums, SUM_KERNEL_SUMS, s)
    wp.atomic_add(sums, SUM_ROWS, 1.0)
