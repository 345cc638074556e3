"""Reductions the runner reads between steps: max speed, non-finite values, particles outside the tank."""

import warp as wp

wp.set_module_options({"enable_backward": False})

# stats slots
STAT_MAX_SPEED = 0  # largest fluid speed [m/s]
STAT_NONFINITE = 1  # fluid particles with a NaN or inf in x, v or p
STAT_OUTSIDE = 2  # fluid particles outside the tank (beyond one spacing)
STAT_MAX_P = 3  # largest |p| [Pa]
N_STATS = 4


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
        wp.atomic_add(stats, 1, 1.0)
        return
    wp.atomic_max(stats, 0, wp.length(v_i))
    wp.atomic_max(stats, 3, wp.abs(p_i))
    if x_i[0] < tank_lo[0] or x_i[1] < tank_lo[1] or x_i[0] > tank_hi[0] or x_i[1] > tank_hi[1]:
        wp.atomic_add(stats, 2, 1.0)
