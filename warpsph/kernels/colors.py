"""The viewer's colours, computed on the device: a field of the particles mapped to RGB uint8.

Only the colours (n x 3 bytes) and the positions come back to the host, at frame times. The colour
map and the palette are inputs (viewer/colormap.py holds them and the host reference ``colors_host``).
Fields: 0 pressure [Pa], 1 speed [m/s], 2 free-surface flag, 3 particle kind.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

PRESSURE, SPEED, FREE_SURFACE, KIND = 0, 1, 2, 3
INTERIOR, SURFACE, FLUID, WALL, DUMMY, NONFINITE = 0, 1, 2, 3, 4, 5  # palette rows


@wp.func
def field_value(field: int, v_i: wp.vec2, p_i: float):
    if field == 0:
        return p_i
    return wp.length(v_i)


RANGE_SIGMAS = 2.5  # the auto range: the fluid's mean +- this many standard deviations, within its min and max


@wp.kernel
def init_range(
    # outputs
    value_range: wp.array(dtype=float),
):
    """value_range (5,) = (+inf, -inf, 0, 0, 0): min, max, sum, sum of squares, count, for
    field_range. One thread."""
    value_range[0] = 1.0e38
    value_range[1] = -1.0e38
    value_range[2] = 0.0
    value_range[3] = 0.0
    value_range[4] = 0.0


@wp.kernel
def field_range(
    v: wp.array(dtype=wp.vec2),
    p: wp.array(dtype=float),
    field: int,
    # outputs
    value_range: wp.array(dtype=float),
):
    """Min, max, sum, sum of squares and count [Pa or m/s] of a scalar field over the fluid particles
    (launch over n_fluid), finite values only; value_range comes from init_range, finish_range
    makes the colour range of it."""
    i = wp.tid()
    f = field_value(field, v[i], p[i])
    if wp.isfinite(f):
        wp.atomic_min(value_range, 0, f)
        wp.atomic_max(value_range, 1, f)
        wp.atomic_add(value_range, 2, f)
        wp.atomic_add(value_range, 3, f * f)
        wp.atomic_add(value_range, 4, 1.0)


@wp.kernel
def finish_range(
    # outputs
    value_range: wp.array(dtype=float),
):
    """value_range[0:2] = the colour range: mean -+ RANGE_SIGMAS standard deviations, within the min
    and max (one particle's spike does not wash out the rest: a hydrostatic column's whole range
    is inside it). One thread; nothing when there was no finite value."""
    n = value_range[4]
    if n > 0.0:
        mean = value_range[2] / n
        sd = wp.sqrt(wp.max(value_range[3] / n - mean * mean, 0.0))
        value_range[0] = wp.max(value_range[0], mean - RANGE_SIGMAS * sd)
        value_range[1] = wp.min(value_range[1], mean + RANGE_SIGMAS * sd)


@wp.kernel
def particle_colors(
    x: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    p: wp.array(dtype=float),
    kind: wp.array(dtype=wp.int32),
    row_type: wp.array(dtype=wp.int32),
    lut: wp.array2d(dtype=wp.uint8),
    palette: wp.array2d(dtype=wp.uint8),
    field: int,
    value_range: wp.array(dtype=float),
    # outputs
    points: wp.array2d(dtype=wp.float32),
    rgb: wp.array2d(dtype=wp.uint8),
):
    """Per particle i: points[i] = (x, y, 0) [m]; rgb[i] the colour of the field.

    row_type: the solver's row types (nonzero at the free surface for fluid rows), shape (>= n_fluid,).
    lut: (L, 3) colour map; palette: category colours (rows as in viewer/colormap.py).
    value_range: (lo, hi) of the colour map for pressure and speed; values outside are clamped,
    hi <= lo gives the middle colour, non-finite values the NONFINITE colour.
    """
    i = wp.tid()
    x_i = x[i]
    points[i, 0] = x_i[0]
    points[i, 1] = x_i[1]
    points[i, 2] = 0.0
    k = kind[i]
    row = FLUID
    use_lut = False
    idx = int(0)
    if k == 1:
        row = WALL
    elif k == 2:
        row = DUMMY
    elif field == FREE_SURFACE:
        row = INTERIOR
        if row_type[i] != 0:
            row = SURFACE
    elif field != KIND:
        f = field_value(field, v[i], p[i])
        if wp.isfinite(f):
            use_lut = True
            n_lut = lut.shape[0]
            lo = value_range[0]
            span = value_range[1] - lo
            idx = n_lut / 2
            if span > 0.0:
                t = wp.clamp((f - lo) / span, 0.0, 1.0)
                idx = int(wp.floor(t * float(n_lut - 1) + 0.5))
        else:
            row = NONFINITE
    for c in range(3):
        if use_lut:
            rgb[i, c] = lut[idx, c]
        else:
            rgb[i, c] = palette[row, c]
