"""Neighbour lists from a ``wp.HashGrid``: built once per step and reused by every stage.

A hash-grid query returns candidates from the cells around a point; this kernel keeps only those
closer than the support radius, so later stages loop over true neighbours.
"""

import warp as wp

from .common import NeighborList, SPHParams, neighbor_slot

wp.set_module_options({"enable_backward": False})


@wp.func
def keep(nl: NeighborList, i: int, j: int, count: int, params: SPHParams):
    """j into slot `count` of i's list while there is room; returns count + 1."""
    if count < params.max_neighbors:
        nl.index[neighbor_slot(nl, i, count)] = j
    return count + 1


@wp.func
def finish(nl: NeighborList, overflow: wp.array(dtype=wp.int32), i: int, count: int, params: SPHParams):
    """i's count, at most the slots; overflow[0] counts the particles with more neighbours."""
    nl.count[i] = wp.min(count, params.max_neighbors)
    if count > params.max_neighbors:
        wp.atomic_add(overflow, 0, 1)


@wp.kernel
def find_neighbors(
    grid: wp.uint64,
    x3: wp.array(dtype=wp.vec3),
    params: SPHParams,
    # outputs
    nl: NeighborList,
    overflow: wp.array(dtype=wp.int32),
):
    """List the neighbours (r_ij < h, j != i) of every particle (dummies too: they carry pair terms).

    x3: positions with z = 0 [m], shape (n,); nl: the lists written (index and count);
    overflow[0] counts particles with more neighbours than slots.
    """
    i = wp.tid()
    x_i = x3[i]
    count = int(0)  # every neighbour, kept or not: those past the slots are counted as lost
    for j in wp.hash_grid_query(grid, x_i, params.h):
        if j != i:
            if wp.length(x_i - x3[j]) < params.h:
                count = keep(nl, i, j, count, params)
    finish(nl, overflow, i, count, params)


@wp.struct
class ThinPlate:
    """One thin plate (builder.ThinPlate) on the device: axis 0 (thin along x) or 1, mid [m] its
    mid-line on that axis (a particle below it is on side 0); rect: the plate (x0, y0, x1, y1) [m]
    in the tank frame; block: the plate reaching on into the tank wall it stands on, as deep as
    the dummies go: what sight lines may not cross; band [m]: the width past a free end over
    which a sight line goes from blocked to clear (cover); tol [m]: how far in past an end of the
    block a hard sight line must cross to be blocked (builder.ThinPlate.tol)."""

    axis: int
    mid: float
    rect: wp.vec4
    block: wp.vec4
    band: float
    tol: float


@wp.func
def cover(a: wp.vec2, b: wp.vec2, pl: ThinPlate):
    """How much of the sight line a-b [m] (tank frame) the plate covers [-]: 1 where it meets the
    block, 0 where it passes more than band clear of a free end or misses the plate's slab, smooth
    between (a smoothstep of the depth: a particle moving past the end meets no switch). The depth
    is how far the part of the segment inside the plate's slab (its extent across the plate)
    reaches in along the plate. The plate stays whole up to its end (centred on the end, the band
    let a particle of the sloshing run through a plate of no thickness just below its top); its
    shadow fades over a band past it. Touching the slab only where the segment starts (a probe on
    a face) is no cover. A band of 0 (the hard line): 1 where the depth exceeds tol, else 0."""
    ax = pl.axis
    al = 1 - ax
    lo = pl.block[ax]
    hi = pl.block[ax + 2]
    d = b - a
    t0 = float(0.0)
    t1 = float(1.0)
    if wp.abs(d[ax]) < 1.0e-12:
        if a[ax] < lo or a[ax] > hi:
            return 0.0
    else:
        ta = (lo - a[ax]) / d[ax]
        tb = (hi - a[ax]) / d[ax]
        t0 = wp.max(t0, wp.min(ta, tb))
        t1 = wp.min(t1, wp.max(ta, tb))
        if t0 > t1:
            return 0.0
    if t1 <= 1.0e-6:
        return 0.0
    u0 = a[al] + t0 * d[al]
    u1 = a[al] + t1 * d[al]
    depth = wp.min(wp.max(u0, u1) - pl.block[al], pl.block[al + 2] - wp.min(u0, u1))
    if pl.band <= 0.0:  # the hard sight line
        if depth > pl.tol:
            return 1.0
        return 0.0
    z = wp.clamp(depth / pl.band + 1.0, 0.0, 1.0)
    return z * z * (3.0 - 2.0 * z)


@wp.func
def side_share(q: wp.vec2, side: int, pl: ThinPlate):
    """How much the ordinary particle at q [m] (tank frame) belongs to side `side` of the plate [-]:
    1 on that side of the mid-line, 0 on the other, smooth over band across it (a smoothstep).
    Beside a plate a particle stands at least half a spacing off the mid-line, where the share is 1
    or 0; only one beyond a free end (over the mid-line's continuation) shares its sides. A band
    of 0: side 1 at or above the mid-line, side 0 below."""
    s1 = float(0.0)
    if pl.band <= 0.0:
        if q[pl.axis] >= pl.mid:
            s1 = 1.0
    else:
        z = wp.clamp((q[pl.axis] - pl.mid) / pl.band + 0.5, 0.0, 1.0)
        s1 = z * z * (3.0 - 2.0 * z)
    if side == 1:
        return s1
    return 1.0 - s1


@wp.func
def sight_share(q_i: wp.vec2, tag_i: int, q_j: wp.vec2, tag_j: int, plates: wp.array(dtype=ThinPlate)):
    """How much particles i and j (tank-frame positions q [m], side tags) see of each other past the
    thin plates [-] (symmetric in i, j). Two ordinary particles: the share of the sight line no
    plate covers (1 - cover, over the plates). A wall or dummy particle of side s of plate k and an
    ordinary particle: the share plate k covers (the side's own solid stands in for what lies behind
    the plate: beside a free end the plate's own particle and the fluid behind it share the sight,
    one's 1 - c the other's c); inside the plate's slab, where both sides have their particles, times
    how much the ordinary one is on side s (side_share: 1 or 0 beside the plate, smooth beyond a
    free end, over the mid-line). Outside the slab a side's particle stands where only the other
    side's fluid is, which no sight line from that side's fluid crosses the plate to reach. Two of
    the same side's: 1; of different sides: 0."""
    f = float(1.0)
    for k in range(plates.shape[0]):
        pl = plates[k]
        vi = tag_i > 0 and (tag_i - 1) / 2 == k
        vj = tag_j > 0 and (tag_j - 1) / 2 == k
        if vi and vj:
            if (tag_i - 1) % 2 != (tag_j - 1) % 2:
                return 0.0
        elif vi or vj:
            s_v = (tag_j - 1) % 2
            q_r = q_i
            q_v = q_j
            if vi:
                s_v = (tag_i - 1) % 2
                q_r = q_j
                q_v = q_i
            w = float(1.0)  # a virtual particle outside the plate's slab: the other side has none there
            if q_v[pl.axis] >= pl.block[pl.axis] and q_v[pl.axis] <= pl.block[pl.axis + 2]:
                w = side_share(q_r, s_v, pl)  # inside it both sides have one: each its side's share
            f *= w * cover(q_i, q_j, pl)
        else:
            f *= 1.0 - cover(q_i, q_j, pl)
        if f <= 0.0:
            return 0.0
    return f


@wp.struct
class Sight:
    """What a query around a point needs to see past the thin plates (the probes' and the volume
    monitor's kernels, between steps): grid, a hash grid of the particles' current positions (cell
    width h); side_tag, as find_neighbors_sided's, (n,); plates, (n_plates,); offset: the tank's
    displacement [m] (the plates stand in the tank frame)."""

    grid: wp.uint64
    side_tag: wp.array(dtype=wp.int32)
    plates: wp.array(dtype=ThinPlate)
    offset: wp.vec2


def sight_struct(grid: int, side_tag, plates, offset) -> Sight:
    """A Sight around these (grid: a wp.HashGrid's id; offset: a wp.vec2 [m])."""
    s = Sight()
    s.grid, s.side_tag, s.plates, s.offset = grid, side_tag, plates, offset
    return s


@wp.func
def sees(sight: Sight, q: wp.vec2, j: int, x_j: wp.vec2):
    """How much the point q (tank frame [m]; an ordinary one, side tag 0) sees of particle j at x_j
    [m] (its current position) past the thin plates [-] (sight_share)."""
    return sight_share(q, 0, x_j - sight.offset, sight.side_tag[j], sight.plates)


@wp.kernel
def find_neighbors_sided(
    grid: wp.uint64,
    x3: wp.array(dtype=wp.vec3),
    side_tag: wp.array(dtype=wp.int32),
    plates: wp.array(dtype=ThinPlate),
    tank_offset: wp.array(dtype=wp.vec2),
    params: SPHParams,
    # outputs
    nl: NeighborList,
    overflow: wp.array(dtype=wp.int32),
):
    """find_neighbors for a tank with thin plates: a pair is kept when i and j see something of each
    other (sight_share > 0), its share written into nl.sight beside it (every pair sum weighs the
    pair by it: common.pair_share). side_tag: 0, or 1 + 2 k + s for a wall or dummy particle of side
    s of plate k, shape (n,); tank_offset[0]: the tank's displacement [m] (the plates' regions are
    in its frame)."""
    i = wp.tid()
    x_i = x3[i]
    o = tank_offset[0]
    q_i = wp.vec2(x_i[0], x_i[1]) - o
    tag_i = side_tag[i]
    count = int(0)
    for j in wp.hash_grid_query(grid, x_i, params.h):
        if j != i:
            if wp.length(x_i - x3[j]) < params.h:
                f = sight_share(q_i, tag_i, wp.vec2(x3[j][0], x3[j][1]) - o, side_tag[j], plates)
                if f > 0.0:
                    if count < params.max_neighbors:
                        nl.sight[neighbor_slot(nl, i, count)] = f
                    count = keep(nl, i, j, count, params)
    finish(nl, overflow, i, count, params)


@wp.kernel
def copy_to_grid_points(x: wp.array(dtype=wp.vec2), x3: wp.array(dtype=wp.vec3)):
    """Lift 2D positions [m] to the z = 0 plane for the hash grid."""
    i = wp.tid()
    p = x[i]
    x3[i] = wp.vec3(p[0], p[1], 0.0)
