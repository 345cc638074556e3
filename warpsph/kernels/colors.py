"""The viewer's colours, computed on the device: a field of the particles mapped to RGB uint8.

Only the colours (n x 3 bytes) and the positions come back to the host, at frame times. The colour
map and the palette are inputs (viewer/colormap.py holds them and the host reference ``colors_host``).
Fields: 0 pressure [Pa], 1 speed [m/s], 2 free-surface flag, 3 particle kind.
"""

import warp as wp

from .common import DUMMY as KIND_DUMMY
from .common import ROW_UNKNOWN, Particles
from .common import WALL as KIND_WALL

wp.set_module_options({"enable_backward": False})

PRESSURE, SPEED, FREE_SURFACE, KIND = 0, 1, 2, 3
INTERIOR, SURFACE, FLUID, WALL, DUMMY, NONFINITE = 0, 1, 2, 3, 4, 5  # palette rows

# value_range (5,): the colour range and the sums field_range gathers for it
RANGE_LO = wp.constant(0)  # the colour map's low end [Pa or m/s] (field_range: the min)
RANGE_HI = wp.constant(1)  # its high end (field_range: the max)
RANGE_SUM = wp.constant(2)  # sum of the values
RANGE_SUM_SQ = wp.constant(3)  # sum of their squares
RANGE_COUNT = wp.constant(4)  # how many
N_RANGE = 5


@wp.func
def field_value(field: int, v_i: wp.vec2, p_i: float):
    if field == PRESSURE:
        return p_i
    return wp.length(v_i)


RANGE_SIGMAS = 2.5  # the auto range: the fluid's mean +- this many standard deviations, within its min and max


@wp.kernel
def init_range(
    # outputs
    value_range: wp.array(dtype=float),
):
    """value_range (N_RANGE,) = (+inf, -inf, 0, 0, 0): min, max, sum, sum of squares, count (slots
    RANGE_*), for field_range. One thread."""
    value_range[RANGE_LO] = 1.0e38
    value_range[RANGE_HI] = -1.0e38
    value_range[RANGE_SUM] = 0.0
    value_range[RANGE_SUM_SQ] = 0.0
    value_range[RANGE_COUNT] = 0.0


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
        wp.atomic_min(value_range, RANGE_LO, f)
        wp.atomic_max(value_range, RANGE_HI, f)
        wp.atomic_add(value_range, RANGE_SUM, f)
        wp.atomic_add(value_range, RANGE_SUM_SQ, f * f)
        wp.atomic_add(value_range, RANGE_COUNT, 1.0)


@wp.kernel
def finish_range(
    # outputs
    value_range: wp.array(dtype=float),
):
    """value_range[RANGE_LO], [RANGE_HI] = the colour range: mean -+ RANGE_SIGMAS standard deviations,
    within the min and max (one particle's spike does not wash out the rest: a hydrostatic column's
    whole range is inside it). One thread; nothing when there was no finite value."""
    n = value_range[RANGE_COUNT]
    if n > 0.0:
        mean = value_range[RANGE_SUM] / n
        sd = wp.sqrt(wp.max(value_range[RANGE_SUM_SQ] / n - mean * mean, 0.0))
        value_range[RANGE_LO] = wp.max(value_range[RANGE_LO], mean - RANGE_SIGMAS * sd)
        value_range[RANGE_HI] = wp.min(value_range[RANGE_HI], mean + RANGE_SIGMAS * sd)


@wp.kernel
def particle_colors(
    pa: Particles,
    lut: wp.array2d(dtype=wp.uint8),
    palette: wp.array2d(dtype=wp.uint8),
    field: int,
    value_range: wp.array(dtype=float),
    # outputs
    points: wp.array2d(dtype=wp.float32),
    rgb: wp.array2d(dtype=wp.uint8),
):
    """Per particle i: points[i] = (x, y, 0) [m]; rgb[i] the colour of the field.

    pa: x, v, p, kind and row_type (the solver's: not ROW_UNKNOWN at the free surface for fluid
    rows, shape (>= n_fluid,)) of the particles.
    lut: (L, 3) colour map; palette: category colours (rows as in viewer/colormap.py).
    value_range: (RANGE_LO, RANGE_HI) of the colour map for pressure and speed; values outside are clamped,
    hi <= lo gives the middle colour, non-finite values the NONFINITE colour.
    """
    i = wp.tid()
    x_i = pa.x[i]
    points[i, 0] = x_i[0]
    points[i, 1] = x_i[1]
    points[i, 2] = 0.0
    k = pa.kind[i]
    row = FLUID
    use_lut = False
    idx = int(0)
    if k == KIND_WALL:
        row = WALL
    elif k == KIND_DUMMY:
        row = DUMMY
    elif field == FREE_SURFACE:
        row = INTERIOR
        if pa.row_type[i] != ROW_UNKNOWN:
            row = SURFACE
    elif field != KIND:
        f = field_value(field, pa.v[i], pa.p[i])
        if wp.isfinite(f):
            use_lut = True
            n_lut = lut.shape[0]
            lo = value_range[RANGE_LO]
            span = value_range[RANGE_HI] - lo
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
